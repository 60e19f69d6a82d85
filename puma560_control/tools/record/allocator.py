"""
The recorder process's C allocator: a fixed mmap threshold (:func:`fix_mmap_threshold`)
and glibc's own account of its heap (:func:`malloc_info`).

Why: the writer thread makes a few buffers of about a chunk (1 MB) per chunk: the chunk's
bytes as mcap's BytesIO grows them, their copy, zstd's context and output. glibc serves a
block that large by mmap at first, but its threshold is dynamic: freeing a mmapped block
raises the threshold to that block's size (up to 32 MB on 64-bit), so from the first
chunk on these buffers are carved out of the thread's arena, between small blocks that
outlive them. The holes left are kept (an arena only shrinks from its top), and the
arena grows by a step whenever a new combination of sizes does not fit in them: the
recorder's RSS rose in steps over its first minutes. A threshold set by mallopt stays
where it is set (mallopt(3): setting it disables the dynamic adjustment), so every
block of 128 kB or more is mmapped and given back when freed. The cost is a map and an
unmap per large buffer, a few per chunk (about one chunk a second at the demo's rates).

Only glibc has these knobs; elsewhere both functions say so (False, None) and change
nothing. The setting is per process: the ``record`` command sets it at start; a
Recorder embedded in another process leaves that process's allocator alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ['MMAP_THRESHOLD', 'fix_mmap_threshold', 'malloc_info']

MMAP_THRESHOLD = 128 * 1024  # [bytes] glibc's default starting value, held fixed
_M_MMAP_THRESHOLD = -3  # malloc.h
_MALLINFO2 = ('arena', 'ordblks', 'smblks', 'hblks', 'hblkhd', 'usmblks', 'fsmblks',
              'uordblks', 'fordblks', 'keepcost')  # fmt: skip


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in _MALLINFO2]


def _libc():
    """The process's C library, or None if it cannot be loaded."""
    try:
        return ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6')
    except OSError:
        return None


def fix_mmap_threshold(nbytes: int = MMAP_THRESHOLD, libc=None) -> bool:
    """Hold glibc's mmap threshold at ``nbytes`` [bytes] for this process (module
    docstring); True if the C library took it, False where there is no such setting.
    ValueError if ``nbytes`` is not an int in [4096, 32 MiB] (glibc's own range)."""
    if not isinstance(nbytes, int) or not 4096 <= nbytes <= 32 * 1024 * 1024:
        raise ValueError(f'nbytes must be an int in [4096, 33554432], got {nbytes!r}')
    libc = _libc() if libc is None else libc
    mallopt = getattr(libc, 'mallopt', None)
    if mallopt is None:
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt(_M_MMAP_THRESHOLD, nbytes) == 1


def malloc_info(libc=None) -> dict[str, int] | None:
    """glibc's mallinfo2() over all arenas [bytes]: 'arena' (taken from the system by
    brk or an arena's heap), 'in_use' and 'free' (of that), 'mmapped' (blocks mapped on
    their own); None without mallinfo2 (not glibc, or glibc < 2.33)."""
    libc = _libc() if libc is None else libc
    func = getattr(libc, 'mallinfo2', None)
    if func is None:
        return None
    func.argtypes, func.restype = (), _Mallinfo2
    m = func()
    return {'arena': m.arena, 'in_use': m.uordblks, 'free': m.fordblks, 'mmapped': m.hblkhd}
