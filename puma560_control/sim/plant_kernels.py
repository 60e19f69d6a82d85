"""
The simulated arm's per-period checks, compiled: a 1 kHz period pays about a microsecond for
each small numpy call, and the plant's step made six of them (shape and finiteness of the
command, saturation, the divergence check) around a MuJoCo step of ~15 us. Each kernel
gives what its numpy form gives, to the bit (``test/test_plants.py``).

Kept in their own file for numba's cache (it checks the timestamp of the file that defines
an entry point, :mod:`puma560_control.servo.kernels`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import puma560_dynamics._jit  # noqa: F401  (sets the numba cache directory first)

__all__ = ['saturate_into', 'all_finite']


@njit(cache=True)
def saturate_into(tau, limit, out) -> bool:
    """out = tau clipped to +-limit (``np.clip(tau, -limit, limit)``, Table 7's maximum
    torque); False, and out unspecified, if an entry of tau is not finite."""
    for i in range(tau.shape[0]):
        x = tau[i]
        if not np.isfinite(x):
            return False
        out[i] = min(max(x, -limit[i]), limit[i])
    return True


@njit(cache=True)
def all_finite(a, b) -> bool:
    """Every entry of a and of b is finite (the plant's divergence check)."""
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not np.isfinite(b[i]):
            return False
    return True
