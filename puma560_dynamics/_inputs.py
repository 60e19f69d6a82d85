"""Validation of the joint-space arrays every public function takes."""

from __future__ import annotations

import numpy as np

from ._jit import kernel


def joint_array(x, name: str) -> tuple[np.ndarray, bool]:
    """
    Check one joint-space argument: (6,) or (N, 6), finite, real.

    Returns the array as C-contiguous float64 and whether it is batched. Raises ValueError
    naming ``name`` and the reason otherwise.
    """
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous:
        a = x
    else:
        try:
            a = np.ascontiguousarray(x, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'{name} must be an array of joint values: {exc}') from None
    if a.ndim == 1:
        if a.shape[0] != 6:
            raise ValueError(f'{name} must have shape (6,) or (N, 6), got {a.shape}')
        batched = False
    elif a.ndim == 2:
        if a.shape[1] != 6:
            raise ValueError(f'{name} must have shape (6,) or (N, 6), got {a.shape}')
        batched = True
    else:
        raise ValueError(f'{name} must have shape (6,) or (N, 6), got {a.shape}')
    if not np.isfinite(a).all():
        raise ValueError(f'{name} contains NaN or infinite values')
    return a, batched


def finite_array(x, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """x as a float64 array of exactly ``shape`` with finite values; ValueError naming
    ``name`` and the reason otherwise."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be numeric: {exc}') from None
    if a.shape != shape:
        raise ValueError(f'{name} must have shape {shape}, got {a.shape}')
    if not np.isfinite(a).all():
        raise ValueError(f'{name} contains NaN or infinite values')
    return a


def joint_arrays(**arrays) -> tuple[list[np.ndarray], bool]:
    """Validate several joint arrays that must share one shape."""
    out = []
    shape = None
    batched = False
    for name, x in arrays.items():
        a, batched = joint_array(x, name)
        if shape is not None and a.shape != shape:
            names = ', '.join(arrays)
            raise ValueError(f'{names} must have the same shape, got {shape} and {a.shape}')
        shape = a.shape
        out.append(a)
    return out, batched


@kernel
def check_joint_arrays(q, qd, qdd):
    """0 if q, qd, qdd are (6,) and finite, else 1 + the index of the first bad one."""
    if q.shape[0] != 6:
        return 1
    if qd.shape[0] != 6:
        return 2
    if qdd.shape[0] != 6:
        return 3
    for i in range(6):
        if not np.isfinite(q[i]):
            return 1
        if not np.isfinite(qd[i]):
            return 2
        if not np.isfinite(qdd[i]):
            return 3
    return 0


@kernel
def first_bad_row(Q):
    """Index of the first row of Q (N, 6) with a NaN or inf, or -1."""
    for n in range(Q.shape[0]):
        for i in range(6):
            if not np.isfinite(Q[n, i]):
                return n
    return -1


def as_batch(q, name: str = 'q') -> tuple[np.ndarray, bool]:
    """
    q as an (N, 6) float64 C-contiguous array (a view when it already is one) and whether
    it was batched. Shapes and types are checked here; finiteness is left to the compiled
    kernel (:func:`first_bad_row`), whose caller then reports with :func:`joint_array`.
    """
    if (type(q) is np.ndarray and q.dtype == np.float64 and q.shape[-1:] == (6,)
            and q.ndim <= 2 and q.flags.c_contiguous):
        return q.reshape(-1, 6), q.ndim == 2
    a, batched = joint_array(q, name)
    return a.reshape(-1, 6), batched
