"""
Helpers shared by the loop benchmarks (bench_control_quality, bench_servo_loop,
bench_distributed, ...): the machine description, plain-text tables, output paths, a
process's RSS and its tuple free lists, and the ROS isolation every benchmark sets before
rclpy is imported.

Run on its own it prints the machine description (so ``make bench``, which runs every
``bench/*.py``, runs it harmlessly).
"""

from __future__ import annotations

import os
import platform
import random
import re
import sys
import tempfile
from pathlib import Path

from puma560_control.tools.ros_domain import isolate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / 'bench' / 'out'
CONFIG = ROOT / 'config' / 'puma560.yaml'
BIN = Path(sys.executable).parent  # the venv's console scripts


def isolate_ros(localhost: bool = True) -> int:
    """A free ROS_DOMAIN_ID (:func:`puma560_control.tools.ros_domain.pick_domain`: 1..101, not used
    by a running participant) and, by default, discovery on loopback only. Call before
    importing rclpy. Returns the domain id."""
    return isolate(localhost=localhost, rng=random.Random(os.getpid() ^ 0x560))


def rss_kb(pid: int) -> int | None:
    """The resident set of process ``pid`` [kB] (VmRSS of /proc/<pid>/status); None when it
    is gone or has none (a zombie)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except OSError:
        return None
    return None


GC_HEADER = 16  # bytes before a tuple object (PyGC_Head), allocated with it
_FREE_TUPLES = re.compile(r'^\s*([\d,]+) free (\d+)-sized PyTupleObjects \* (\d+) bytes each')


def tuple_free_lists() -> dict[int, tuple[int, int]]:
    """
    This process's tuple free lists now: {items: (count, bytes)}, from
    ``sys._debugmallocstats`` (which writes to file descriptor 2, read back here); bytes are
    count x (the object's size + its GC header). CPython (3.11) keeps a freed tuple of 1 to
    20 items on the free list of its size, at most 2000 a size, for the next tuple of that
    size, instead of returning it to the allocator: up to 4.96 MB that a process's RSS holds
    once the lists are full and that tracemalloc still counts where each tuple was made.
    """
    with tempfile.TemporaryFile(mode='w+b') as f:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(f.fileno(), 2)
            sys._debugmallocstats()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        f.seek(0)
        text = f.read().decode(errors='replace')
    out = {}
    for line in text.splitlines():
        m = _FREE_TUPLES.match(line)
        if m:
            count, items, size = int(m[1].replace(',', '')), int(m[2]), int(m[3])
            out[items] = (count, count * (size + GC_HEADER))
    if not out:
        raise RuntimeError('sys._debugmallocstats printed no tuple free lists (a Python '
                           'other than CPython 3.11?)')
    return out


def free_list_change(start: dict[int, tuple[int, int]],
                     end: dict[int, tuple[int, int]]) -> tuple[dict, dict, str]:
    """Two :func:`tuple_free_lists` readings compared: ({items: {'start': (count, bytes),
    'end': ...}}, {'start': kB, 'end': kB}, a line naming the sizes grown by >= 100)."""
    by_size = {n: {'start': start.get(n, (0, 0)), 'end': end.get(n, (0, 0))}
               for n in sorted(set(start) | set(end))}
    kb = {k: sum(v[1] for v in f.values()) / 1024 for k, f in (('start', start), ('end', end))}
    grew = [(n, v['start'][0], v['end'][0]) for n, v in by_size.items()
            if v['end'][0] - v['start'][0] >= 100]
    line = (f"tuple free lists: {kb['start']:.0f} kB at the start, {kb['end']:.0f} kB at the "
            'end; grown by >= 100: '
            + (', '.join(f'{n}-tuples {a} -> {b}' for n, a, b in grew) or 'none'))
    return by_size, kb, line


def machine_info() -> dict:
    """CPU model, cores (total and usable), load average now, platform and Python."""
    cpu = 'unknown'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = None
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {'cpu': cpu, 'cores': os.cpu_count(), 'cores_usable': usable, 'loadavg': load,
            'platform': platform.platform(), 'python': platform.python_version()}  # fmt: skip


def machine_line(info: dict | None = None) -> str:
    m = info or machine_info()
    load = m['loadavg']
    load_s = '/'.join(f'{x:.2f}' for x in load) if load else '?'
    return (f'machine: {m["cpu"]}, {m["cores"]} cores ({m["cores_usable"]} usable), '
            f'load average (1/5/15 min) {load_s}')  # fmt: skip


def loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def fmt_table(headers, rows, title: str | None = None) -> str:
    """A plain-text table: first column left-aligned, the others right-aligned."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]

    def render(r):
        return '  '.join(c.ljust(w) if i == 0 else c.rjust(w)
                         for i, (c, w) in enumerate(zip(r, widths, strict=True)))  # fmt: skip

    out = [] if title is None else [title]
    out += [render(cells[0]), '  '.join('-' * w for w in widths)]
    out += [render(r) for r in cells[1:]]
    return '\n'.join(out)


def fmt_markdown(headers, rows) -> str:
    """The same table as GitHub markdown (for docs/RESULTS.md)."""
    lines = ['| ' + ' | '.join(str(h) for h in headers) + ' |',
             '|' + '|'.join('---' for _ in headers) + '|']  # fmt: skip
    lines += ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]
    return '\n'.join(lines)


def sig(x: float, digits: int = 3) -> str:
    """x with ``digits`` significant digits, never in exponent form for 1e-4 <= |x| < 1e6."""
    if x != x:  # NaN
        return 'nan'
    if x == 0:
        return '0'
    from math import floor, log10

    decimals = max(0, digits - 1 - floor(log10(abs(x))))
    return f'{x:.{decimals}f}'


if __name__ == '__main__':
    print(machine_line())
