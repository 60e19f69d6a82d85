"""
The tables ``python -m puma560_dynamics`` prints: the lumped constants (computed against
printed), the operation counts beside the paper's Tables 1 and 3, and the error of the
abbreviated model against the full one.
"""

from __future__ import annotations

import numpy as np

from .constants import (
    CONSTANT_NAMES,
    constant_tolerances,
    lumped_constants,
    table_a3_constants,
    table_a3_tolerances,
)
from .explicit import ExplicitModel
from .opcount import constant_folding, count_ops, leaves
from .rne import RNE, rne_torque_kernel

__all__ = ['operation_counts', 'abbreviated_error', 'main', 'PAPER_TABLE_1', 'PAPER_TABLE_3']

PAPER_TABLE_1 = {'rne': 1560, 'full': 1165, 'abbreviated': 305}
PAPER_TABLE_3 = {'walker_orin': 2737, 'full': 278, 'izaguirre_paul': 58, 'abbreviated': 25}


def rne_op_counts(rne: RNE | None = None) -> dict[str, dict[str, int]]:
    """
    Operations of the RNE, traced: 'torque' (one pass with q, qd, qdd and gravity) and
    'A' (Walker and Orin's method 1: six passes with qd = 0, qdd = e_j and no gravity, the
    union of their operations; the 0/1 entries of qd and e_j are constants of that code,
    not inputs). The link constants (masses, centres of gravity, inertias, Denavit-Hartenberg
    values) are constants, as the explicit model's lumped constants are.
    """
    rne = rne or RNE()
    q = leaves(np.full(6, 0.3))
    tau = rne_torque_kernel(rne.P, q, leaves(np.full(6, 0.2)), leaves(np.full(6, 0.1)),
                            leaves([rne.gravity])[0])  # fmt: skip
    cols = []
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1.0
        cols.append(rne_torque_kernel(rne.P, q, np.zeros(6), e, 0.0))
    return {'torque': count_ops(tau), 'A': count_ops(cols)}


def operation_counts(specialised: bool = False) -> dict[str, dict[str, dict[str, int]]]:
    """
    {'rne' | 'full' | 'abbreviated': {'torque' | 'A' | ...: {'mul', 'add', 'total'}}}: the
    operations of the code as it runs, or with ``specialised`` the operations left once those
    with an exact 0 or 1 of the code are folded (:func:`opcount.constant_folding`).
    """
    with constant_folding(specialised):
        return {
            'rne': rne_op_counts(),
            'full': ExplicitModel('full').op_counts(),
            'abbreviated': ExplicitModel('abbreviated').op_counts(),
        }


def abbreviated_error(constants: str = 'measured', n: int = 20000, seed: int = 0) -> dict:
    """
    Distribution of ||Gamma_abbrev - Gamma_full|| / ||Gamma_full|| and per-joint RMS of the
    difference [N m], same constants, over n random states (q uniform on the circle,
    |qd| <= 2 rad/s, |qdd| <= 5 rad/s^2, fixed seed).
    """
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    qd = rng.uniform(-2.0, 2.0, (n, 6))
    qdd = rng.uniform(-5.0, 5.0, (n, 6))
    full = ExplicitModel('full', constants).torque(q, qd, qdd)
    d = ExplicitModel('abbreviated', constants).torque(q, qd, qdd) - full
    rel = np.linalg.norm(d, axis=1) / np.linalg.norm(full, axis=1)
    return {
        'median': float(np.median(rel)),
        'p95': float(np.percentile(rel, 95)),
        'max': float(rel.max()),
        'rms_per_joint': np.sqrt(np.mean(d**2, axis=0)),
        'rms_full_per_joint': np.sqrt(np.mean(full**2, axis=0)),
    }


def _constants_table() -> str:
    k, tol = lumped_constants(), constant_tolerances()
    a3, a3tol = table_a3_constants(), table_a3_tolerances()
    lines = ['Lumped constants (Table A2 corrected on the measured parameters) vs Table A3',
             f'{"name":5s} {"computed":>11s} {"± RMS tol":>10s} {"Table A3":>10s} '
             f'{"± printed":>10s} {"diff/tol":>8s}']  # fmt: skip
    for i, name in enumerate(CONSTANT_NAMES):
        dev = (k[i] - a3[i]) / a3tol[i]
        mark = '  *' if abs(dev) > 1 else ''
        lines.append(f'{name:5s} {k[i]:11.4g} {tol[i]:10.2g} {a3[i]:10.4g} {a3tol[i]:10.2g} '
                     f'{dev:8.1f}{mark}')  # fmt: skip
    lines.append('* outside the printed tolerance (docs/ERRATA.md, "Table A3")')
    return '\n'.join(lines)


def _counts_table(c, s) -> str:
    def fmt(model, path):
        x, y = c[model][path], s[model][path]
        return f'{x["mul"]:5d} {x["add"]:5d} {x["total"]:6d}   {y["total"]:11d}'

    head = f'{"":38s} {"mul":>5s} {"add":>5s} {"total":>6s}   {"specialised":>11s} {"paper":>6s}'
    t1 = ['Table 1. Calculations to compute the forces of motion (measured by tracing)', head,
          f'{"Recursive Newton-Euler":38s} {fmt("rne", "torque")} {1560:6d}',
          f'{"Full explicit model":38s} {fmt("full", "torque")} {1165:6d}',
          f'{"Abbreviated explicit model":38s} {fmt("abbreviated", "torque")} {305:6d}',
          '(paper: full = 739 mul + 426 add)']  # fmt: skip
    t3 = ['Table 3. Calculations to determine the kinetic energy matrix', head,
          f'{"RNE column by column (Walker-Orin 1)":38s} {fmt("rne", "A")} {2737:6d}',
          f'{"Full explicit model":38s} {fmt("full", "A")} {278:6d}',
          f'{"Izaguirre and Paul simplified model":38s} {"(not implemented)":>30s} {58:6d}',
          f'{"Abbreviated explicit model":38s} {fmt("abbreviated", "A")} {25:6d}']  # fmt: skip
    note = ('mul/add/total: the operations the code performs; specialised: those left\n'
            'when the operations with an exact 0 or 1 of the code are folded')
    return '\n'.join(t1 + [''] + t3 + [note])


def _abbrev_table() -> str:
    lines = ['Abbreviated vs full model (same constants), 20000 random states',
             f'{"constants":10s} {"median":>8s} {"p95":>8s} {"max":>8s}   RMS per joint [N m]']
    for name in ('measured', 'table_a3'):
        e = abbreviated_error(name)
        rms = ' '.join(f'{x:7.4f}' for x in e['rms_per_joint'])
        lines.append(f'{name:10s} {e["median"]:8.2%} {e["p95"]:8.2%} {e["max"]:8.2%}   {rms}')
    return '\n'.join(lines)


def main() -> None:
    print(_constants_table(), end='\n\n')
    print(_counts_table(operation_counts(), operation_counts(specialised=True)), end='\n\n')
    print(_abbrev_table())
