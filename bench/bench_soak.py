"""
Soak (issue 18; not a test): the container layout for a long run, as an operator would use
it, watching for what grows and what fails.

    .venv/bin/python bench/bench_soak.py [--minutes 30] [--restart-every 5] [--rate 1000]
        [--rss-every 10] [--tracemalloc DIR] [--out bench/out/soak.json]

Processes: ``container arm_sim servo_node`` (direct links, real time) and ``dynamics_node``
separate (the paper's split), with the shipped parameters. This process runs a client node
that, until the end:

- sends a random joint goal (uniform within 80 % of the joint limits, 1.5 s) or, one time
  in three, a Cartesian target (the tool 5 to 15 cm from where it is, in a random
  direction, same orientation), then waits until it is reached (every joint within 0.2 deg
  of the goal / the tool within 2 mm, at rest), rejected (the servo's reason), or ``WAIT_S``
  have passed;
- puts a payload on the arm now and then (every 10th goal: mass uniform in [0, 2] kg on z6,
  sometimes 0, within the arm's capacity): arm_sim's run-time ``payload_mass`` (the load
  the simulated arm carries) and then the ``payload`` announcement to the controllers (an
  announced load the arm does not carry is a wrong model: the first 30-minute run did only
  the announcement, and every goal it did not reach came under such a payload);
- kills dynamics_node (SIGKILL, as a crash) and starts it again every ``--restart-every``
  minutes (0: never): the servo evaluates locally meanwhile and takes the new node's terms;
- ``--attach`` (default ``recorder viewer``): the recorder (``record``, the demo's topics
  into an MCAP file beside the report) and the live viewer (``viewer``) for the whole run,
  their RSS sampled with the rest; ``browser`` adds a headless Chromium on the viewer's page
  (bench_viewer.py's browser: Debian's chromium, software WebGL; left out with a note when
  it is not installed). On this 2-core machine the browser shares the CPU that is not the
  loop's with dynamics_node, the recorder, the viewer and this client, and its page did not
  finish loading within 300 s there, so it is not in the default. ``--attach`` with
  nothing: none of them;
- pins the container alone on the last CPU and everything else on the others, as
  ``make demo`` does (``--no-pin``: not pinned);
- samples every ``--rss-every`` s (default 10) the RSS (VmRSS of /proc/<pid>/status) of
  each process (the servo's planning process too, the container's child), and collects
  /diagnostics (loop rate, missed periods) and /rosout
  (warnings and errors, counted by kind: the text before the first ':' or digit);
- takes the recorder's writer-queue high-water mark (the most messages that waited for
  the file at once, from its summary at exit) into the report: a backlog that RSS alone
  would show only as a step.

``--goal-every S`` sends the next goal S s after the last, reached or not (a fixed load:
goals pre-empt moves; the verdict is where the arm was at the next goal).
``--send-goal`` sends the joint goals with the ``send_goal`` console script, one process
(one DDS participant, joining and leaving) per goal, as an operator's shell loop would.
``--tracemalloc DIR`` gives the node processes ``PUMA560_TRACEMALLOC=DIR``
(:mod:`puma560_control.nodes.heap_trace`: a tracemalloc snapshot every 30 s) and reports,
per process, the Python allocation sites that grew most from the first snapshot after the
warm-up to the last. Tracing slows the loops: its rates and RSS are not the plain run's.

Report (printed, and ``bench/out/soak.json``): the rate and missed periods per minute of
each loop, the RSS of every process over time and its growth (least-squares slope [kB/h],
from the second minute on: start-up allocations excluded; and the same slope over each third
of that time: a growth that slows is an allocator reaching new highs less often, one that
keeps its pace a leak), every goal sent and whether it
was reached or rejected (with the servo's reason from /rosout), and every warning by kind.
The issue's goals: 0 crashes, every valid goal reached, RSS growth <= 1 MB/h per process,
rate within 0.5 % of a 1-min run (``--against SOAK.json``: the report of a short run of
the same settings; the ratio of the two servo rates, each the mean over its minutes, is
printed, and, when both runs have whole minutes after their first, the ratio of those
means: minute 0 holds every start-up (numba, discovery, the first Cartesian target's
terms), so a 1-minute run is all start-up; ``--minutes 2`` makes a reference with one
minute after it). Kill anything left with the process group on every path.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import loopmon  # noqa: E402
from benchutil import BIN, CONFIG, OUT, isolate_ros, machine_line, rss_kb  # noqa: E402

# [s] a goal not reached by then counts as such: a 1.5 s goal between far configurations is
# stretched to the limits (joint 6 crossing 425 deg at 4 rad/s takes ~2 s more); 1-minute
# smoke runs with 4 s counted 6 of 32 goals, all plausibly stretched, as not reached
WAIT_S = 8.0
ATTACHABLE = ('recorder', 'viewer', 'browser')
CHROMIUM, CHROMEDRIVER = '/usr/bin/chromium', '/usr/bin/chromedriver'


def planning_process(pid: int) -> int | None:
    """The planning process of the servo in process ``pid`` (its child
    ``python -m puma560_control.servo.plan_worker``, servo_node's ``planning: process``),
    or None."""
    try:
        tasks = list(Path(f'/proc/{pid}/task').iterdir())
    except OSError:
        return None
    for task in tasks:
        try:
            children = (task / 'children').read_text().split()
        except OSError:
            continue
        for child in children:
            try:
                cmd = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
            except OSError:
                continue
            if b'puma560_control.servo.plan_worker' in cmd:
                return int(child)
    return None


def slope_kb_per_h(samples: list[tuple[float, int]], skip_s: float = 60.0) -> float | None:
    """Least-squares RSS growth [kB/h] of (t [s], rss [kB]) from ``skip_s`` after the
    first sample on (start-up allocations excluded)."""
    import numpy as np

    if not samples:
        return None
    pts = [(t, r) for t, r in samples if t >= samples[0][0] + skip_s and r is not None]
    if len(pts) < 3:
        return None
    t, r = np.array(pts, dtype=float).T
    return float(np.polyfit(t, r, 1)[0] * 3600.0)


def slopes_by_part(samples: list[tuple[float, int]], parts: int = 3,
                   skip_s: float = 60.0) -> list[float | None]:  # fmt: skip
    """:func:`slope_kb_per_h` of each of ``parts`` equal spans of the time from ``skip_s``
    after the first sample to the last: whether the growth slows (an allocator reaching new
    highs less and less often) or keeps its pace (a leak)."""
    pts = [(t, r) for t, r in samples if r is not None]
    if len(pts) < 3:
        return [None] * parts
    start, end = pts[0][0] + skip_s, pts[-1][0]
    edges = [start + (end - start) * k / parts for k in range(parts + 1)]
    return [slope_kb_per_h([(t, r) for t, r in pts if lo <= t <= hi], skip_s=0.0)
            for lo, hi in zip(edges[:-1], edges[1:], strict=True)]


def cpu_by_minute(samples: list[tuple[float, dict, float | None]]) -> list[dict]:
    """Per whole or partial minute of (t [s], :func:`loopmon.cpu_jiffies`, the container's
    CPU seconds) samples: each CPU's busy and steal shares (:func:`loopmon.cpu_shares`: of
    the time the kernel accounted to that CPU) and the container's CPU [% of a core, by
    the wall clock], from the last sample before the minute (its first sample, for minute
    0) to its last one."""
    out = []
    if len(samples) < 2:
        return out
    minutes = int(samples[-1][0] // 60) + 1
    for m in range(minutes):
        before = [s for s in samples if s[0] < 60.0 * m] or samples[:1]
        within = [s for s in samples if 60.0 * m <= s[0] < 60.0 * (m + 1)]
        if not within or within[-1] is before[-1]:
            continue
        (t0, j0, c0), (t1, j1, c1) = before[-1], within[-1]
        row = {'minute': m, 'cpus': loopmon.cpu_shares(j0, j1)}
        if c0 is not None and c1 is not None and t1 > t0:
            row['container_pct'] = 100.0 * (c1 - c0) / (t1 - t0)
        out.append(row)
    return out


def heap_growth(directory: Path, pids: dict[str, int], after_wall: float) -> dict[str, list]:
    """Per RSS series, :func:`top_growth` from the first snapshot of its process written
    at or after ``after_wall`` (wall clock [s]: the warm-up excluded) to its last one."""
    from puma560_control.nodes.heap_trace import top_growth

    out = {}
    for key, pid in pids.items():
        snaps = sorted(directory.glob(f'*-{pid}-*.tm'))
        later = [p for p in snaps if p.stat().st_mtime >= after_wall]
        if len(later) >= 2:
            out[key] = top_growth(later[0], later[-1])
        else:
            out[key] = [f'{len(later)} snapshot(s) after the warm-up: nothing to compare']
    return out


def queue_high_water(log: Path) -> int | None:
    """The writer queue's high-water mark [messages] in a recorder's log (its summary's
    last line, :func:`puma560_control.tools.record.format_summary`), None if absent."""
    text = log.read_text(errors='replace') if log.exists() else ''
    found = re.findall(r'writer queue: at most (\d+) messages waiting', text)
    return int(found[-1]) if found else None


def warning_kind(text: str) -> str:
    return re.split(r'[:0-9]', text, maxsplit=1)[0].strip()[:60] or text[:60]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=30.0)
    ap.add_argument('--restart-every', type=float, default=5.0, help='[min] dynamics_node')
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--seed', type=int, default=18)
    ap.add_argument('--rss-every', type=float, default=10.0, help='[s] RSS sampling period')
    ap.add_argument('--tracemalloc', type=Path, default=None, metavar='DIR',
                    help='heap snapshots of the node processes into DIR (slows them)')
    ap.add_argument('--out', type=Path, default=OUT / 'soak.json')
    ap.add_argument('--goal-every', type=float, default=0.0, metavar='S',
                    help='[s] the next goal S s after the last, reached or not (0: once reached)')
    ap.add_argument('--send-goal', action='store_true',
                    help='joint goals by the send_goal console script, one process each')
    ap.add_argument('--attach', nargs='*', choices=ATTACHABLE, default=['recorder', 'viewer'],
                    help='processes attached for the whole run (default: recorder viewer)')
    ap.add_argument('--no-pin', action='store_true', help="don't pin (the demo pins)")
    ap.add_argument('--against', type=Path, default=None, metavar='SOAK.json',
                    help="a 1-minute run's report: print the ratio of the servo rates")
    args = ap.parse_args(argv)
    if not args.rss_every > 0:
        ap.error(f'--rss-every must be > 0, got {args.rss_every}')
    if args.goal_every < 0:
        ap.error(f'--goal-every must be >= 0 (0: the next goal once reached), got '
                 f'{args.goal_every}')
    if args.restart_every < 0:
        ap.error(f'--restart-every must be >= 0 (0: never), got {args.restart_every}')
    isolate_ros()
    env = dict(os.environ)
    if args.tracemalloc is not None:
        args.tracemalloc.mkdir(parents=True, exist_ok=True)
        env.update({'PUMA560_TRACEMALLOC': str(args.tracemalloc),
                    'PUMA560_TRACEMALLOC_PERIOD_S': '30'})  # fmt: skip

    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Inertia, PoseStamped, Vector3
    from rcl_interfaces.msg import Log
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from puma560_control.servo import trajectory as T
    from puma560_control.wire.contract import (
        DIAGNOSTICS,
        DIAGNOSTICS_QOS,
        GOAL_QOS,
        JOINT_STATES_DECIMATED,
        JOINT_TRAJECTORY,
        LATCHED_QOS,
        PAYLOAD,
        POSE_QOS,
        TARGET_POSE,
        pose_msg,
        trajectory_msg,
    )
    from puma560_dynamics.rotations import quat_from_matrix
    from puma560_dynamics.tool_kinematics import ToolKinematics

    logs = args.out.with_name(args.out.stem + '_logs')
    logs.mkdir(parents=True, exist_ok=True)
    params = loopmon.params_file(CONFIG, args.rate, logs / 'params.yaml',
                                 extra={'servo_node': {'log_period_s': 0.0}})  # fmt: skip
    ros = ['--ros-args', '--params-file', str(params)]
    procs: dict[str, loopmon.Proc] = {}
    rss: dict[str, list] = defaultdict(list)
    pids: dict[str, int] = {}  # the process of each RSS series
    restarts, crashes = 0, []
    rng = np.random.default_rng(args.seed)
    kin = ToolKinematics()
    lo, hi = np.deg2rad(T.POSITION_MIN_DEG), np.deg2rad(T.POSITION_MAX_DEG)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 0.8

    from puma560_control.tools.demo.processes import cpu_plan

    machine = machine_line()  # before this process is pinned (it counts the usable CPUs)
    plan = cpu_plan(not args.no_pin)
    pin = {k: () if v is None else ('taskset', '-c', ','.join(map(str, v)))
           for k, v in plan.items()}  # fmt: skip
    if pin['rest']:
        os.sched_setaffinity(0, plan['rest'])  # this client with the rest
    attach = list(dict.fromkeys(args.attach))
    if 'browser' in attach and 'viewer' not in attach:
        ap.error('--attach browser needs the viewer')
    if 'browser' in attach and not (os.access(CHROMIUM, os.X_OK)
                                    and os.access(CHROMEDRIVER, os.X_OK)):  # fmt: skip
        print(f'bench_soak: no {CHROMIUM} / {CHROMEDRIVER}: the browser is not attached')
        attach.remove('browser')
    port = free_port() if 'viewer' in attach else None
    recording = args.out.with_suffix('.mcap')
    commands = {
        'container': [str(BIN / 'container'), 'arm_sim', 'servo_node', *ros],
        'dynamics_node': [str(BIN / 'dynamics_node'), *ros],
        'recorder': [str(BIN / 'record'), '--out', str(recording), *ros],
        'viewer': [str(BIN / 'viewer'), '--port', str(port), *ros],
        'browser': [sys.executable, str(Path(__file__).with_name('bench_viewer.py')),
                    'browser', f'http://127.0.0.1:{port}'],
    }  # fmt: skip

    def start(name: str) -> None:
        prefix = pin['loop'] if name == 'container' else pin['rest']
        procs[name] = loopmon.start(name, commands[name], env, logs / f'{name}_{restarts}.log',
                                    prefix=prefix)  # fmt: skip

    rclpy.init()
    node = Node('soak_client')
    diag, warnings, rosout = [], Counter(), []
    q_now = [None]

    def on_diag(msg) -> None:
        for s in msg.status:
            v = {kv.key: kv.value for kv in s.values}
            diag.append((time.monotonic(), s.name.split(':')[0], float(v.get('rate_hz', 'nan')),
                         int(float(v.get('missed', 0)))))

    def on_log(msg) -> None:
        if msg.level >= Log.WARN:
            warnings[f'{msg.name}: {warning_kind(msg.msg)}'] += 1
        if msg.name == 'servo_node' and 'rejected' in msg.msg:
            rosout.append((time.monotonic(), msg.msg))

    def on_state(msg) -> None:
        q_now[0] = (np.array(msg.position), np.array(msg.velocity))

    node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, DIAGNOSTICS_QOS)
    node.create_subscription(Log, '/rosout', on_log,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(JointState, JOINT_STATES_DECIMATED, on_state, 10)
    goal_pub = node.create_publisher(JointTrajectory, JOINT_TRAJECTORY, GOAL_QOS)
    pose_pub = node.create_publisher(PoseStamped, TARGET_POSE, POSE_QOS)
    payload_pub = node.create_publisher(Inertia, PAYLOAD, LATCHED_QOS)
    ex = EventsExecutor()
    ex.add_node(node)
    goals = []
    t0 = time.monotonic()

    def send_goal(q_goal) -> None:
        cmd = [str(BIN / 'send_goal'), '--rad', *map(str, q_goal), '--time', '1.5',
               '--timeout', '20', *ros]  # fmt: skip
        try:
            subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, timeout=30, start_new_session=True,
                           check=False)  # fmt: skip
        except subprocess.TimeoutExpired:  # run() has killed it
            crashes.append((round(time.monotonic() - t0, 1), 'send_goal', 'timeout'))

    payload = [0.0]
    arm_params = AsyncParameterClient(node, 'arm_sim')

    def load_arm(mass: float) -> None:
        """Put the payload on the simulated arm (arm_sim's run-time payload_mass and
        payload_com_z, what `ros2 param set` calls) before it is announced: a payload
        announced to the controllers but absent from the arm is a wrong model, not a soak."""
        if not arm_params.services_are_ready():
            spin_until(arm_params.services_are_ready, 10.0)
        future = arm_params.set_parameters([Parameter('payload_mass', value=mass),
                                            Parameter('payload_com_z', value=0.05)])
        spin_until(future.done, 10.0)
        results = future.result().results if future.done() else []
        if not results or not all(r.successful for r in results):
            crashes.append((round(time.monotonic() - t0, 1), 'arm_sim payload',
                            [r.reason for r in results] or 'no answer'))  # fmt: skip

    def spin_until(done, seconds: float) -> None:
        end = time.monotonic() + seconds
        while not done() and time.monotonic() < end:
            spin(0.02)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
            for name, p in procs.items():
                if p.popen.poll() is not None and name not in killed:
                    crashes.append((round(time.monotonic() - t0, 1), name, p.popen.returncode))
                    killed.add(name)

    killed: set[str] = set()
    try:
        if recording.exists():
            recording.unlink()
        start('container')
        start('dynamics_node')
        for name in attach:
            start(name)
        deadline = time.monotonic() + 90.0
        while (q_now[0] is None or goal_pub.get_subscription_count() == 0) \
                and time.monotonic() < deadline:  # fmt: skip
            spin(0.2)
        if q_now[0] is None:
            raise RuntimeError(f'no joint states within 90 s (logs: {logs})')
        t0, t0_wall = time.monotonic(), time.time()
        next_rss = 0.0
        cpu_samples: list[tuple[float, dict, float | None]] = []
        next_restart = args.restart_every * 60.0 if args.restart_every > 0 else float('inf')
        end = args.minutes * 60.0
        k = 0
        while time.monotonic() - t0 < end:
            now = time.monotonic() - t0
            if now >= next_rss:
                for name, p in procs.items():  # one series per dynamics_node incarnation
                    key = f'{name}#{restarts}' if name == 'dynamics_node' else name
                    rss[key].append((round(now, 1), rss_kb(p.pid)))
                    pids[key] = p.pid
                planner = planning_process(procs['container'].pid)
                if planner is not None:  # the servo's planning process, once it runs
                    rss['planning process'].append((round(now, 1), rss_kb(planner)))
                    pids['planning process'] = planner
                cpu_samples.append((now, loopmon.cpu_jiffies(),
                                    loopmon.cpu_seconds(procs['container'].pid)))
                next_rss += args.rss_every
            if now >= next_restart:
                os.killpg(procs['dynamics_node'].pid, signal.SIGKILL)
                procs['dynamics_node'].popen.wait()
                restarts += 1
                start('dynamics_node')
                next_restart += args.restart_every * 60.0
            if k % 10 == 9:
                m = float(rng.choice([0.0, rng.uniform(0.2, 2.0)]))
                load_arm(m)  # the load is really on the simulated arm ...
                payload_pub.publish(Inertia(m=m, com=Vector3(z=0.05)))  # ... and announced
                payload[0] = m
            cartesian = k % 3 == 2
            q_goal = mid + half * rng.uniform(-1.0, 1.0, 6)
            if cartesian:  # the tool 5..15 cm from where it is, same orientation
                Tq = kin.fk(q_now[0][0])
                step = rng.normal(size=3)
                Tq[:3, 3] += step / np.linalg.norm(step) * rng.uniform(0.05, 0.15)
                pose_pub.publish(pose_msg(Tq[:3, 3], quat_from_matrix(Tq[:3, :3])))
            elif args.send_goal:  # a new process (a DDS participant) per goal, as from a shell
                send_goal(q_goal)
            else:
                goal_pub.publish(trajectory_msg([q_goal.tolist()], [1.5]))
            sent, n_rej = time.monotonic(), len(rosout)
            reached = False
            limit = args.goal_every or WAIT_S
            while time.monotonic() - sent < limit and len(rosout) == n_rej:
                spin(0.05 if args.goal_every else 0.1)
                q, qd = q_now[0]
                if np.abs(qd).max() > 0.01:
                    continue
                if cartesian:
                    reached = np.linalg.norm(kin.fk(q)[:3, 3] - Tq[:3, 3]) < 2e-3
                else:
                    reached = np.rad2deg(np.abs(q - q_goal)).max() < 0.2
                if reached and not args.goal_every:
                    break
            verdict = ('reached' if reached else 'rejected: ' + rosout[-1][1]
                       if len(rosout) > n_rej else f'not reached in {limit:g} s')  # fmt: skip
            goals.append({'t': round(sent - t0, 2), 'kind': 'pose' if cartesian else 'joint',
                          'verdict': verdict, 'payload_kg': payload[0]})  # fmt: skip
            k += 1
        for name, p in procs.items():
            key = f'{name}#{restarts}' if name == 'dynamics_node' else name
            rss[key].append((round(time.monotonic() - t0, 1), rss_kb(p.pid)))
        planner = planning_process(procs['container'].pid)
        if planner is not None:
            rss['planning process'].append((round(time.monotonic() - t0, 1), rss_kb(planner)))
    finally:
        rcs = loopmon.stop_all(list(procs.values()))
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()

    per_minute = defaultdict(lambda: defaultdict(list))
    for t, name, rate, missed in diag:
        if t >= t0:
            per_minute[name][int((t - t0) // 60)].append((rate, missed))
    loops = {name: [{'minute': m, 'rate_hz': float(np.nanmean([r for r, _ in v])),
                     'missed': int(sum(x for _, x in v))} for m, v in sorted(mins.items())]
             for name, mins in per_minute.items()}  # fmt: skip
    verdicts = Counter(g['verdict'] if not g['verdict'].startswith('rejected') else 'rejected'
                       for g in goals)  # fmt: skip
    report = {'machine': machine, 'load_at_end': os.getloadavg(), 'minutes': args.minutes,
              'restarts': restarts,
              'crashes': crashes, 'exit_codes': rcs, 'goals': goals,
              'goal_verdicts': dict(verdicts), 'warnings': dict(warnings),
              'rss_kb': dict(rss),
              'rss_growth_kb_per_h': {k: slope_kb_per_h(v) for k, v in rss.items()},
              'rss_growth_by_third_kb_per_h': {k: slopes_by_part(v) for k, v in rss.items()},
              'loops_per_minute': loops, 'cpu_per_minute': cpu_by_minute(cpu_samples),
              'attached': attach, 'pinned': bool(plan['loop']),
              'servo_rate_hz': mean_rate(loops.get('servo_node', [])),
              'servo_rate_after_first_minute_hz': mean_rate_after_first_minute(
                  loops.get('servo_node', []), args.minutes)}  # fmt: skip
    if 'recorder' in attach:
        report['recorder_queue_high_water'] = queue_high_water(logs / 'recorder_0.log')
    if args.tracemalloc is not None:
        report['heap_growth'] = heap_growth(args.tracemalloc, pids, t0_wall + 60.0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(report['machine'])
    print(f'{args.minutes:g} min, dynamics_node restarted {restarts} x, crashes {crashes}')
    print(f'goals: {len(goals)} {dict(verdicts)}')
    print(f'attached: {", ".join(attach) or "nothing"}; '
          + (f'container on CPU {plan["loop"]}, the rest on {plan["rest"]}' if plan['loop']
             else 'not pinned'))  # fmt: skip
    for name, v in loops.items():
        print(f'{name}: ' + ', '.join(f'{x["rate_hz"]:.1f} Hz/{x["missed"]}' for x in v))
    loop_cpu = f'cpu{plan["loop"][-1]}' if plan['loop'] else None
    for name in sorted({n for row in report['cpu_per_minute'] for n in row['cpus']}):
        mark = " (the loop's)" if name == loop_cpu else ''
        print(f'{name}{mark} busy / steal % per minute: ' + ', '.join(
            f'{row["cpus"][name]["busy_pct"]:.0f}/{row["cpus"][name]["steal_pct"]:.1f}'
            for row in report['cpu_per_minute'] if name in row['cpus']))  # fmt: skip
    print('container CPU per minute [% of a core]: ' + ', '.join(
        f'{row["container_pct"]:.0f}' for row in report['cpu_per_minute']
        if 'container_pct' in row))  # fmt: skip
    for name, s in report['rss_growth_kb_per_h'].items():
        print(f'RSS {name}: {rss[name][0][1]} -> {rss[name][-1][1]} kB, growth '
              f'{"n/a" if s is None else f"{s:.0f} kB/h ({s / 3600:.3f} kB/s)"} '
              '(least squares from minute 1); by thirds: '
              + ', '.join('n/a' if x is None else f'{x:.0f}'
                          for x in report['rss_growth_by_third_kb_per_h'][name]))
    if 'recorder_queue_high_water' in report:
        print(f'recorder writer queue: at most {report["recorder_queue_high_water"]} '
              'messages waiting')
    for kind, n in warnings.most_common():
        print(f'  {n:5d}  {kind}')
    for name, lines in report.get('heap_growth', {}).items():
        print(f'Python heap of {name} (tracemalloc):')
        print('\n'.join('  ' + line for line in lines))
    if args.against is not None:
        reference = json.loads(args.against.read_text())
        base = reference.get('servo_rate_hz')
        rate = report['servo_rate_hz']
        print(f'servo rate: {rate:.2f} Hz over {args.minutes:g} min against {base:.2f} Hz in '
              f'{args.against}: ratio {rate / base:.4f} (goal: within 0.5 %)')
        base1 = reference.get('servo_rate_after_first_minute_hz')
        rate1 = report['servo_rate_after_first_minute_hz']
        if base1 is not None and math.isfinite(base1) and math.isfinite(rate1):
            print(f'servo rate after the first minute: {rate1:.2f} Hz against {base1:.2f} Hz: '
                  f'ratio {rate1 / base1:.4f}')
    print(f'wrote {args.out}')
    return 0 if not crashes else 1


def free_port() -> int:
    """A TCP port free on loopback now (for the viewer's page)."""
    import socket

    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def mean_rate(minutes: list[dict]) -> float:
    """The servo's rate over a run [Hz]: the mean of its minutes' rates, the last (partial)
    minute left out when there are more."""
    rates = [m['rate_hz'] for m in minutes]
    rates = rates[:-1] if len(rates) > 1 else rates
    return float(sum(rates) / len(rates)) if rates else float('nan')


def mean_rate_after_first_minute(minutes: list[dict], run_minutes: float) -> float:
    """The mean of the servo's rates over the whole minutes after minute 0 [Hz] (NaN if
    there is none): the run without its start-up."""
    rates = [m['rate_hz'] for m in minutes if 1 <= m['minute'] < int(run_minutes)]
    return float(sum(rates) / len(rates)) if rates else float('nan')


if __name__ == '__main__':
    sys.exit(main())
