"""
The values check of a ``dynamics_terms`` message, compiled: :func:`terms_ok` says in one
numba call whether the flat ``data`` (175,) or (429,) certainly passes the Python checks of
:func:`terms_msg.parse` (:func:`terms_msg.check_terms`, :func:`task_terms.check` and the
source's finiteness). It answers ok / not ok only: on not ok, ``parse`` runs the Python
checks, which give the reason, or accept (they are the authority). So this test may refuse
what they accept (it then costs their time), never the reverse. No ROS here.

It is at least as strict as each Python check:

- all values finite: the union of the blocks the Python checks test (every block, the
  stamp and the source included), so the same set;
- A (and Lambda) symmetric: ``|M_ij - M_ji| <= 1e-9 max(1, max|M|)``, the same floating-point
  operations as :func:`blocks.check_symmetric_pd`, so the same decision;
- A (and Lambda) positive definite: LAPACK's Cholesky (``np.linalg.cholesky``) fails only if
  the diagonally scaled H = D^-1/2 M D^-1/2 (D = diag M) has lambda_min(H) below about
  n gamma_(n+1) ~ 5e-15 for n = 6, whatever the order of its sums (Demmel's condition,
  N. J. Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., ch. 10). The
  Cholesky written out here factors H - PD_MARGIN I and requires every pivot > 0: its
  backward error (the same chapter) is below 5e-15 in norm, so success proves
  lambda_min(H) > PD_MARGIN - 1e-14, far above LAPACK's threshold. It is done on the lower
  and on the upper triangle (LAPACK reads one of them), and only for diagonals within
  [DIAG_MIN, DIAG_MAX] (no overflow or underflow in either factorization);
- damping finite and >= 0, measures >= 0: the same comparisons;
- J Jbar = I to 1e-6 when damping == 0: the entries of the product here and numpy's (BLAS)
  differ by at most 2 gamma_6 sum_k |J_ik Jbar_kj| (~1.4e-15 of it); each error plus
  1e-12 (1 + sum_k |J_ik Jbar_kj|) must be <= 1e-6.

The block offsets are written here, in the file that defines the kernel (numba's cache is
invalidated by this file's timestamp only), and checked against
:data:`terms_msg.TASK_LAYOUT` on import. ``test/test_terms_check.py`` holds both paths to
the same verdict on random valid and bad messages, and the compiled test to never accept a
near-singular A or Lambda that LAPACK refuses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import puma560_dynamics._jit  # noqa: F401  (sets the numba cache directory first)
from puma560_control.wire import terms_msg

__all__ = ['terms_ok', 'PD_MARGIN', 'DIAG_MIN', 'DIAG_MAX']

PD_MARGIN = 1e-10  # [-] lambda_min of the diagonally scaled matrix must exceed this
DIAG_MIN, DIAG_MAX = 1e-100, 1e100  # diagonals outside: left to the Python check
JJBAR_TOLERANCE = 1e-6  # task_terms.check's
JJBAR_MARGIN = 1e-12  # per unit of sum |J_ik Jbar_kj|: far above the 1.4e-15 of rounding
SYMMETRY_TOLERANCE = 1e-9  # blocks.check_symmetric_pd's

# offsets in data (terms_msg.TASK_LAYOUT, checked below)
_STAMP, _A, _SIZE = 0, 7, 175
_J, _JBAR, _LAMBDA, _MEASURES, _DAMPING, _TASK_SIZE = 175, 211, 247, 409, 412, 429
_expected = {'stamp': _STAMP, 'A': _A, 'J': _J, 'Jbar': _JBAR, 'Lambda': _LAMBDA,
             'measures': _MEASURES, 'damping': _DAMPING}  # fmt: skip
_got = {label: stride for label, _, stride in terms_msg.TASK_LAYOUT if label in _expected}
if (_got != _expected or sum(n for _, n, _ in terms_msg.LAYOUT) != _SIZE
        or sum(n for _, n, _ in terms_msg.TASK_LAYOUT) != _TASK_SIZE):  # fmt: skip
    raise ImportError(f'terms_check: block offsets {_expected} differ from those of '
                      f'terms_msg.TASK_LAYOUT {_got}')


@njit(cache=True)
def _symmetric(d, at):
    """Whether the row-major 6 x 6 block at ``at`` is symmetric as check_symmetric_pd
    decides it."""
    scale = 1.0
    for k in range(36):
        scale = max(scale, abs(d[at + k]))
    tol = SYMMETRY_TOLERANCE * scale
    for i in range(6):
        for j in range(i):
            if abs(d[at + 6 * i + j] - d[at + 6 * j + i]) > tol:
                return False
    return True


@njit(cache=True)
def _certainly_pd(d, at, upper, s, L):
    """Whether H - PD_MARGIN I is positive definite, H the block at ``at`` scaled by
    s = diag^-1/2, read from its lower (``upper`` False) or upper triangle. L: (6, 6) work."""
    for j in range(6):
        acc = 1.0 - PD_MARGIN  # H_jj = 1
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 0.0:  # NaN refused too
            return False
        ljj = np.sqrt(acc)
        L[j, j] = ljj
        for i in range(j + 1, 6):
            m = d[at + 6 * j + i] if upper else d[at + 6 * i + j]
            x = m * s[i] * s[j]
            for k in range(j):
                x -= L[i, k] * L[j, k]
            L[i, j] = x / ljj
    return True


@njit(cache=True)
def _spd(d, at, s, L):
    """check_symmetric_pd of the block at ``at``, never more permissive (module docstring)."""
    if not _symmetric(d, at):
        return False
    for i in range(6):
        a = d[at + 7 * i]
        if not (a >= DIAG_MIN and a <= DIAG_MAX):
            return False
        s[i] = 1.0 / np.sqrt(a)
    return _certainly_pd(d, at, False, s, L) and _certainly_pd(d, at, True, s, L)


@njit(cache=True)
def terms_ok(data):
    """
    Whether ``data`` (175,) or (429,) float64, a dynamics_terms message's values, certainly
    passes the Python checks of :func:`terms_msg.parse`: True only if they accept it; False
    when they refuse it, and rarely when they accept it (module docstring).
    """
    n = data.shape[0]
    if n != _SIZE and n != _TASK_SIZE:
        return False
    for k in range(n):
        if not np.isfinite(data[k]):
            return False
    s = np.empty(6)
    L = np.empty((6, 6))
    if not _spd(data, _A, s, L):
        return False
    if n == _SIZE:
        return True
    damping = data[_DAMPING]
    if not damping >= 0.0:
        return False
    for k in range(3):
        if data[_MEASURES + k] < 0.0:
            return False
    if not _spd(data, _LAMBDA, s, L):
        return False
    if damping == 0.0:
        for i in range(6):
            for j in range(6):
                c = 0.0
                size = 0.0
                for k in range(6):
                    p = data[_J + 6 * i + k] * data[_JBAR + 6 * k + j]
                    c += p
                    size += abs(p)
                err = abs(c - (1.0 if i == j else 0.0))
                if not err + JJBAR_MARGIN * (1.0 + size) <= JJBAR_TOLERANCE:
                    return False
    return True
