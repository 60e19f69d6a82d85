"""
Lumped constants of the explicit model: Table A2's formulas on a :class:`Parameters`, and
Table A3's printed values.

The explicit model (Tables A4-A7) is linear in 34 constants: the motor inertias Im1..Im6,
the inertial constants I1..I23 and the gravitational constants g1..g5 (section 2). They
are computed once from the simple parameters, which is where the explicit model saves the
work the RNE repeats on every pass.

Two readings of Table A2 are kept:

- :func:`table_a2_printed`: the formulas exactly as printed, each symbol read as Tables 5
  and 6 define it;
- :func:`table_a2`: the corrected formulas, which reproduce the RNE of the measured
  parameters to machine precision. Every difference is listed in docs/ERRATA.md with its
  evidence.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .parameters import MEASURED, TABLE_A3, TABLE_A3_TOL, Parameters

__all__ = [
    'CONSTANT_NAMES',
    'Constants',
    'table_a2_symbols',
    'table_a2',
    'table_a2_printed',
    'lumped_constants',
    'constant_tolerances',
    'table_a3_constants',
]

CONSTANT_NAMES = tuple(
    [f'Im{i}' for i in range(1, 7)]
    + [f'I{i}' for i in range(1, 24)]
    + [f'g{i}' for i in range(1, 6)]
)

Constants = namedtuple('Constants', CONSTANT_NAMES)
Constants.__doc__ = 'The 34 constants of Tables A2/A3: Im1..Im6, I1..I23 [kg m^2], g1..g5 [N m].'


def table_a2_symbols(p: Parameters) -> dict[str, float]:
    """
    The symbols of Table A2 read off a :class:`Parameters`, as the appendix defines them:
    ``m_i``, ``I_xx_i`` etc. of link i (Tables 4, 6), ``r_x_i``, ``r_y_i``, ``r_z_i`` its centre
    of gravity in frame i (Table 5), ``a_i``, ``d_i`` the Denavit-Hartenberg lengths (Table A1,
    a_2 = 0.4318, a_3 = -0.0203, d_2 = 0.2435, d_3 = -0.0934, d_4 = 0.4331), ``g`` gravity.
    """
    s: dict[str, float] = {}
    for i, lk in enumerate(p.links, start=1):
        s[f'm{i}'] = lk.mass
        s[f'rx{i}'], s[f'ry{i}'], s[f'rz{i}'] = lk.com
        s[f'Ixx{i}'], s[f'Iyy{i}'], s[f'Izz{i}'] = lk.inertia
        s[f'Im{i}'] = p.motor_inertia[i - 1]
    # Table A1 lists a_{i-1} in row i.
    s['a2'], s['a3'] = p.dh_a[2], p.dh_a[3]
    s['d2'], s['d3'], s['d4'] = p.dh_d[1], p.dh_d[2], p.dh_d[3]
    s['g'] = p.gravity
    return s


def table_a2_printed(s: dict[str, float]) -> dict[str, float]:
    """Table A2 exactly as printed (both parts), on the symbols of :func:`table_a2_symbols`."""
    m1, m2, m3, m4, m5, m6 = (s[f'm{i}'] for i in range(1, 7))
    Izz1, ry1 = s['Izz1'], s['ry1']
    Ixx2, Iyy2, Izz2, ry2, rz2 = s['Ixx2'], s['Iyy2'], s['Izz2'], s['ry2'], s['rz2']
    Iyy3, Izz3, ry3, rz3 = s['Iyy3'], s['Izz3'], s['ry3'], s['rz3']
    Ixx4, Iyy4, Izz4, rz4 = s['Ixx4'], s['Iyy4'], s['Izz4'], s['rz4']
    Ixx5, Iyy5, Izz5 = s['Ixx5'], s['Iyy5'], s['Izz5']
    Ixx6, Izz6, rz6 = s['Ixx6'], s['Izz6'], s['rz6']
    a2, a3, d2, d3, d4, g = s['a2'], s['a3'], s['d2'], s['d3'], s['d4'], s['g']
    c = {}
    # Table A2, Part I. Inertial constants.
    c['I1'] = (Izz1 + m1 * ry1**2 + m2 * d2**2 + (m4 + m5 + m6) * a3**2 + m2 * rz2**2
               + (m3 + m4 + m5 + m6) * (d2 + d3) ** 2 + Ixx2 + Iyy3 + 2 * m2 * d2 * rz2
               + m2 * ry2**2 + m3 * rz3**2 + 2 * m3 * (d2 + d3) * rz3 + Izz4 + Iyy5 + Izz6)
    c['I2'] = Izz2 + m2 * (rz2**2 + ry2**2) + (m3 + m4 + m5 + m6) * a2**2
    c['I3'] = -Ixx2 + Iyy2 + (m3 + m4 + m5 + m6) * a2**2 - m2 * rz2**2 - m2 * ry2**2
    c['I4'] = m2 * rz2 * (d2 + rz2) + m3 * a2 * rz3 + (m3 + m4 + m5 + m6) * a2 * (d2 + d3)
    c['I5'] = -m3 * a2 * ry3 + (m4 + m5 + m6) * a2 * d4 + m4 * a2 * rz4
    c['I6'] = (Izz3 + m3 * ry3**2 + m4 * a3**2 + m4 * (d4 + rz4) ** 2 + Iyy4 + m5 * a3**2
               + m5 * d4**2 + Izz5 + m6 * a3**2 + m6 * d4**2 + m6 * rz6**2 + Ixx6)
    c['I7'] = (m3 * ry3**2 + Izz3 - Iyy3 + m4 * rz4**2 + 2 * m4 * d4 * rz4
               + (m4 + m5 + m6) * (d4**2 - a3**2) + Iyy4 - Izz4 + Izz5 - Iyy5 + m6 * rz6**2
               - Izz6 + Ixx6)
    c['I8'] = (-m4 * (d2 + d3) * (d4 + rz4) - (m5 + m6) * (d2 + d3) * d4 - m3 * ry3 * rz3
               + m3 * (d2 + d3) * ry3)
    c['I9'] = m2 * ry2 * (d2 + rz2)
    c['I10'] = 2 * m4 * a3 * rz4 + 2 * (m4 + m5 + m6) * a3 * d4
    c['I11'] = -2 * m2 * rz2 * ry2
    c['I12'] = (m4 + m5 + m6) * a2 * a3
    c['I13'] = (m4 + m5 + m6) * a3 * (d2 + d3)
    c['I14'] = Izz4 + Iyy5 + Izz6
    c['I15'] = m6 * d4 * rz6
    c['I16'] = m6 * a2 * rz6
    c['I17'] = Izz5 + Ixx6 + m6 * rz6**2
    c['I18'] = m6 * (d2 + d3) * rz6
    c['I19'] = Iyy4 - Ixx4 + Izz5 - Iyy5 + m6 * rz6**2 + Ixx6 - Izz6
    c['I20'] = Iyy5 - Ixx5 - m6 * rz6**2 + Ixx6 - Izz6
    c['I21'] = Ixx4 - Iyy4 + Ixx5 - Izz5
    c['I22'] = m6 * a3 * rz6
    c['I23'] = Izz6
    # Table A2, Part II. Gravitational constants.
    c['g1'] = -g * ((m3 + m4 + m5 + m6) * a2 + m2 * rz2)
    c['g2'] = g * (m3 * ry3 - (m4 + m5 + m6) * d4 - m4 * rz4)
    c['g3'] = g * m2 * ry2
    c['g4'] = -g * (m4 + m5 + m6) * a3
    c['g5'] = -g * m6 * rz6
    return c  # fmt: skip


def table_a2(s: dict[str, float]) -> dict[str, float]:
    """
    Table A2 corrected (docs/ERRATA.md, section "Table A2"), on the symbols of
    :func:`table_a2_symbols`. Each changed line is marked ``# corrected``.
    """
    m1, m2, m3, m4, m5, m6 = (s[f'm{i}'] for i in range(1, 7))
    Izz1, ry1 = s['Izz1'], s['ry1']
    Ixx2, Iyy2, Izz2, rx2, ry2, rz2 = s['Ixx2'], s['Iyy2'], s['Izz2'], s['rx2'], s['ry2'], s['rz2']
    Ixx3, Iyy3, Izz3, ry3, rz3 = s['Ixx3'], s['Iyy3'], s['Izz3'], s['ry3'], s['rz3']
    Ixx4, Iyy4, Izz4, rz4 = s['Ixx4'], s['Iyy4'], s['Izz4'], s['rz4']
    Ixx5, Iyy5, Izz5 = s['Ixx5'], s['Iyy5'], s['Izz5']
    Ixx6, Izz6, rz6 = s['Ixx6'], s['Izz6'], s['rz6']
    a2, a3, d2, d3, d4, g = s['a2'], s['a3'], s['d2'], s['d3'], s['d4'], s['g']
    m456 = m4 + m5 + m6
    m3456 = m3 + m456
    c = {}
    # Table A2, Part I. Inertial constants.
    c['I1'] = (Izz1 + m1 * ry1**2 + m2 * d2**2 + m456 * a3**2 + m2 * rz2**2
               + m3456 * (d2 + d3) ** 2 + Ixx2 + Iyy3 + 2 * m2 * d2 * rz2
               + m2 * ry2**2 + m3 * rz3**2 + 2 * m3 * (d2 + d3) * rz3 + Izz4 + Iyy5 + Izz6)
    c['I2'] = Izz2 + m2 * (rx2**2 + ry2**2) + m3456 * a2**2  # corrected
    c['I3'] = -Ixx2 + Iyy2 + m3456 * a2**2 + m2 * rx2**2 - m2 * ry2**2  # corrected
    c['I4'] = m2 * rx2 * (d2 + rz2) + m3 * a2 * rz3 + m3456 * a2 * (d2 + d3)  # corrected
    c['I5'] = -m3 * a2 * ry3 + m456 * a2 * d4 + m4 * a2 * rz4
    c['I6'] = (Izz3 + m3 * ry3**2 + m4 * a3**2 + m4 * (d4 + rz4) ** 2 + Iyy4 + m5 * a3**2
               + m5 * d4**2 + Izz5 + m6 * a3**2 + m6 * d4**2 + m6 * rz6**2 + Ixx6)
    c['I7'] = (m3 * ry3**2 + Ixx3 - Iyy3 + m4 * rz4**2 + 2 * m4 * d4 * rz4  # corrected
               + m456 * (d4**2 - a3**2) + Iyy4 - Izz4 + Izz5 - Iyy5 + m6 * rz6**2
               - Izz6 + Ixx6)
    c['I8'] = (-m4 * (d2 + d3) * (d4 + rz4) - (m5 + m6) * (d2 + d3) * d4
               + m3 * ry3 * rz3 + m3 * (d2 + d3) * ry3)  # corrected
    c['I9'] = m2 * ry2 * (d2 + rz2)
    c['I10'] = 2 * m4 * a3 * rz4 + 2 * m456 * a3 * d4
    c['I11'] = -2 * m2 * rx2 * ry2  # corrected
    c['I12'] = m456 * a2 * a3
    c['I13'] = m456 * a3 * (d2 + d3)
    c['I14'] = Izz4 + Iyy5 + Izz6
    c['I15'] = m6 * d4 * rz6
    c['I16'] = m6 * a2 * rz6
    c['I17'] = Izz5 + Ixx6 + m6 * rz6**2
    c['I18'] = m6 * (d2 + d3) * rz6
    c['I19'] = Iyy4 - Ixx4 + Izz5 - Iyy5 + m6 * rz6**2 + Ixx6 - Izz6
    c['I20'] = Iyy5 - Ixx5 - m6 * rz6**2 - Ixx6 + Izz6  # corrected
    c['I21'] = Ixx4 - Iyy4 + Ixx5 - Izz5
    c['I22'] = m6 * a3 * rz6
    c['I23'] = Izz6
    # Table A2, Part II. Gravitational constants.
    c['g1'] = -g * (m3456 * a2 + m2 * rx2)  # corrected
    c['g2'] = g * (m3 * ry3 - m456 * d4 - m4 * rz4)
    c['g3'] = g * m2 * ry2
    c['g4'] = -g * m456 * a3
    c['g5'] = -g * m6 * rz6
    return c  # fmt: skip


def lumped_constants(p: Parameters = MEASURED, printed: bool = False) -> Constants:
    """The 34 constants from the parameters (Table A2; corrected unless ``printed``)."""
    s = table_a2_symbols(p)
    c = (table_a2_printed if printed else table_a2)(s)
    return Constants(**{n: float(s[n] if n.startswith('Im') else c[n]) for n in CONSTANT_NAMES})


def table_a3_constants() -> Constants:
    """The constants as printed in Table A3."""
    return Constants(**{n: TABLE_A3[n] for n in CONSTANT_NAMES})


def table_a3_tolerances() -> Constants:
    """The +- tolerances printed in Table A3."""
    return Constants(**{n: TABLE_A3_TOL[n] for n in CONSTANT_NAMES})


def _toleranced_values(p: Parameters) -> list[tuple[str, float, float]]:
    """(name, value, tolerance) of every measured value that carries a tolerance."""
    out = []
    for i, lk in enumerate(p.links, start=1):
        out.append((f'm{i}', lk.mass, lk.mass_tol))
        for ax, v, t in zip('xyz', lk.com, lk.com_tol, strict=True):
            out.append((f'r{ax}{i}', v, t))
        for ax, v, t in zip(('Ixx', 'Iyy', 'Izz'), lk.inertia, lk.inertia_tol, strict=True):
            out.append((f'{ax}{i}', v, t))
        out.append((f'Im{i}', p.motor_inertia[i - 1], p.motor_inertia_tol[i - 1]))
    return [x for x in out if x[2] > 0.0]


def constant_tolerances(p: Parameters = MEASURED, printed: bool = False) -> Constants:
    """
    Tolerance of each constant by RMS combination of the tolerances of the measurements it
    is computed from (section 5, "Measurement Tolerance"): sqrt(sum_j (dI/dp_j * tol_j)^2).
    The formulas are polynomials of degree <= 3, so central differences are exact to
    rounding.
    """
    formulas = table_a2_printed if printed else table_a2
    s0 = table_a2_symbols(p)
    sq = {n: 0.0 for n in CONSTANT_NAMES}
    for name, value, tol in _toleranced_values(p):
        h = 1e-4 * max(abs(value), tol)
        hi = dict(s0)
        lo = dict(s0)
        hi[name] = value + h
        lo[name] = value - h
        chi, clo = formulas(hi), formulas(lo)
        for n in CONSTANT_NAMES:
            if n.startswith('Im'):
                d = (hi[n] - lo[n]) / (2 * h) if n == name else 0.0
            else:
                d = (chi[n] - clo[n]) / (2 * h)
            sq[n] += (d * tol) ** 2
    return Constants(**{n: float(np.sqrt(sq[n])) for n in CONSTANT_NAMES})
