"""
Kernels written once, run four ways; and a numba cache that cannot go stale.

Every numeric kernel of this package is straight-line code that uses only ``+``, ``-``, ``*``,
``np.sin``/``np.cos`` and tuples. The same source therefore runs

- compiled by numba (``njit`` entry points built on ``register_jitable`` kernels): the fast
  single-state and batched paths;
- as plain Python on floats;
- as plain Python on ``(N,)`` numpy arrays;
- as plain Python on :class:`puma560_dynamics.opcount.Traced` values: the operation counts
  of Tables 1 and 3 are measured on the code that runs, not counted by hand.

numba's on-disk cache (``cache=True``) is invalidated only by the timestamp of the file that
defines each entry point, not by the kernels it inlines from other files (``_tables.py``,
``_eq1.py``, ``trig.py``), so an edited table could run stale compiled code. The cache is
therefore kept in a directory named after a hash of this package's sources and numba's
version: under ``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME`` (``~/.cache``)
``/puma560/numba``. This must run before any entry point is defined, so every module that
defines one imports this module first.
"""

import hashlib
import os
from pathlib import Path

import numba
from numba.extending import register_jitable

kernel = register_jitable


def _cache_dir() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for f in sorted(Path(__file__).parent.glob('*.py')):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    base = os.environ.get('NUMBA_CACHE_DIR') or os.path.join(
        os.environ.get('XDG_CACHE_HOME') or os.path.expanduser('~/.cache'), 'puma560', 'numba')
    return os.path.join(base, h.hexdigest()[:16])


numba.config.CACHE_DIR = _cache_dir()

__all__ = ['kernel']
