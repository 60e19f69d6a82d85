"""
docs/ERRATA.md kept true: exactly the listed printed expressions and Table A2 formulas are
wrong, and each correction removes its error (measured against the RNE).
"""

import pytest

from puma560_dynamics import errata

# E1-E5, and the elements that reference a corrected one (c21 = -b112/2, ...).
WRONG_ELEMENTS = {'a12', 'a13', 'b112', 'b113', 'b114', 'b314', 'b413', 'c12', 'c21', 'c31',
                  'c41'}  # fmt: skip
WRONG_CONSTANTS = {'I2', 'I3', 'I4', 'I7', 'I8', 'I11', 'I20', 'g1'}  # K1-K8
A3_UNREPRODUCIBLE = {'I1', 'I3'}


@pytest.fixture(scope='module')
def element_errors():
    return errata.element_errors()


def test_printed_elements_wrong_exactly_where_listed(element_errors):
    wrong = {name for name, (before, _) in element_errors.items() if before > 1e-10}
    assert wrong == WRONG_ELEMENTS
    for name in WRONG_ELEMENTS:
        assert element_errors[name][0] > 1e-4, name  # far above rounding


def test_corrected_elements_equal_rne(element_errors):
    # 1e-13 absolute: rounding of sums of terms up to ~40 N m (g2)
    assert max(after for _, after in element_errors.values()) < 1e-13


def test_constant_fit_is_exact():
    _, resid = errata.fitted_constants()
    assert resid < 1e-12


def test_table_a2_corrections_exactly_where_listed():
    rows = errata.constant_report()
    changed = {r['name'] for r in rows if abs(r['a2_printed'] - r['a2_corrected']) > 1e-12}
    assert changed == WRONG_CONSTANTS
    for r in rows:
        assert r['a2_corrected'] == pytest.approx(r['rne_fit'], rel=1e-10, abs=1e-14), r['name']
    for name in WRONG_CONSTANTS:
        r = next(r for r in rows if r['name'] == name)
        assert abs(r['a2_printed'] - r['rne_fit']) > 1e-5, name


def test_table_a3_reproduced_except_I1_and_I3():
    for r in errata.constant_report():
        inside = abs(r['a3'] - r['a2_corrected']) <= r['a3_tol']
        assert inside == (r['name'] not in A3_UNREPRODUCIBLE), r['name']
