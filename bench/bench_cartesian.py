"""
Operational-space control (issue 12): the cost of the kinematics, of the configuration
node's task-space terms and of the servo's Cartesian step; and the closed-loop proof,
ROS-free, against the joint-space baseline and with the terms refreshed every period.

    .venv/bin/python bench/bench_cartesian.py [--quick]

Closed loop (puma560_control.cartesian_servo.CartesianLoop): the plant on the measured
parameters with friction, RK4 at 1 kHz; the controller's model ExplicitModel('full',
'table_a3'), task terms and A, B, C, g every ``divider`` periods (4: 250 Hz), the law every
period, 12-bit D/A. The motion: from q = (0, -30, 60, 0, 45, 0) deg, at t = 0.1 s, the tool
frame (= frame 6 at the wrist centre) 0.4 m along (0, 0.32, -0.24) m and 30 deg about z0,
default Cartesian limits (2.03 s), then 1 s to settle. Rows:

- ``operational``: the operational-space law on the task terms;
- ``joint (IK)``: the baseline, joint computed torque following the same path through IK
  (q_d by IK every period, qd_d = J^-1 xd_d, qdd_d = J^-1 (xdd_d - Jd qd_d));

each with the terms at 250 Hz (divider 4) and every period (divider 1). Columns: final
position and orientation error after the settling second, the wrist centre's largest
distance from the straight line during the motion, the largest and RMS tracking error
(position, orientation) against the reference during the motion, the peak torque as a
fraction of Table 7's maximum. The ratio rows divide the divider-4 errors by the divider-1
ones: the cost of computing the configuration terms at a quarter of the servo rate.

Timings: each is the best of several ``timeit`` rounds (a shared machine only ever adds
time), single state, in µs per call; the servo step includes sampling the reference, the
law, the friction feedforward and the D/A, i.e. everything the servo does per period
besides its messages. Writes ``bench/out/cartesian.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from benchutil import OUT, fmt_table, machine_info, machine_line, sig  # noqa: E402

from puma560_control.cartesian import (  # noqa: E402
    CartesianPlanner,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.cartesian_servo import CartesianLoop  # noqa: E402
from puma560_dynamics import ExplicitModel  # noqa: E402
from puma560_dynamics.operational import osc_torque_raw, task_terms  # noqa: E402
from puma560_dynamics.rotations import (  # noqa: E402
    exp_so3,
    orientation_error,
    quat_angle,
    quat_from_matrix,
)
from puma560_dynamics.tool_kinematics import ToolKinematics  # noqa: E402

Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
DP = np.array([0.0, 0.32, -0.24])
ROT = np.deg2rad(30.0) * np.array([0.0, 0.0, 1.0])
T_GOAL = 0.1
SETTLE = 1.0


def goal(kin: ToolKinematics):
    T = kin.fk(Q0)
    return validate_pose(T[:3, 3] + DP, quat_from_matrix(exp_so3(ROT) @ T[:3, :3]))


def best_us(fn, number: int, rounds: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=rounds)) / number * 1e6


def timings(rounds: int) -> dict[str, float]:
    kin = ToolKinematics()
    model = ExplicitModel('full', 'table_a3')
    q = Q0 + 0.01
    qd = np.full(6, 0.3)
    Qb = np.tile(q, (1000, 1))
    T = kin.fk(q)
    A = model.A(q)
    loop = CartesianLoop(Q0)
    loop.update_terms()
    core = loop.core
    traj = loop.send_pose(goal(kin))
    s = traj.sample(1.0)
    Ab, Bb, Cb, gb, tt = core.terms
    tau, err = np.empty(6), np.empty(12)
    raw_args = (kin.geometry, kin.tool, q, qd, s.position, s.orientation, s.velocity,
                s.acceleration, core.law.kp, core.law.kv, tt.J, tt.Lambda, tt.D, tt.E, Bb, Cb,
                gb, tau, err)  # fmt: skip
    planner = CartesianPlanner(kin)
    start = joint_to_cartesian(kin, Q0, np.zeros(6), np.zeros(6))
    g = goal(kin)
    n = 2000
    out = {
        'fk': best_us(lambda: kin.fk(q), n, rounds),
        'fk_jacobian': best_us(lambda: kin.fk_jacobian(q), n, rounds),
        'jacobian_terms (J, D, E)': best_us(lambda: kin.jacobian_terms(q), n, rounds),
        'fk_jacobian batch, per state': best_us(lambda: kin.fk_jacobian(Qb), 20, rounds) / 1000,
        'ik (8 branches)': best_us(lambda: kin.ik(T), n, rounds),
        'model.terms (A, B, C, g)': best_us(lambda: model.terms(q), n, rounds),
        'task_terms (config node)': best_us(lambda: task_terms(kin, A, q), n // 4, rounds),
        'reference sample': best_us(lambda: traj.sample(1.0), n, rounds),
        'law, compiled (incl. FK)': best_us(lambda: osc_torque_raw(*raw_args), n, rounds),
        'servo step (operational)': best_us(lambda: core.step(1.0, q, qd), n, rounds),
        'plan + path check (2 s motion)': best_us(lambda: planner.plan(g, 0.0, start, Q0), 5,
                                                  rounds),
    }
    core.tracking = 'joint'
    out['servo step (joint via IK)'] = best_us(lambda: core.step(1.0, q, qd), n // 4, rounds)
    return out


def closed_loop(tracking: str, divider: int) -> dict:
    loop = CartesianLoop(Q0, tracking=tracking, divider=divider)
    tgt = goal(loop.kin)
    loop.run_until(T_GOAL)
    traj = loop.send_pose(tgt)
    w0 = time.perf_counter()
    loop.run_until(traj.end_time + SETTLE)
    wall = time.perf_counter() - w0
    rec = loop.record()
    t = rec['t']
    moving = (t >= traj.start_time) & (t <= traj.end_time)
    p0, p1 = traj.start.position, traj.target.position
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = rec['position'][moving] - p0
    line = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
    ref = traj.sample_many(t[moving])
    ep = np.linalg.norm(ref.position - rec['position'][moving], axis=1)
    eo = np.array([np.linalg.norm(orientation_error(a, b))
                   for a, b in zip(ref.orientation, rec['orientation'][moving], strict=True)])
    return {
        'tracking': tracking,
        'divider': divider,
        'final_position_mm': 1e3 * float(np.linalg.norm(rec['position'][-1] - tgt.position)),
        'final_orientation_deg': math.degrees(quat_angle(rec['orientation'][-1],
                                                         tgt.orientation)),
        'line_max_mm': 1e3 * float(line.max()),
        'track_max_mm': 1e3 * float(ep.max()),
        'track_rms_mm': 1e3 * float(np.sqrt(np.mean(ep**2))),
        'track_max_deg': math.degrees(float(eo.max())),
        'track_rms_deg': math.degrees(float(np.sqrt(np.mean(eo**2)))),
        'peak_torque_fraction': float((np.abs(rec['command']) /
                                       loop.core.law.dac.max_torque).max()),
        'saturated_periods': int(rec['saturated'].any(axis=1).sum()),
        'duration_s': traj.duration,
        'periods': len(t),
        'wall_s': wall,
        'servo_us_per_period': 1e6 * loop.servo_time / len(t),
        'terms_us_per_update': 1e6 * loop.terms_time / math.ceil(len(t) / divider),
    }


COLUMNS = [('final_position_mm', 'final [mm]'), ('final_orientation_deg', 'final [deg]'),
           ('line_max_mm', 'line max [mm]'), ('track_max_mm', 'track max [mm]'),
           ('track_rms_mm', 'RMS [mm]'), ('track_max_deg', 'track max [deg]'),
           ('track_rms_deg', 'RMS [deg]'), ('peak_torque_fraction', 'peak |tau|/max')]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='fewer timing rounds')
    args = ap.parse_args(argv)
    rounds = 3 if args.quick else 7
    info = machine_info()
    print(machine_line(info))
    times = timings(rounds)
    print(fmt_table(['single state', 'µs'], [[k, sig(v)] for k, v in times.items()],
                    title=f'\nTimings (best of {rounds} rounds)'))  # fmt: skip
    runs = [closed_loop(tr, d) for tr in ('operational', 'joint') for d in (4, 1)]
    rows = [[f'{r["tracking"]} /{r["divider"]}'] + [sig(r[k]) for k, _ in COLUMNS] for r in runs]
    for tr in ('operational', 'joint'):
        a, b = (next(r for r in runs if r['tracking'] == tr and r['divider'] == d) for d in (4, 1))
        rows.append([f'{tr} 250 Hz / 1 kHz'] + [sig(a[k] / b[k]) if b[k] else '-'
                                                 for k, _ in COLUMNS])  # fmt: skip
    title = (f'\nClosed loop: 0.4 m and 30 deg in {runs[0]["duration_s"]:.2f} s, then 1 s '
             '(errors during the motion; final after settling)')
    print(fmt_table(['law / divider'] + [h for _, h in COLUMNS], rows, title=title))
    for r in runs:
        print(f'  {r["tracking"]:<11} /{r["divider"]}: {r["periods"]} periods, '
              f'{r["saturated_periods"]} saturated, wall {r["wall_s"]:.2f} s '
              f'(servo {r["servo_us_per_period"]:.0f} µs/period, terms '
              f'{r["terms_us_per_update"]:.0f} µs/update)')
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / 'cartesian.json'
    path.write_text(json.dumps({'machine': info, 'timings_us': times, 'closed_loop': runs},
                               indent=1))  # fmt: skip
    print(f'\nwrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
