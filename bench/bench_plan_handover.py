"""
The planning thread's time in the servo's own interpreter per Cartesian target, with the
path check in the planning process (``planning: process``, issue 17), before and after the
target's start state moved into that process, in one run (ROS-free: no node, no executor).

    PYTHONPATH=$PWD python bench/bench_plan_handover.py [--targets 210] [--interval 0.05]

A :class:`ServoCore` as servo_node builds it for ``planning: process`` (``planning='thread'``,
its planning process started with :meth:`ServoCore.start_worker`, a planning thread calling
:meth:`ServoCore.plan_next`, the switch interval servo_node sets), fed a stream of targets
2 cm apart (a teleop stream: a circle of 0.1 m in the y-z plane below the arm's start pose,
the orientation swinging 0.1 rad about z) every ``--interval`` s of state time, so that each
replaces a motion under way. This thread plays the period's thread: it feeds a joint state
near the reference's joint image, submits the target, waits for its plan and swaps it in
at its t_swap (a state at t_swap, one period).

Targets alternate between the two ways of starting a plan:

- before: the active reference's ``origin`` cleared, so :meth:`PlanWorker.plan_from` does
  not ask and the core computes the start state here (the reference's sample and its IK),
  the path check in the process: this change's fallback, what every target did before it;
- after: the start computed in the process on its copy of the reference.

Per target: ``wall`` = the plan's wall time in the planning thread (``ServoCore._plan_s``:
from taking the request to its trajectory) minus the time it was blocked in the socket's
read (``PlanWorker.wait_s``) and waiting for a period's end (``PlanHandover.window_s``: this
thread calls ``ServoCore.after_period`` every 0.5 ms while it waits for the plan), i.e. the
time it ran Python here, holding the interpreter lock (or waiting for it); ``cpu`` = the
planning thread's CPU time over the same target (its thread CPU clock, from the submit to
the offered plan: while blocked it uses none); ``recv``
= the time blocked waiting for the child. Median and p99 over the targets of each kind
(the first few, and the first from the joint reference, left out), with the machine's load
before and after. Writes ``bench/out/plan_handover.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from benchutil import OUT, fmt_table, loadavg, machine_info, machine_line  # noqa: E402

from puma560_control.servo.cartesian_trajectory import validate_pose  # noqa: E402
from puma560_control.servo.reference import reference_start  # noqa: E402
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore  # noqa: E402
from puma560_control.servo.trajectory import PUMA560_LIMITS  # noqa: E402
from puma560_dynamics.rotations import exp_so3, quat_from_matrix  # noqa: E402

NAMES = [f'joint_{i}' for i in range(1, 7)]
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
SWITCH_INTERVAL_S = 0.0002  # [s] as servo_node sets it with a planning thread
WARM = 4  # targets left out at the start (the first from the joint reference among them)
MODES = ('before', 'after')


def stream(kin, n: int):
    """n targets 2 cm apart on a circle of 0.1 m in the y-z plane (module docstring)."""
    T = kin.fk(Q0)
    centre = T[:3, 3] + [-0.1, -0.1, -0.15]
    out = []
    for k in range(1, n + 1):
        a = 0.2 * k  # the chord 2 x 0.1 m x sin(0.1): 2 cm
        p = centre + 0.1 * np.array([0.0, math.cos(a), math.sin(a)])
        R = exp_so3([0.0, 0.0, 0.1 * math.sin(a)]) @ T[:3, :3]
        out.append(validate_pose(p, quat_from_matrix(R)))
    return out


def planning_loop(core: ServoCore, stop: threading.Event) -> None:
    while not stop.is_set():
        core.plan_next(0.2)


def run(n_per_mode: int, interval: float) -> dict:
    logs = []
    log = Log(*(lambda m, lv=lv: logs.append((lv, m)) for lv in ('info', 'warn', 'error')))
    core = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, local_model=True,
                                 planning='thread'), log)  # fmt: skip
    if not core.start_worker():
        raise SystemExit(f'the planning process did not start: {logs}')
    w = core.worker
    started = next(m for _, m in logs if 'planning process started' in m)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    stop = threading.Event()
    th = threading.Thread(target=planning_loop, args=(core, stop), name='servo_planner',
                          daemon=True)  # fmt: skip
    th.start()
    clock = time.pthread_getcpuclockid(th.ident)
    targets = stream(core.kin, WARM + 2 * n_per_mode)
    rows = {m: {'wall_us': [], 'cpu_us': [], 'recv_us': []} for m in MODES}
    asked = {m: 0 for m in MODES}
    t = 0.0
    try:
        for k, tgt in enumerate(targets):
            mode = MODES[k % 2]
            q = reference_start(core.kin, core.traj, t, core.state.q)[1] if core.traj \
                is not None else Q0  # fmt: skip
            assert core.accept_state_values(q, np.zeros(6), round(t * 1e9))
            core.step()
            if mode == 'before':
                core.traj.origin = None  # not asked: the start computed here, as before
            wait0, from0, win0 = w.wait_s, w.plans_from, core.handover.window_s
            cpu0 = time.clock_gettime(clock)
            if not core.accept_pose(tgt.position, tgt.orientation):
                raise SystemExit(f'target {k} refused: {core.rejections.last_reason}')
            deadline = time.monotonic() + 30.0
            while core.handover.ready is None:
                if time.monotonic() > deadline:
                    raise SystemExit(f'target {k}: no plan within 30 s ({logs[-3:]})')
                time.sleep(0.0005)
                core.after_period()  # a period's end every 0.5 ms: the planner's windows
            cpu = time.clock_gettime(clock) - cpu0
            ready = core.handover.ready
            recv = w.wait_s - wait0
            windows = core.handover.window_s - win0  # waiting for a period's end, no lock
            if k >= WARM:
                rows[mode]['wall_us'].append(1e6 * (core._plan_s - recv - windows))
                rows[mode]['cpu_us'].append(1e6 * cpu)
                rows[mode]['recv_us'].append(1e6 * recv)
                asked[mode] += w.plans_from - from0
            ns = math.ceil(ready.t_swap * 1e9) + 1  # a stamp at or after t_swap, in ns
            t = ns * 1e-9
            q = reference_start(core.kin, core.traj, t, core.state.q)[1]
            assert core.accept_state_values(q, np.zeros(6), ns)
            core.step()
            if core.traj is not ready.traj:
                raise SystemExit(f'target {k}: its plan was not swapped in')
            while core.handover.in_flight is not None:  # the planning thread's log lines
                time.sleep(0.0005)
            t += interval
    finally:
        stop.set()
        core.handover.close()
        th.join(10.0)
        core.close_worker()
    return {'rows': rows, 'asked': asked, 'started': started, 'unknown': w.unknown}


def stats(xs) -> dict:
    a = np.asarray(xs, dtype=float)
    return {'median': float(np.median(a)), 'p99': float(np.percentile(a, 99)),
            'max': float(a.max()), 'n': int(a.size)}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--targets', type=int, default=210, help='targets of each kind (>= 200)')
    ap.add_argument('--interval', type=float, default=0.05, help='[s] of state time between '
                    'targets')  # fmt: skip
    args = ap.parse_args(argv)
    info = machine_info()
    print(machine_line(info))
    load0 = loadavg()
    t0 = time.monotonic()
    got = run(args.targets, args.interval)
    load1 = loadavg()
    print(got['started'])
    res = {m: {k: stats(v) for k, v in got['rows'][m].items()} for m in MODES}
    headers = ['start computed', 'targets', 'wall here p50 [us]', 'p99', 'CPU here p50 [us]',
               'p99', 'recv p50 [us]', 'p99', 'starts in the process']  # fmt: skip
    table = []
    for m in MODES:
        r = res[m]
        table.append([f'{m}: ' + ('here' if m == 'before' else 'in the process'),
                      r['wall_us']['n'], f'{r["wall_us"]["median"]:.0f}',
                      f'{r["wall_us"]["p99"]:.0f}', f'{r["cpu_us"]["median"]:.0f}',
                      f'{r["cpu_us"]["p99"]:.0f}', f'{r["recv_us"]["median"]:.0f}',
                      f'{r["recv_us"]["p99"]:.0f}', got['asked'][m]])  # fmt: skip
    print(fmt_table(headers, table, title=f'\nThe planning thread per target, {args.interval:g} s '
                    'of state time apart, 2 cm steps (wall here = plan wall time - recv)'))
    ratio = res['after']['wall_us']['median'] / res['before']['wall_us']['median']
    print(f'\nafter / before (wall here, median): {ratio:.3f}; copies the process no longer '
          f'had: {got["unknown"]}; {time.monotonic() - t0:.1f} s; load average (1/5/15 min) '
          f'{load0} before, {load1} after')  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / 'plan_handover.json').write_text(json.dumps(
        {'machine': info, 'loadavg_before': load0, 'loadavg_after': load1, 'args': vars(args),
         'started': got['started'], 'results': res, 'asked': got['asked'],
         'unknown': got['unknown'], 'ratio_wall_median': ratio}, indent=1))  # fmt: skip
    return 0


if __name__ == '__main__':
    sys.exit(main())
