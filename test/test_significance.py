"""
The significance criterion of section 3 (puma560_dynamics.significance).

Tolerance 1e-10 absolute [SI] where two exact rearrangements of the same expressions are
compared (the criterion model with every term kept against the full kernels; the emitted
source against the lambdified model): what is left is rounding, ~1e-14.
"""

import numpy as np
import pytest
import sympy

from puma560_dynamics import MEASURED, ExplicitModel
from puma560_dynamics.constants import lumped_constants, table_a3_constants
from puma560_dynamics.significance import (
    SignificantModel,
    compare_models,
    compare_with_printed,
    factor_max,
)
from puma560_dynamics.trig import trig

ATOL = 1e-10
S = {n: sympy.Symbol(n, real=True) for n in (
    'Im1 I1 I3 I5 I7 I15 I20 g1 g2 g3 g4 g5 '
    'C2 S2 S3 S23 C23 CC2 SS23 SC2 S4 C4 S5 C5 SC5 SS4 SS5'
).split()}  # fmt: skip


def random_q(n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 6))


@pytest.fixture(scope='module')
def a3():
    return SignificantModel(table_a3_constants())


@pytest.fixture(scope='module')
def measured():
    return SignificantModel(lumped_constants(MEASURED))


@pytest.fixture(scope='module')
def payload():
    return SignificantModel(lumped_constants(MEASURED.with_payload(2.0, r_z=0.05)))


def kept(model, name):
    return {t.factor: t for t in model.elements[name].kept}


def test_thresholds_zero_is_full_model():
    """Every term kept: the criterion model is the full model (expanded), numerically."""
    m = SignificantModel(table_a3_constants(), rel=0.0, ref_rel=0.0)
    assert all(not e.dropped for e in m.elements.values())
    full = ExplicitModel('full', 'table_a3')
    q = random_q(7, seed=11)
    for got, want in zip(m.terms(q), full.terms(q), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=ATOL)
    # single configuration: unbatched shapes
    A, B, C, g = m.terms(q[0])
    assert A.shape == (6, 6) and B.shape == (6, 15) and C.shape == (6, 6) and g.shape == (6,)
    np.testing.assert_allclose(A, full.A(q[0]), rtol=0, atol=ATOL)
    np.testing.assert_allclose(A, A.T, rtol=0, atol=0)


def test_default_criterion_differs_from_full(a3):
    """The default thresholds do drop terms (so the test above is not vacuous)."""
    full = ExplicitModel('full', 'table_a3')
    q = random_q(5, seed=12)
    assert np.max(np.abs(a3.B(q) - full.B(q))) > 1e-4
    assert a3.term_counts()['kept']['total'] < a3.term_counts()['all']['total'] / 2


def test_emitted_source_is_the_model(a3):
    """The Python source of the kept model evaluates to the lambdified kept model."""
    src = a3.source()
    assert 'def A_sig(k, t):' in src and 'def C_sig(k, t, b):' in src
    assert 'I20' not in src.split('def B_sig')[0]  # a11's I20 term is dropped
    q = random_q(6, seed=13)
    a, b, c, gr = a3.evaluate_source(a3.constants, trig(q[:, 1], q[:, 2], q[:, 3], q[:, 4]))
    A, B, C, g = a3.terms(q)
    iu = np.triu_indices(6)
    a, b, c, gr = (np.array(np.broadcast_arrays(*x)) for x in (a, b, c, gr))
    np.testing.assert_allclose(np.array(a).T, A[:, iu[0], iu[1]], rtol=0, atol=ATOL)
    np.testing.assert_allclose(np.array(b).T, B.reshape(-1, 90), rtol=0, atol=ATOL)
    np.testing.assert_allclose(np.array(c).T, C.reshape(-1, 36), rtol=0, atol=ATOL)
    np.testing.assert_allclose(np.array(gr).T, g, rtol=0, atol=ATOL)


def test_paper_results_a11_a14_g2(a3):
    """a11 ~= 2.57 + 1.38 CC2 + 0.30 SS23 + 0.744 C2 S23; a14 ~= 0; g2 drops g4 C23."""
    a11 = kept(a3, 'a11')
    assert set(a11) == {sympy.Integer(1), S['CC2'], S['SS23'], S['C2'] * S['S23']}
    assert sympy.expand(a11[sympy.Integer(1)].coeff - S['Im1'] - S['I1']) == 0
    assert a11[sympy.Integer(1)].is_constant
    assert a11[sympy.Integer(1)].magnitude == pytest.approx(2.57)
    assert a11[S['CC2']].coeff == S['I3'] and a11[S['SS23']].coeff == S['I7']
    assert a11[S['C2'] * S['S23']].coeff == 2 * S['I5']
    assert a11[S['C2'] * S['S23']].magnitude == pytest.approx(0.744)
    assert a3.elements['a14'].kept == () and len(a3.elements['a14'].dropped) == 6
    g2 = kept(a3, 'g2')
    assert {t.coeff for t in g2.values()} == {S['g1'], S['g2'], S['g3']}
    assert set(g2) == {S['C2'], S['S23'], S['S2']}
    dropped = {t.coeff: t for t in a3.elements['g2'].dropped}
    assert dropped[S['g4']].factor == S['C23']
    assert dropped[S['g4']].magnitude < 0.01 * a3.elements['g2'].largest


def test_agreement_with_printed_abbreviation(a3):
    """
    With the Table A3 constants the criterion reproduces the printed abbreviated model
    (Tables A4-A7 "~=") in 128 of 153 elements: all of A and g, and C but c21, agree term for
    term. The 25 that differ are all in B (and c21 = -0.5 b112), in three groups:

    - b114 b115 b214 b215 b224 b225 b234 b235 b314 b315 (10): the paper prints I14, I15,
      I16, I17, I18, I19 terms of 3e-4 .. 2.5e-3 kg m^2 that are below 0.1 % of the joint's
      largest constant (a11 2.57, a22 6.79, a33 1.16 -> 2.6e-3, 6.8e-3, 1.2e-3); the same
      terms in a14, a15, a24, a25 it does drop ("~= 0").
    - b412 b413 b415 b423 b425 b435 b445 b512 b513 b514 b523 b524 b534 (13): an I20 term of
      magnitude 2.02e-4 is kept, against 0.1 % of a44 = 2.016e-4 (joint 4) and of a55 =
      1.80e-4 (joint 5); the paper drops every I20 term.
    - b112 and c21 (2): I12 S223 (0.022) and I11 (1 - 2 SS2) (0.0142) are kept against 1 % of
      |2 I3 SC2| = 2.76 x max|SC2| = 1.38 -> 0.0138; the paper judged by the printed
      coefficient (2.76 -> 0.0276), which also drops them. Its b113 keeps the same-sized
      2.20e-2 C2 S23 term.
    """
    diffs = compare_with_printed(a3)
    names = {d.name for d in diffs}
    assert len(diffs) <= 25
    assert all(n.startswith('b') or n == 'c21' for n in names)
    assert {'b114', 'b214', 'b412', 'b445', 'b112'} <= names
    b445 = next(d for d in diffs if d.name == 'b445')
    (t,) = b445.only_here
    assert S['I20'] in t.coeff.free_symbols and b445.only_other == ()
    assert b445.element.threshold_ref < t.magnitude < 1.01 * b445.element.threshold_ref
    # The measured constants give the same 25 elements (b112 without I11: measured I11 smaller).
    assert {d.name for d in compare_with_printed(SignificantModel(lumped_constants()))} == names


def test_every_term_classified_by_both_thresholds(a3, measured, payload):
    """Kept iff >= rel x largest of its equation and (A, B, C) >= ref_rel x its joint's
    largest constant term; the joint references recomputed from the terms."""
    for m in (a3, measured, payload, SignificantModel(table_a3_constants(), 0.05, 0.01)):
        ref = np.zeros(6)
        for e in m.elements.values():
            if e.table == 'g':
                continue
            joints = {int(e.name[1]), int(e.name[2])} if e.table == 'A' else {int(e.name[1])}
            for j in joints:
                for t in e.terms:
                    if t.factor == 1:
                        ref[j - 1] = max(ref[j - 1], t.magnitude)
        np.testing.assert_array_equal(m.references, ref)
        assert ref[0] > 1.0 and np.all(ref > 0.1)
        for e in m.elements.values():
            largest = max((t.magnitude for t in e.terms), default=0.0)
            rel_thr = m.rel * largest
            ref_thr = 0.0 if e.table == 'g' else m.ref_rel * ref[int(e.name[1]) - 1]
            for t in e.kept:
                assert t.magnitude >= rel_thr and t.magnitude >= ref_thr, (e.name, str(t))
            for t in e.dropped:
                assert t.magnitude < rel_thr or t.magnitude < ref_thr, (e.name, str(t))
            assert len({t.factor for t in e.terms}) == len(e.terms)  # merged by factor


def test_magnitudes_are_sampled_maxima():
    assert factor_max(S['SC2']) == pytest.approx(0.5)
    assert factor_max(S['C2'] * S['S23']) == pytest.approx(1.0)
    assert factor_max(1 - 2 * S['SS23']) == pytest.approx(1.0)
    assert 0.99 < factor_max(S['S4'] * (1 - 2 * S['SS5'])) <= 1.0


def test_payload_changes_kept_terms(measured, payload):
    """
    2 kg at r_z = 0.05 m on link 6 raises the m6 r_z6 constants (I15, I16, I18, I22, g5)
    about 35-fold: e.g. a22 gains 2 I15 C5 (0.089 against 1 % = 0.075), and g2 gains
    g4 C23 (0.65 N m against 1 % of |g1 C2| = 0.46). No term is lost.
    """
    assert kept(measured, 'a22').keys() == {sympy.Integer(1), S['S3']}
    assert S['C5'] in kept(payload, 'a22')
    assert kept(payload, 'a22')[S['C5']].coeff == 2 * S['I15']
    assert S['C23'] not in kept(measured, 'g2') and S['C23'] in kept(payload, 'g2')
    diffs = compare_models(payload, measured)
    assert len(diffs) >= 10
    assert all(d.only_other == () for d in diffs)
    assert payload.term_counts()['kept']['total'] > measured.term_counts()['kept']['total']


def test_op_counts(a3):
    """The kept model is several times cheaper than the full one; sympy and traced agree
    roughly."""
    full = SignificantModel(table_a3_constants(), rel=0.0, ref_rel=0.0)
    oc, ocf = a3.op_counts(), full.op_counts()
    assert 3 * oc['traced']['total'] < ocf['traced']['total']
    assert 3 * oc['sympy']['total'] < ocf['sympy']['total']
    assert abs(oc['sympy']['total'] - oc['traced']['total']) < 0.25 * oc['traced']['total']


def test_invalid_arguments():
    with pytest.raises(ValueError):
        SignificantModel(table_a3_constants(), rel=-0.1)
    with pytest.raises(ValueError):
        SignificantModel(table_a3_constants(), joint_rule='column')
    with pytest.raises(ValueError):
        SignificantModel((1.0,) * 34)
