"""
The servo's period without ROS (issue 20 Part B item 6): the wall time of one
:meth:`ServoCore.step` for each kind of reference, as a distribution, beside the floor (the
same two clock reads around an empty call), and the compiled period's call alone.

    .venv/bin/python bench/bench_servo_period.py [--rounds N] [--against TREE]

Cases, each the real core on the ROS-free plant (:class:`~.cartesian_loop.CartesianLoop`:
measured parameters, friction, RK4 at 1 kHz, terms at 250 Hz, 12-bit D/A), from q0 = (0,
-30, 60, 0, 45, 0) deg:

- ``joint goal``: a joint goal 1.2 s long (computed torque);
- ``operational``: the tool 0.4 m along (0, 0.32, -0.24) m and 30 deg about z0 (2.03 s),
  the operational-space law;
- ``joint (IK)``: the same target, ``cartesian_tracking: joint`` (IK every period, then
  joint computed torque);
- ``kernel``: the compiled joint period alone, called with the arguments the core gives it;
- ``floor``: ``perf_counter`` twice around a call that does nothing.

``--against TREE`` runs the same measurement on another checkout (e.g. ``git archive`` of
the commit before a change, unpacked) in alternating rounds, each in a fresh process, and
prints both trees side by side, the ratio, and whether the two trees' commands, references
and torques are identical to the bit (a change meant to save time must not change a number).

Each round is one process per tree; per case its per-period times are pooled over rounds,
and the table gives their p50, p90, p99 and max in us (a shared machine only adds time: the
p50 is the figure to compare, the tail is the machine's). Nothing passes or fails here.
Writes ``bench/out/servo_period.json``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

Q0_DEG = (0.0, -30.0, 60.0, 0.0, 45.0, 0.0)
Q1_DEG = (20.0, -50.0, 80.0, 10.0, 30.0, 15.0)
CASES = ('joint goal', 'operational', 'joint (IK)', 'kernel', 'floor')


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _kernel_call(core):
    """The compiled joint period as the core calls it, for the tree it runs in."""
    import numpy as np

    z = np.zeros(6)
    terms = core.model.terms(np.deg2rad(Q0_DEG))
    ref = (z.copy(), z.copy(), z.copy())
    q, qd = np.deg2rad(Q0_DEG), z.copy()
    period = getattr(core, 'period', None)
    if period is not None and hasattr(period, 'joint'):  # the split core
        return lambda: period.joint(terms, q, qd, ref)
    return lambda: core._torque(terms, q, qd, ref)  # the core before the split


def measure() -> dict:
    """One round in this process: per case the per-period times [s] and a digest of what
    the servo computed (command, tau, references)."""
    import numpy as np

    from puma560_control.servo.cartesian_trajectory import validate_pose
    from puma560_control.servo.trajectory import PUMA560_LIMITS, TrajectoryPoint, validate_goal
    from puma560_control.sim.cartesian_loop import CartesianLoop
    from puma560_dynamics.rotations import exp_so3, quat_from_matrix

    q0 = np.deg2rad(Q0_DEG)
    out = {}

    def run(tracking, send):
        loop = CartesianLoop(q0, tracking=tracking)
        core, plant = loop.core, loop.plant
        loop.run_until(0.05)
        end = send(loop)
        times, taus = [], []
        pc = time.perf_counter
        while loop.time < end - 1e-12:
            if loop.n % loop.divider == 0:
                loop.update_terms()
            core.accept_state_values(plant.q.copy(), plant.qd.copy(), loop.n * loop.dt_ns)
            t0 = pc()
            command = core.step()
            t1 = pc()
            times.append(t1 - t0)
            taus.append(core.torque.copy())
            plant.step(command, loop.dt)
            loop.n += 1
        rec = loop.record()
        digest = _digest(rec['command'], rec['q_ref'], rec['qd_ref'], rec['qdd_ref'],
                         np.array(taus))  # fmt: skip
        return times, digest, core

    def joint_goal(loop):
        pt = TrajectoryPoint(list(np.deg2rad(Q1_DEG)), [0.0] * 6, [0.0] * 6, 1.2)
        names = [f'joint_{i}' for i in range(1, 7)]
        goal = validate_goal(names, [pt], names, PUMA560_LIMITS, 10)
        return loop.send_joint_goal(goal).end_time

    def pose(loop):
        T = loop.kin.fk(q0)
        R = exp_so3(np.deg2rad(30.0) * np.array([0.0, 0.0, 1.0])) @ T[:3, :3]
        target = validate_pose(T[:3, 3] + [0.0, 0.32, -0.24], quat_from_matrix(R))
        return loop.send_pose(target).end_time

    core = None
    for name, tracking, send in (('joint goal', 'operational', joint_goal),
                                 ('operational', 'operational', pose),
                                 ('joint (IK)', 'joint', pose)):  # fmt: skip
        times, digest, core = run(tracking, send)
        out[name] = {'times': times, 'digest': digest}
    call = _kernel_call(core)
    for name, f in (('kernel', call), ('floor', lambda: None)):
        for _ in range(200):
            f()
        pc = time.perf_counter
        times = []
        for _ in range(3000):
            t0 = pc()
            f()
            times.append(pc() - t0)
        out[name] = {'times': times, 'digest': ''}
    return out


def _round(tree: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, str(HERE / 'bench_servo_period.py'), '--measure'],
                       env=env, cwd=str(tree), capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f'measurement in {tree} failed:\n{r.stderr[-2000:]}')
    return json.loads(r.stdout.splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=3, help='processes per tree (default 3)')
    ap.add_argument('--against', type=Path, help='another checkout to compare with')
    ap.add_argument('--measure', action='store_true', help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.measure:
        print(json.dumps(measure()))
        return 0
    if a.rounds < 1:
        raise SystemExit('--rounds must be >= 1')
    import numpy as np

    sys.path.insert(0, str(HERE))
    from benchutil import OUT, fmt_table, machine_line

    trees = {'this': ROOT}
    if a.against is not None:
        if not (a.against / 'puma560_control').is_dir():
            raise SystemExit(f'--against: {a.against} holds no puma560_control')
        trees = {'against': a.against.resolve(), 'this': ROOT}
    pooled = {k: {c: [] for c in CASES} for k in trees}
    digests = {k: {} for k in trees}
    for _ in range(a.rounds):
        for k, tree in trees.items():  # alternating: the machine's drift falls on both
            res = _round(tree)
            for c in CASES:
                pooled[k][c] += res[c]['times']
                digests[k].setdefault(c, set()).add(res[c]['digest'])
    rows, summary = [], {}
    for c in CASES:
        for k in trees:
            x = 1e6 * np.array(pooled[k][c])
            p50, p90, p99 = np.percentile(x, [50, 90, 99])
            summary.setdefault(c, {})[k] = {'n': int(x.size), 'p50_us': p50, 'p90_us': p90,
                                            'p99_us': p99, 'max_us': float(x.max())}
            ratio = ''
            if k == 'this' and 'against' in trees:
                ratio = f'{summary[c]["against"]["p50_us"] / p50:.2f} x'
            same = ''
            if 'against' in trees and k == 'this' and c not in ('kernel', 'floor'):
                same = 'yes' if digests['this'][c] == digests['against'][c] \
                    and len(digests['this'][c]) == 1 else 'NO'  # fmt: skip
            rows.append([c, k, x.size, f'{p50:.2f}', f'{p90:.2f}', f'{p99:.2f}',
                         f'{x.max():.1f}', ratio, same])  # fmt: skip
    print(machine_line())
    print(fmt_table(['case', 'tree', 'periods', 'p50 us', 'p90 us', 'p99 us', 'max us',
                     'speed-up (p50)', 'bit-identical'], rows,
                    f'servo period, {a.rounds} round(s) per tree'))  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / 'servo_period.json'
    path.write_text(json.dumps({'trees': {k: str(v) for k, v in trees.items()},
                                'rounds': a.rounds, 'summary': summary}, indent=1))  # fmt: skip
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
