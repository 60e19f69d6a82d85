"""
The evidence behind docs/ERRATA.md, recomputed: every element of the printed tables
(:mod:`._tables_printed`) and of the corrected ones (:mod:`._tables`) against the RNE, and
every constant of Table A2 as printed and as corrected against the constants the RNE
implies (a least-squares fit of the 28 I and g constants to RNE values, exact to rounding).

    python -m puma560_dynamics.errata
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import _tables as corrected
from . import _tables_printed as printed
from .constants import (
    CONSTANT_NAMES,
    Constants,
    lumped_constants,
    table_a2,
    table_a2_printed,
    table_a2_symbols,
    table_a3_constants,
    table_a3_tolerances,
)
from .explicit import element_names
from .parameters import MEASURED, Parameters
from .rne import RNE
from .trig import trig

__all__ = ['element_errors', 'fitted_constants', 'constant_report', 'main']

_IU = np.triu_indices(6)


def _evaluate(tables, k: Constants, Q: np.ndarray) -> dict[str, np.ndarray]:
    """All elements of a table module at the states Q (N, 6): {'A': (N, 21), 'B': (N, 90),
    'C': (N, 36), 'g': (N, 6)}."""
    n = Q.shape[0]
    t = trig(Q[:, 1], Q[:, 2], Q[:, 3], Q[:, 4])
    kk = Constants(*(np.full(n, v) for v in k))
    b = tables.B_full(kk, t)
    outs = {'A': tables.A_full(kk, t), 'B': b, 'C': tables.C_full(kk, t, b),
            'g': tables.g_full(kk, t)}  # fmt: skip
    return {key: np.stack([np.broadcast_to(np.asarray(x, float), (n,)) for x in v], axis=1)
            for key, v in outs.items()}  # fmt: skip


def _rne_elements(p: Parameters, Q: np.ndarray) -> dict[str, np.ndarray]:
    A, B, C, g = RNE(p).terms(Q)
    n = Q.shape[0]
    return {'A': A[:, _IU[0], _IU[1]], 'B': B.reshape(n, 90), 'C': C.reshape(n, 36), 'g': g}


def _states(n: int = 200, seed: int = 2024) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 6))


def element_errors(p: Parameters = MEASURED, n: int = 200) -> dict[str, tuple[float, float]]:
    """
    {element name: (max |printed - RNE|, max |corrected - RNE|)} over n random states, both
    evaluated with the corrected Table A2 constants of ``p`` (so only the expressions
    differ). Units: kg m^2 (A, B, C), N m (g).
    """
    Q = _states(n)
    k = lumped_constants(p)
    ref = _rne_elements(p, Q)
    before = _evaluate(printed, k, Q)
    after = _evaluate(corrected, k, Q)
    names = element_names()
    out = {}
    for key in 'ABCg':
        for m, name in enumerate(names[key]):
            out[name] = (float(np.abs(before[key][:, m] - ref[key][:, m]).max()),
                         float(np.abs(after[key][:, m] - ref[key][:, m]).max()))  # fmt: skip
    return out


@lru_cache(maxsize=8)
def fitted_constants(p: Parameters = MEASURED, n: int = 200) -> tuple[Constants, float]:
    """
    The I and g constants that make the corrected tables reproduce the RNE of ``p``, by
    least squares over all elements at n states (the Im are taken from ``p``: they are not
    separable from I1, I2 + I6, ... in the tables). Returns (constants, max residual).
    The tables are linear in the constants, so the fit is exact to rounding when the
    tables are right.
    """
    Q = _states(n, seed=7)
    ref = _rne_elements(p, Q)
    ncon = len(CONSTANT_NAMES)
    cols = []
    for j in range(ncon):
        unit = Constants(*(1.0 if i == j else 0.0 for i in range(ncon)))
        e = _evaluate(corrected, unit, Q)
        cols.append(np.concatenate([e[key].ravel() for key in 'ABCg']))
    X = np.stack(cols, axis=1)
    y = np.concatenate([ref[key].ravel() for key in 'ABCg'])
    im = np.array(p.motor_inertia)
    y = y - X[:, :6] @ im
    sol, *_ = np.linalg.lstsq(X[:, 6:], y, rcond=None)
    resid = float(np.abs(X[:, 6:] @ sol - y).max())
    return Constants(*im, *sol), resid


def constant_report(p: Parameters = MEASURED) -> list[dict]:
    """Per constant: Table A2 printed and corrected on ``p``, the RNE fit, Table A3 as
    printed with its tolerance, and the propagated tolerance of the corrected value."""
    from .constants import constant_tolerances

    s = table_a2_symbols(p)
    pr, co = table_a2_printed(s), table_a2(s)
    fit, _ = fitted_constants(p)
    a3, a3tol = table_a3_constants(), table_a3_tolerances()
    tol = constant_tolerances(p)
    rows = []
    for i, name in enumerate(CONSTANT_NAMES):
        rows.append({
            'name': name,
            'a2_printed': s[name] if name.startswith('Im') else pr[name],
            'a2_corrected': s[name] if name.startswith('Im') else co[name],
            'rne_fit': fit[i],
            'a3': a3[i],
            'a3_tol': a3tol[i],
            'tol': tol[i],
        })  # fmt: skip
    return rows


def main() -> None:
    errs = element_errors()
    print('Tables A4-A7: elements whose printed expression disagrees with the RNE')
    print(f'{"element":8s} {"printed-RNE":>12s} {"corrected-RNE":>14s}')
    for name, (b, a) in errs.items():
        if b > 1e-10:
            print(f'{name:8s} {b:12.3e} {a:14.3e}')
    worst = max(a for _, a in errs.values())
    print(f'worst corrected element error: {worst:.2e}\n')
    fit, resid = fitted_constants()
    print(f'Table A2: constants (RNE fit residual {resid:.1e})')
    print(f'{"name":5s} {"A2 printed":>11s} {"A2 corr.":>11s} {"RNE fit":>11s} '
          f'{"A3 printed":>16s} {"tol (ours)":>10s} {"(A3-A2c)/tol":>12s}')  # fmt: skip
    for r in constant_report():
        flag = '  <- A2 corrected' if abs(r['a2_printed'] - r['a2_corrected']) > 1e-12 else ''
        dev = (r['a3'] - r['a2_corrected']) / r['a3_tol'] if r['a3_tol'] else float('nan')
        print(f'{r["name"]:5s} {r["a2_printed"]:11.4g} {r["a2_corrected"]:11.4g} '
              f'{r["rne_fit"]:11.4g} {r["a3"]:9.3g} ±{r["a3_tol"]:<6.2g} {r["tol"]:10.2g} '
              f'{dev:12.1f}{flag}')  # fmt: skip


if __name__ == '__main__':
    main()
