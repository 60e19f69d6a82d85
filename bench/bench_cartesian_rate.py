"""
Cartesian targets at the full servo rate (issue 17): joint goals against streamed Cartesian
targets, per process layout, in real time, measured as a user would: one outside observer
of ``effort_commands``.

    .venv/bin/python bench/bench_cartesian_rate.py [--quick] [--layouts N ...] [--repeats 3]
        [--pin] [--single]

Each run is one layout of :data:`loopmon.LAYOUTS` with the shipped config/puma560.yaml and
the monitor's motion (:data:`loopmon.MOTION`: from the zero pose to the standard target in
2.5 s, ...), plus an observer process (``observe``, below) that records the arrival time of
every ``effort_commands`` message, and a streamer process (``observe --role stream``) that
sends the targets: in ``cartesian`` mode, from ``--start-s`` after the goal (the arm is then
at the standard target, away from the singular zero pose), one every ``--target-period-s``
(0.1 s), alternately 2 cm down and back up along z0 at the standard target's orientation:
each replaces the active one, so the servo plans (off its loop: ``planning: auto``, a
planning process in real time) and swaps in a new path every 0.1 s. (Two processes, so
that the observer does the same work in both modes: one that published the targets itself
would stamp the commands arriving during its publish late, in Cartesian mode only.)
In ``joint`` mode the streamer records the same schedule without sending: the windows without a
target. ``--single`` adds a third mode per round, ``single``: the first target only, then
none, so that the same windows hold a Cartesian motion (the tool holding the target's pose
under the operational law) with no target arriving: Cartesian mode's own cost, apart from
the arrivals' (session 7: three processes 1.33-1.41 ms against joint mode's 1.33-1.34 and
1.94-2.38 after streamed targets, docs/REALTIME.md). Modes and layouts are interleaved
round by round (each sees the same noise); figures are medians over ``--repeats`` runs.

Reported per layout and mode, over the segment from ``--start-s`` + 0.5 s to the end of the
window: the command rate the observer saw [Hz]; the ratio Cartesian / joint; for each
scheduled time, the largest gap between consecutive commands within the 20 ms after it
[ms] (median over the schedule and its maximum), beside the same in joint mode (no target)
and the timer floor (an empty 1 kHz timer alone: its period deviation p99). These are one
run's numbers on a shared machine: nothing here passes or fails on time. Writes
``bench/out/cartesian_rate.json`` (``cartesian_rate_quick.json`` with ``--quick``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import BIN, CONFIG, OUT, isolate_ros, machine_info, machine_line  # noqa: E402

WINDOW_AFTER_S = 0.020  # [s] after a target's arrival
MODES = ('joint', 'cartesian')
ALL_MODES = (*MODES, 'single')  # --single: one target, then none (the control)


# -- the observer process --------------------------------------------------------------------
def observe_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog='bench_cartesian_rate.py observe')
    ap.add_argument('--out', required=True)
    ap.add_argument('--mode', choices=ALL_MODES, required=True)
    ap.add_argument('--start-s', type=float, default=3.0)
    ap.add_argument('--target-period-s', type=float, default=0.1)
    ap.add_argument('--role', choices=('observe', 'stream'), default='observe',
                    help='observe: record the commands; stream: send the targets (module '
                         'docstring: two processes)')
    args = ap.parse_args(argv)
    observing = args.role == 'observe'

    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))

    import rclpy
    from geometry_msgs.msg import PoseStamped
    from loopmon import TARGET_DEG
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory

    from puma560_control.wire.contract import (
        EFFORT_COMMANDS,
        GOAL_QOS,
        JOINT_TRAJECTORY,
        POSE_QOS,
        TARGET_POSE,
        pose_msg,
    )
    from puma560_dynamics.rotations import quat_from_matrix
    from puma560_dynamics.tool_kinematics import ToolKinematics

    T = ToolKinematics().fk(np.deg2rad(TARGET_DEG))
    p0, o0 = T[:3, 3].copy(), quat_from_matrix(T[:3, :3])
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node(f'cartesian_rate_{"observer" if observing else "streamer"}')
    commands: list[float] = []
    goal: list[float] = []
    if observing:
        node.create_subscription(Float64MultiArray, EFFORT_COMMANDS,
                                 lambda raw: commands.append(time.monotonic()),
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
                                 raw=True)  # fmt: skip
    node.create_subscription(JointTrajectory, JOINT_TRAJECTORY,
                             lambda m: goal.append(time.monotonic()) if not goal else None,
                             GOAL_QOS)  # fmt: skip
    pose_pub = node.create_publisher(PoseStamped, TARGET_POSE, POSE_QOS)
    ex = EventsExecutor()
    ex.add_node(node)
    sent: list[float] = []
    try:
        while not stop and rclpy.ok():
            ex.spin_once(timeout_sec=0.001)
            if not goal or observing:
                continue
            k = len(sent)
            due = goal[0] + args.start_s + k * args.target_period_s
            if time.monotonic() >= due:
                if args.mode == 'cartesian' or (args.mode == 'single' and k == 0):
                    pose_pub.publish(pose_msg(p0 + [0.0, 0.0, -0.02 * ((k + 1) % 2)], o0))
                sent.append(time.monotonic())
    finally:
        Path(args.out).write_text(json.dumps({'mode': args.mode, 'goal': goal[:1],
                                              'targets': sent, 'commands': commands,
                                              'start_s': args.start_s}))  # fmt: skip
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# -- analysis --------------------------------------------------------------------------------
def largest_gaps(commands: np.ndarray, times: np.ndarray, after: float) -> np.ndarray:
    """For each of ``times`` [s], the largest gap [s] between consecutive ``commands``
    arrivals (sorted) that ends within (t, t + after]."""
    gaps = np.diff(commands)
    ends = commands[1:]
    out = np.full(len(times), np.nan)
    for i, t in enumerate(times):
        m = (ends > t) & (ends <= t + after)
        if m.any():
            out[i] = gaps[m].max()
    return out


def analyse_observer(data: dict, t_end: float) -> dict:
    """Rate and gaps of one observer record (module docstring)."""
    cmds = np.asarray(data['commands'])
    if not data['goal'] or len(cmds) < 2:
        return {'rate_hz': float('nan'), 'gap_median_ms': float('nan'),
                'gap_max_ms': float('nan'), 'between_median_ms': float('nan')}
    t0 = data['goal'][0] + data['start_s'] + 0.5
    seg = cmds[(cmds >= t0) & (cmds <= t_end)]
    rate = (len(seg) - 1) / (seg[-1] - seg[0]) if len(seg) > 1 else float('nan')
    times = np.asarray([t for t in data['targets'] if t0 <= t <= t_end - WINDOW_AFTER_S])
    g = largest_gaps(cmds, times, WINDOW_AFTER_S)
    # the same windows half way between two scheduled times (no target in either mode)
    half = np.diff(data['targets']).mean() / 2 if len(data['targets']) > 1 else 0.05
    gb = largest_gaps(cmds, times + half, WINDOW_AFTER_S)
    return {'rate_hz': float(rate), 'targets': int(len(times)),
            'gap_median_ms': float(np.nanmedian(g) * 1e3) if len(g) else float('nan'),
            'gap_max_ms': float(np.nanmax(g) * 1e3) if len(g) else float('nan'),
            'between_median_ms': float(np.nanmedian(gb) * 1e3) if len(gb) else float('nan'),
            'between_max_ms': float(np.nanmax(gb) * 1e3) if len(gb) else float('nan')}


# -- the benchmark -----------------------------------------------------------------------
def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ['observe']:
        return observe_main(argv[1:])
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='one layout, one run, 6 s windows')
    ap.add_argument('--layouts', type=int, nargs='+', help='indices into loopmon.LAYOUTS')
    ap.add_argument('--repeats', type=int, default=3, help='runs per configuration (3)')
    ap.add_argument('--duration', type=float, help='window per run [s] (10)')
    ap.add_argument('--single', action='store_true',
                    help='a third mode per round: one target at --start-s, then none (a '
                         'Cartesian motion without arrivals: the windows without a target)')
    ap.add_argument('--pin', action='store_true',
                    help="pinned as make demo pins: the loop's nodes on the last CPU, "
                         'dynamics_node and the observer on the others')
    args = ap.parse_args(argv)
    domain = isolate_ros(localhost=True)
    import loopmon

    duration = args.duration or (6.0 if args.quick else loopmon.MOTION_S)
    repeats = 1 if args.quick else args.repeats
    names = list(loopmon.LAYOUTS)
    if args.layouts:
        layouts = [names[i] for i in args.layouts]
    else:
        layouts = names[1:2] if args.quick else [names[0], names[1], names[3]]
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    env = dict(os.environ)
    info = machine_info()
    print(machine_line(info))
    print(f'ROS_DOMAIN_ID={domain}; {duration:g} s windows, {repeats} run(s)', flush=True)
    stem = 'cartesian_rate_quick' if args.quick else 'cartesian_rate'
    logs = OUT / f'{stem}_logs'
    logs.mkdir(parents=True, exist_ok=True)
    loopmon.wait_quiet()
    floor = loopmon.floor('timer', env, 1000.0)
    print(f'  floor timer: period dev p99 {floor["dev_p99_pct"]:.0f} %, missed '
          f'{floor["missed"]} of {floor["periods"]}', flush=True)  # fmt: skip
    pins, rest = loopmon.pinned_params() if args.pin else ({}, ())
    if args.pin:
        print('  pinned: ' + (', '.join(f'{n} on CPU {v["cpu_affinity"]}' for n, v in
                                        pins.items()) + ', the observer with dynamics_node'
                              if pins else 'no (one CPU)'), flush=True)  # fmt: skip
    modes = ALL_MODES if args.single else MODES
    runs: dict[tuple[str, str], list[dict]] = {}
    for r in range(repeats):
        for layout in layouts:
            for mode in modes:
                tag = f'r{r}_{loopmon.SHORT[layout].replace(" ", "_")}_{mode}'
                obs_out = logs / f'{tag}_observer.json'
                send_out = logs / f'{tag}_streamer.json'
                me = [sys.executable, str(Path(__file__).resolve()), 'observe', '--mode', mode]
                obs = [('observer', [*me, '--out', str(obs_out)]),
                       ('streamer', [*me, '--out', str(send_out), '--role', 'stream'])]
                ends = {}
                m = loopmon.run_layout(
                    layout, 1000.0, duration, env=env, config=CONFIG, bin_dir=BIN,
                    logs=logs, tag=tag, extra_processes=obs, extra_params=pins or None,
                    prefix_for=lambda name: rest if name in ('observer', 'streamer') else (),
                    on_window=lambda phase, ends=ends: ends.setdefault(phase, time.monotonic()))
                record = json.loads(obs_out.read_text())
                record['targets'] = json.loads(send_out.read_text())['targets']
                o = analyse_observer(record, ends['end'])
                o.update(servo_rate_hz=m['servo_rate_hz'], servo_missed=m['servo_missed'],
                         cpu_loop_pct=m['cpu_loop_pct'], others_pct=m['others_pct'],
                         cpu_pct=m['cpu_pct'])  # per process [% of a core]
                runs.setdefault((layout, mode), []).append(o)
                print(f'  [{loopmon.SHORT[layout]}, {mode}] observed {o["rate_hz"]:.1f} Hz; '
                      f'largest gap within 20 ms of a target: median {o["gap_median_ms"]:.2f} '
                      f'ms, max {o["gap_max_ms"]:.2f} ms (between targets: median '
                      f'{o["between_median_ms"]:.2f} ms); servo {m["servo_rate_hz"]:.1f} Hz, '
                      f'others {m["others_pct"]:.0f} %', flush=True)  # fmt: skip
    table = {}
    print('\nlayout | joint Hz | Cartesian Hz | ratio | gap after target (joint / Cartesian, '
          'median, max) [ms] | timer floor p99 [ms]')
    for layout in layouts:
        med = {mode: {k: float(np.nanmedian([r[k] for r in runs[(layout, mode)]]))
                      for k, v in runs[(layout, mode)][0].items()
                      if isinstance(v, int | float)} for mode in modes}  # fmt: skip
        ratio = med['cartesian']['rate_hz'] / med['joint']['rate_hz']
        table[loopmon.SHORT[layout]] = {'median': med, 'ratio': ratio,
                                        'runs': {m: runs[(layout, m)] for m in modes}}
        print(f'{loopmon.SHORT[layout]} | {med["joint"]["rate_hz"]:.1f} | '
              f'{med["cartesian"]["rate_hz"]:.1f} | {ratio:.3f} | '
              f'{med["joint"]["gap_median_ms"]:.2f} / {med["cartesian"]["gap_median_ms"]:.2f}, '
              f'{med["joint"]["gap_max_ms"]:.2f} / {med["cartesian"]["gap_max_ms"]:.2f} | '
              f'{1.0 + floor["dev_p99_pct"] / 100.0:.2f}')  # fmt: skip
        if 'single' in med:
            sm = med['single']
            print(f'  {loopmon.SHORT[layout]}, one target then none (--single): '
                  f'{sm["rate_hz"]:.1f} Hz; largest gap in the same windows, median '
                  f'{sm["gap_median_ms"]:.2f} ms, max {sm["gap_max_ms"]:.2f} ms: a Cartesian '
                  'motion, no target arriving')  # fmt: skip
    report = {'machine': info, 'duration_s': duration, 'repeats': repeats, 'floor': floor,
              'pinned': bool(pins), 'layouts': table}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
