"""
The planning process's memory over many plans (issue 18: what grows in the soak), with no
ROS and no loop: hours of the soak's Cartesian targets in minutes.

    .venv/bin/python bench/bench_plan_memory.py [--plans 20000] [--every 500] [--seed 18]
        [--in-process] [--out bench/out/plan_memory.json]

One :class:`~puma560_control.servo.plan_worker.PlanWorker` (the servo's planning process,
the real child) is asked for plans back to back, as the soak's client asks the servo: the
tool 5 to 15 cm from where the arm stands, in a random direction, the same orientation,
each planned from the end of the last one reached (a refused one leaves the arm where it
is), and a new planner (a run-time parameter change: the Cartesian speed limit scaled by
0.5-1) every 50 plans. The child's RSS (VmRSS of /proc/<pid>/status) is read every
``--every`` plans. ``--in-process``: the child's own plan function
(``plan_worker._Child.answer``) in this process instead, the same plans, and then this
process's tuple free lists at the start and at the end as well (``benchutil.tuple_free_lists``:
a child cannot be asked for them), the share of the RSS rise that is CPython keeping freed
tuples for reuse.

Report (printed, and the JSON): the RSS series; its growth per 1000 plans over each tenth
of the run (least squares), and over the second half; the plans' median time; and what the
run stands for at the soak's rate (the 30-minute soak asked for 400 targets: one every
4.5 s). A growth per plan that falls towards zero is an allocator filling its pools to the
high-water mark of the plans' temporaries; a leak keeps its pace. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import (  # noqa: E402
    OUT,
    free_list_change,
    machine_line,
    rss_kb,
    tuple_free_lists,
)

from puma560_control.servo.cartesian_trajectory import (  # noqa: E402
    CARTESIAN_LIMITS,
    CartesianPlanner,
    PoseRejected,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.servo.plan_worker import PlanWorker, _Child  # noqa: E402
from puma560_dynamics.rotations import quat_from_matrix  # noqa: E402
from puma560_dynamics.tool_kinematics import ToolKinematics  # noqa: E402

SOAK_TARGETS_PER_H = 400 / 0.5  # the 30-minute soak's Cartesian targets (one goal in three)
Q_START = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])


class InProcess:
    """The planning child's plan function (``_Child.answer``, what the child's loop calls
    for each message) in this process, behind :class:`PlanWorker`'s ``plan``."""

    def __init__(self):
        self.pid = os.getpid()
        self._child = _Child()
        self._planner, self._token = None, 0

    def plan(self, planner, target, start_time, start, q_start):
        if planner is not self._planner:
            self._planner, self._token = planner, self._token + 1
            self._child.answer(('planner', self._token, planner))
        kind, value = self._child.answer(('plan', self._token, target, start_time, start,
                                          q_start))  # fmt: skip
        if kind == 'ok':
            return value[0]
        if kind == 'rejected':
            raise value
        raise ValueError(f'the plan function answered {kind}: {value}')

    def close(self) -> None:
        pass


def per_1000(series: list[tuple[int, int]]) -> float | None:
    """Least-squares growth [kB per 1000 plans] of (plans, rss [kB])."""
    if len(series) < 3:
        return None
    n, r = np.array(series, dtype=float).T
    return float(np.polyfit(n, r, 1)[0] * 1000.0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--plans', type=int, default=20000)
    ap.add_argument('--every', type=int, default=500, help='plans between RSS samples')
    ap.add_argument('--seed', type=int, default=18)
    ap.add_argument('--in-process', action='store_true',
                    help="the child's plan function in this process (and its tuple free "
                         'lists)')
    ap.add_argument('--out', type=Path, default=None,
                    help='default bench/out/plan_memory.json (--in-process: '
                         'plan_memory_in_process.json)')
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = OUT / ('plan_memory_in_process.json' if args.in_process else
                          'plan_memory.json')
    if args.plans < 20 * args.every:
        ap.error('--plans must be at least 20 x --every (three samples a tenth, for its '
                 'growth)')
    rng = np.random.default_rng(args.seed)
    kin = ToolKinematics()
    worker = InProcess() if args.in_process else PlanWorker()
    free_start = tuple_free_lists() if args.in_process else None
    try:
        planner = CartesianPlanner(kin)
        q = Q_START.copy()
        series, times, refused = [], [], 0
        for k in range(args.plans + 1):
            if k % 50 == 0 and k:
                planner = CartesianPlanner(kin, CARTESIAN_LIMITS.scaled(rng.uniform(0.5, 1.0)))
            T = kin.fk(q)
            d = rng.normal(size=3)
            d *= rng.uniform(0.05, 0.15) / np.linalg.norm(d)
            t0 = time.perf_counter()
            try:
                target = validate_pose(T[:3, 3] + d, quat_from_matrix(T[:3, :3]))
                traj = worker.plan(planner, target, 0.0,
                                   joint_to_cartesian(kin, q, np.zeros(6), np.zeros(6)), q)
                q = np.array(traj.path_q[-1], dtype=float)
            except (PoseRejected, ValueError):
                refused += 1
            times.append(time.perf_counter() - t0)
            if k % args.every == 0:
                rss = rss_kb(worker.pid)
                if rss is None:
                    raise RuntimeError(f'the planning process (pid {worker.pid}) is gone')
                series.append((k, rss))
        free_end = tuple_free_lists() if args.in_process else None
    finally:
        worker.close()
    tenth = args.plans / 10
    parts = [per_1000([(n, r) for n, r in series if i * tenth <= n <= (i + 1) * tenth])
             for i in range(10)]
    half = per_1000([(n, r) for n, r in series if n >= args.plans / 2])
    report = {'machine': machine_line(), 'plans': args.plans, 'refused': refused,
              'plan_ms_median': 1e3 * float(np.median(times)), 'rss_kb': series,
              'growth_kb_per_1000_by_tenth': parts, 'growth_kb_per_1000_second_half': half,
              'soak_hours': args.plans / SOAK_TARGETS_PER_H,
              'in_process': args.in_process}
    if args.in_process:
        report['tuple_free_lists'], report['tuple_free_list_kb'], free_line = free_list_change(
            free_start, free_end)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(report['machine'])
    print(f'{args.plans} plans ({refused} refused), median {report["plan_ms_median"]:.2f} ms '
          f'a plan: {report["soak_hours"]:.1f} h of the soak\'s targets')
    who = "this process (the child's plan function)" if args.in_process else 'planning process'
    print(f'{who} RSS: {series[0][1]} kB after the first plan, {series[-1][1]} kB at the end')
    print('growth per 1000 plans, by tenth [kB]: '
          + ', '.join('n/a' if g is None else f'{g:.0f}' for g in parts))
    print(f'second half: {half:.1f} kB per 1000 plans '
          f"({half * SOAK_TARGETS_PER_H / 1000:.0f} kB/h at the soak's rate)")
    if args.in_process:
        print(free_line)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
