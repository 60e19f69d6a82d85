"""
Kernels written once, run four ways.

Every numeric kernel of this package is straight-line code that uses only ``+``, ``-``, ``*``,
``np.sin``/``np.cos`` and tuples. The same source therefore runs

- compiled by numba (``njit`` entry points built on ``register_jitable`` kernels): the fast
  single-state path;
- as plain Python on floats;
- as plain Python on ``(N,)`` numpy arrays: the batched path;
- as plain Python on :class:`puma560_dynamics.opcount.Traced` values: the operation counts
  of Tables 1 and 3 are measured on the code that runs, not counted by hand.
"""

from numba.extending import register_jitable

kernel = register_jitable

__all__ = ['kernel']
