"""
Opt-in heap snapshots of a node process, to find what grows in a long run (issue 18's soak).

``PUMA560_TRACEMALLOC=DIR`` in a node's or the container's environment starts
:mod:`tracemalloc` before rclpy and the nodes, and the spin loop writes a snapshot
``DIR/<prog>-<pid>-<k>.tm`` every ``PUMA560_TRACEMALLOC_PERIOD_S`` seconds (default 60) and
one at exit; ``PUMA560_TRACEMALLOC_FRAMES`` (default 8) is the traceback depth kept.
:func:`top_growth` compares two snapshots (``bench/bench_soak.py --tracemalloc DIR`` does,
per process, over the run after its warm-up). Unset, nothing is imported or traced.

Only allocations through Python's allocator are seen (objects, numpy arrays' data); what
rclpy's C++ layer, the DDS middleware or numba allocate natively is not, so RSS growth that
no snapshot shows is native. Not for timing runs: tracing slows every allocation and a dump
holds the loop's thread for a fraction of a second.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path

__all__ = ['ENV_DIR', 'ENV_PERIOD', 'ENV_FRAMES', 'HeapSnapshots', 'top_growth']

ENV_DIR = 'PUMA560_TRACEMALLOC'
ENV_PERIOD = 'PUMA560_TRACEMALLOC_PERIOD_S'
ENV_FRAMES = 'PUMA560_TRACEMALLOC_FRAMES'


def _number(env: Mapping[str, str], name: str, default: float, cast, ok, rule: str):
    raw = env.get(name)
    if raw is None or raw == '':
        return default
    try:
        value = cast(raw)
    except ValueError:
        raise ValueError(f'{name} must be {rule}, got {raw!r}') from None
    if not ok(value):
        raise ValueError(f'{name} must be {rule}, got {raw!r}')
    return value


class HeapSnapshots:
    """Periodic tracemalloc snapshots of this process into ``directory`` (module docstring);
    :meth:`poll` from the spin loop, :meth:`close` at exit."""

    def __init__(self, directory: Path, prog: str, period_s: float = 60.0, frames: int = 8,
                 clock: Callable[[], float] = time.monotonic):  # fmt: skip
        import tracemalloc

        if not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f'period_s must be finite and > 0, got {period_s}')
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.prefix = f'{prog}-{os.getpid()}'
        self.period_s = float(period_s)
        self._clock = clock
        self._next = clock() + self.period_s
        self.count = 0  # snapshots written
        self._tm = tracemalloc
        self._started = not tracemalloc.is_tracing()  # else someone else's tracing: left on
        if self._started:
            tracemalloc.start(int(frames))

    @classmethod
    def from_env(cls, prog: str, env: Mapping[str, str] | None = None) -> HeapSnapshots | None:
        """The snapshots ``env`` (default ``os.environ``) asks for, or None if
        ``PUMA560_TRACEMALLOC`` is unset or empty. ValueError naming the variable if a value
        is not usable."""
        env = os.environ if env is None else env
        directory = env.get(ENV_DIR)
        if not directory:
            return None
        period = _number(env, ENV_PERIOD, 60.0, float, lambda v: math.isfinite(v) and v > 0,
                         'a number of seconds > 0')  # fmt: skip
        frames = _number(env, ENV_FRAMES, 8, int, lambda v: 1 <= v <= 100,
                         'an integer in [1, 100]')  # fmt: skip
        return cls(Path(directory), prog, period, frames)

    def dump(self) -> Path:
        """Write one snapshot now (tracemalloc's own allocations left out); its path."""
        snap = self._tm.take_snapshot().filter_traces(
            (self._tm.Filter(False, self._tm.__file__),))
        path = self.directory / f'{self.prefix}-{self.count:03d}.tm'
        snap.dump(str(path))
        self.count += 1
        return path

    def poll(self) -> Path | None:
        """A snapshot if a period has passed since the last one (its path), else None."""
        now = self._clock()
        if now < self._next:
            return None
        self._next = now + self.period_s
        return self.dump()

    def close(self) -> None:
        """The last snapshot, then stop tracing (if it was started here)."""
        self.dump()
        if self._started:
            self._tm.stop()


def top_growth(before: str | Path, after: str | Path, top: int = 15,
               key: str = 'traceback', frames: int = 4) -> list[str]:  # fmt: skip
    """The ``top`` allocation sites that grew most from snapshot ``before`` to ``after``,
    one text line each: size change [kB], count change, the site (``key`` 'lineno': the
    allocating line; 'traceback': up to ``frames`` innermost frames, innermost first)."""
    import tracemalloc

    a = tracemalloc.Snapshot.load(str(before))
    b = tracemalloc.Snapshot.load(str(after))
    diff = b.compare_to(a, key)
    diff.sort(key=lambda s: s.size_diff, reverse=True)
    out = [f'total {sum(s.size for s in diff) / 1024:.1f} kB traced, '
           f'{sum(s.size_diff for s in diff) / 1024:+.1f} kB from {Path(before).name} to '
           f'{Path(after).name}']  # fmt: skip
    for s in diff[:top]:
        where = ' <- '.join(f'{Path(f.filename).name}:{f.lineno}'
                            for f in reversed(list(s.traceback)[-frames:]))  # fmt: skip
        out.append(f'{s.size_diff / 1024:+9.1f} kB {s.count_diff:+7d}  {where}')
    return out
