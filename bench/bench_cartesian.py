"""
Operational-space control (issue 12): the cost of the kinematics, of the configuration
node's task-space terms and of the servo's Cartesian period; the closed loop ROS-free, through
the three nodes in lockstep, and as three processes in real time.

    .venv/bin/python bench/bench_cartesian.py [--quick] [--rt-runs N] [--no-rt]

The motion everywhere: the tool frame (= frame 6 at the wrist centre) 0.4 m along
(0, 0.32, -0.24) m and 30 deg about z0 from q = (0, -30, 60, 0, 45, 0) deg, default Cartesian
limits (2.03 s), then 1 s to settle (1.5 s in real time). The plant: measured parameters,
friction, RK4 at 1 kHz; the controller: ExplicitModel('full', 'table_a3'), 12-bit D/A.

- **ROS-free** (:class:`puma560_control.sim.cartesian_loop.CartesianLoop`: the servo's real
  core on the plant, the configuration terms computed in line): the motion starts at rest
  at q0.
- **Nodes in lockstep** (:class:`puma560_control.composition.harness.LockstepLoop`: arm_sim,
  dynamics_node and servo_node over DDS in simulated time): from the zero pose a joint goal
  to q0 (1.2 s), then the target at t = 1.5 s.

Rows: ``operational`` (the operational-space law on the task terms) and ``joint (IK)``
(the baseline: joint computed torque following the same path through IK every period),
each with the configuration terms (A, B, C, g and the task terms) at 250 Hz (divider 4,
the shipped configuration) and every period (divider 1: the arm's decimation 1, the dynamics
node at 1 kHz). Columns: final position and orientation error after settling, the wrist
centre's largest distance from the straight line during the motion, the largest and RMS
tracking error (position, orientation) against the reference during the motion, the peak
torque as a fraction of Table 7's maximum from the target on. The ratio rows divide the
divider-4 errors by the divider-1 ones: the cost of computing the configuration terms at a
quarter of the servo rate.

- **Real time**: the console scripts ``arm_sim``, ``dynamics_node`` and ``servo_node`` with
  config/puma560.yaml on a private ROS domain on loopback; ``send_goal --deg 0 -30 60 0 45 0
  --time 1.5 --wait``, then this script publishes the target on ``target_pose`` and records
  ``joint_states/decimated`` (250 Hz) and the servo's /diagnostics. Reported per run: the
  final tool error (last sample), the wrist centre's largest distance from the line, the
  servo's achieved rate (its /diagnostics), how often it evaluated the terms itself (stale
  terms on a loaded machine), the CPU of the three processes and of the rest of the machine
  (/proc) and the load average. The issue's goal: 1 mm, 0.2 deg, 2 mm of the line. These are
  one run's numbers on a shared 2-core VM: nothing passes or fails on them.

Timings: each is the best of several ``timeit`` rounds (a shared machine only ever adds
time), single state, in µs per call. Writes ``bench/out/cartesian.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import (  # noqa: E402
    BIN,
    CONFIG,
    OUT,
    fmt_markdown,
    fmt_table,
    isolate_ros,
    loadavg,
    machine_info,
    machine_line,
    sig,
)
from loopmon import machine_cpu  # noqa: E402

isolate_ros()  # before rclpy is imported (by the harness)

import numpy as np  # noqa: E402

from puma560_control.servo.cartesian_trajectory import (  # noqa: E402
    CartesianPlanner,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore  # noqa: E402
from puma560_control.servo.trajectory import PUMA560_LIMITS, TrajectoryPoint, validate_goal  # noqa: E402
from puma560_control.sim.cartesian_loop import CartesianLoop  # noqa: E402
from puma560_control.wire.contract import TASK_BLOCKS, LabelledArrayWire  # noqa: E402
from puma560_control.wire.names import JOINT_NAMES  # noqa: E402
from puma560_control.wire.task_terms import TaskSource  # noqa: E402
from puma560_control.wire.terms_msg import (  # noqa: E402
    DynamicsTerms,
    TermsReader,
    parse,
    terms_data,
)
from puma560_dynamics import ExplicitModel  # noqa: E402
from puma560_dynamics.operational import DAMPING_ONSET, MAX_DAMPING, task_terms  # noqa: E402
from puma560_dynamics.parameters import MAX_TORQUE  # noqa: E402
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
T_GOAL = 0.1  # [s] ROS-free: the target is sent here
T_POSE = 1.5  # [s] lockstep: the target is sent here, after the joint goal to Q0
SETTLE = 1.0  # [s]
RT_SETTLE = 1.5  # [s]
NAMES = list(JOINT_NAMES)
KIN = ToolKinematics()


def goal(kin: ToolKinematics = KIN):
    T = kin.fk(Q0)
    return validate_pose(T[:3, 3] + DP, quat_from_matrix(exp_so3(ROT) @ T[:3, :3]))


def best_us(fn, number: int, rounds: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=rounds)) / number * 1e6


# -- timings ------------------------------------------------------------------------------------
def _core(**config) -> ServoCore:
    quiet = Log(lambda m: None, lambda m: None, lambda m: None)
    return ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, **config), quiet)


def timings(rounds: int) -> dict[str, float]:
    kin = KIN
    model = ExplicitModel('full', 'table_a3')
    q = Q0 + 0.01
    qd = np.full(6, 0.3)
    Qb = np.tile(q, (1000, 1))
    T = kin.fk(q)
    A, B, C, g = model.terms(q)
    tt = task_terms(kin, A, q)
    source = TaskSource.of(kin.tool, DAMPING_ONSET, MAX_DAMPING)
    wire = LabelledArrayWire(TASK_BLOCKS)
    raw = wire.encode(terms_data(A, B, C, g, q, 1.0, tt, source))
    reader = TermsReader()
    planner = CartesianPlanner(kin)
    start = joint_to_cartesian(kin, Q0, np.zeros(6), np.zeros(6))
    g_pose = goal(kin)
    n = 2000
    out = {
        'fk': best_us(lambda: kin.fk(q), n, rounds),
        'fk_jacobian': best_us(lambda: kin.fk_jacobian(q), n, rounds),
        'jacobian_terms (J, D, E)': best_us(lambda: kin.jacobian_terms(q), n, rounds),
        'fk_jacobian batch, per state': best_us(lambda: kin.fk_jacobian(Qb), 20, rounds) / 1000,
        'ik (8 branches)': best_us(lambda: kin.ik(T), n, rounds),
        'model.terms (A, B, C, g)': best_us(lambda: model.terms(q), n, rounds),
        'dynamics_node: task_terms': best_us(lambda: task_terms(kin, A, q), n // 4, rounds),
        'dynamics_node: pack + encode dynamics_terms with the task blocks': best_us(
            lambda: wire.encode(terms_data(A, B, C, g, q, 1.0, tt, source)), n // 4, rounds),
        'servo: dynamics_terms with the task blocks, read + checks': best_us(
            lambda: parse(reader.read(raw)), n // 4, rounds),
        'plan + path check (2 s motion)': best_us(lambda: planner.plan(g_pose, 0.0, start, Q0),
                                                  5, rounds),
    }
    # the servo's period (a state in, the command out) on received terms, 1000 periods of a
    # motion per round (each round sends the goal again: the stamps keep increasing)
    for label, config, cartesian in (('joint reference', {}, False),
                                     ('Cartesian, operational', {}, True),
                                     ('Cartesian, joint (IK)', {'cartesian_tracking': 'joint'},
                                      True)):  # fmt: skip
        core = _core(**config)
        core.accept_state_values(Q0.copy(), np.zeros(6), 0)
        core.take_terms(DynamicsTerms(0.0, Q0, *model.terms(Q0), task_terms(kin, model.A(Q0),
                                                                            Q0),
                                      source.values()))  # fmt: skip
        core.stale_after = 1e9  # the same terms all along (the timing is of the period)
        joint_goal = validate_goal(NAMES, [TrajectoryPoint(list(Q0 + 0.3), [], [], 2.0)], NAMES,
                                   PUMA560_LIMITS)  # fmt: skip
        ns, best = 0, math.inf
        for _ in range(rounds):
            core.accept_state_values(Q0.copy(), np.zeros(6), ns)
            core.send_pose(g_pose) if cartesian else core.send_joint_goal(joint_goal)
            w0 = time.perf_counter()
            for _ in range(1000):
                ns += 1_000_000
                core.accept_state_values(q, qd, ns)
                core.step()
            best = min(best, (time.perf_counter() - w0) * 1e3)  # [us] per period
            ns += 1_000_000
        out[f'servo period: {label}'] = best
    return out


# -- metrics --------------------------------------------------------------------------------------
def metrics(t, q, command, traj, target, kin: ToolKinematics = KIN) -> dict:
    """Errors of one recorded motion (t (M,) [s], q (M, 6), command (M, 6)) against its
    Cartesian trajectory and target (module docstring)."""
    T = kin.fk(q)
    pos = T[:, :3, 3]
    ori = np.array([quat_from_matrix(R) for R in T[:, :3, :3]])
    moving = (t >= traj.start_time) & (t <= traj.end_time)
    cart = t >= traj.start_time  # the Cartesian part of the record (the torque columns)
    p0, p1 = traj.start.position, traj.target.position
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = kin.wrist_centre(q[moving]) - p0
    line = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
    ref = traj.sample_many(t[moving])
    ep = np.linalg.norm(ref.position - pos[moving], axis=1)
    eo = np.array([np.linalg.norm(orientation_error(a, b))
                   for a, b in zip(ref.orientation, ori[moving], strict=True)])  # fmt: skip
    return {
        'final_position_mm': 1e3 * float(np.linalg.norm(pos[-1] - target.position)),
        'final_orientation_deg': math.degrees(quat_angle(ori[-1], target.orientation)),
        'line_max_mm': 1e3 * float(line.max()),
        'track_max_mm': 1e3 * float(ep.max()),
        'track_rms_mm': 1e3 * float(np.sqrt(np.mean(ep**2))),
        'track_max_deg': math.degrees(float(eo.max())),
        'track_rms_deg': math.degrees(float(np.sqrt(np.mean(eo**2)))),
        'peak_torque_fraction': float((np.abs(command[cart]) / MAX_TORQUE).max()),
        'saturated_periods': int((np.abs(command[cart]) >= MAX_TORQUE - 2 * MAX_TORQUE / 2048)
                                 .any(axis=1).sum()),
        'duration_s': traj.duration,
        'periods': len(t),
    }


def ros_free(tracking: str, divider: int) -> dict:
    loop = CartesianLoop(Q0, tracking=tracking, divider=divider)
    tgt = goal(loop.kin)
    loop.run_until(T_GOAL)
    traj = loop.send_pose(tgt)
    w0 = time.perf_counter()
    loop.run_until(traj.end_time + SETTLE)
    wall = time.perf_counter() - w0
    rec = loop.record()
    out = metrics(rec['t'], rec['q'], rec['command'], traj, tgt)
    out.update(tracking=tracking, divider=divider, wall_s=wall,
               servo_us_per_period=1e6 * loop.servo_time / len(rec['t']),
               terms_us_per_update=1e6 * loop.terms_time / math.ceil(len(rec['t']) / divider))
    return out


def lockstep(tracking: str, divider: int) -> dict:
    from puma560_control.composition.harness import LockstepLoop

    rate = 1000.0 / divider
    with LockstepLoop(arm={'decimation': divider},
                      servo={'cartesian_tracking': tracking,
                             'stale_terms_s': max(0.02, 2.0 / rate)},
                      dynamics={'rate_hz': rate}) as loop:  # fmt: skip
        w0 = time.perf_counter()
        loop.run_until(0.05)
        if loop.send_goal([np.rad2deg(Q0)], [1.2], degrees=True) != 'accepted':
            raise RuntimeError('joint goal rejected')
        loop.run_until(T_POSE)
        tgt = goal()
        if loop.send_pose(tgt.position, tgt.orientation) != 'accepted':
            raise RuntimeError('target rejected: '
                               + loop.servo.core.rejections.last_reason['target_pose'])
        traj = loop.servo.core.traj
        loop.run_until(traj.end_time + SETTLE)
        wall = time.perf_counter() - w0
        rec = loop.record()
        stats = dict(loop.servo.core.stats)
    out = metrics(rec['t'], rec['q'], rec['command'], traj, tgt)
    out.update(tracking=tracking, divider=divider, wall_s=wall,
               local_evaluations=stats['local_evaluations'],
               task_local_evaluations=stats['task_local_evaluations'])
    return out


COLUMNS = [('final_position_mm', 'final [mm]'), ('final_orientation_deg', 'final [deg]'),
           ('line_max_mm', 'line max [mm]'), ('track_max_mm', 'track max [mm]'),
           ('track_rms_mm', 'RMS [mm]'), ('track_max_deg', 'track max [deg]'),
           ('track_rms_deg', 'RMS [deg]'), ('peak_torque_fraction', 'peak |tau|/max')]


def table(runs: list[dict]) -> tuple[list[str], list[list[str]]]:
    headers = ['law, terms at'] + [h for _, h in COLUMNS]
    hz = {4: '250 Hz', 1: '1 kHz'}
    rows = [[f'{r["tracking"]}, {hz[r["divider"]]}'] + [sig(r[k]) for k, _ in COLUMNS]
            for r in runs]  # fmt: skip
    for tr in ('operational', 'joint'):
        a, b = (next(r for r in runs if r['tracking'] == tr and r['divider'] == d) for d in (4, 1))
        rows.append([f'{tr}, 250 Hz / 1 kHz'] + [sig(a[k] / b[k]) if b[k] else '-'
                                                 for k, _ in COLUMNS])  # fmt: skip
    return headers, rows


# -- real time -------------------------------------------------------------------------------------
CLK_TCK = os.sysconf('SC_CLK_TCK')


def _cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _stop(procs: dict[str, subprocess.Popen], timeout: float = 15.0) -> dict[str, int]:
    """SIGINT each process started here (they exit 0), SIGKILL its session after timeout."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    rcs = {}
    for name, p in procs.items():
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()
        rcs[name] = p.returncode
    return rcs


def realtime(run: int, logs: Path) -> dict:
    """One real-time run (module docstring)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from puma560_control.wire.cdr import read_joint_state
    from puma560_control.wire.contract import (
        DIAGNOSTICS,
        DIAGNOSTICS_QOS,
        JOINT_STATES_DECIMATED,
        POSE_QOS,
        TARGET_POSE,
        JointStateWire,
        pose_msg,
        stream_qos,
    )

    env = dict(os.environ)
    logs.mkdir(parents=True, exist_ok=True)
    ros = ['--ros-args', '--params-file', str(CONFIG)]
    procs: dict[str, subprocess.Popen] = {}
    ctx = None
    node = None
    load0 = loadavg()
    try:
        for name in ('arm_sim', 'dynamics_node', 'servo_node'):
            with open(logs / f'{name}_{run}.log', 'w') as fh:
                procs[name] = subprocess.Popen([str(BIN / name), *ros], env=env,
                                               stdin=subprocess.DEVNULL, stdout=fh,
                                               stderr=subprocess.STDOUT,
                                               start_new_session=True)  # fmt: skip
        move = subprocess.run([str(BIN / 'send_goal'), '--deg', *[f'{x:g}' for x in
                                                                  np.rad2deg(Q0)],
                               '--time', '1.5', '--wait', '--tolerance-deg', '0.05',
                               '--timeout', '60'], env=env, capture_output=True, text=True,
                              timeout=90)  # fmt: skip
        if move.returncode != 0:
            raise RuntimeError(f'joint move failed: {move.stdout} {move.stderr}')
        ctx = Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node('cartesian_bench', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        wire = JointStateWire()
        states: list[tuple[float, np.ndarray]] = []

        def on_state(raw: bytes) -> None:
            q, qd = np.empty(6), np.empty(6)
            ns = read_joint_state(np.frombuffer(raw, dtype=np.uint8), wire.names_blob, q, qd)
            if ns >= 0:
                states.append((ns * 1e-9, q))

        diags: list[dict] = []

        def on_diag(msg) -> None:
            for st in msg.status:
                if st.name.startswith('servo_node'):
                    diags.append({kv.key: kv.value for kv in st.values})

        node.create_subscription(JointState, JOINT_STATES_DECIMATED, on_state,
                                 stream_qos('best_effort'), raw=True)  # fmt: skip
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, DIAGNOSTICS_QOS)
        pub = node.create_publisher(PoseStamped, TARGET_POSE, POSE_QOS)
        deadline = time.monotonic() + 10.0
        while (pub.get_subscription_count() == 0 or len(states) < 10) and \
                time.monotonic() < deadline:  # fmt: skip
            ex.spin_once(timeout_sec=0.05)
        tgt = goal()
        cpu0 = {n: _cpu_seconds(p.pid) for n, p in procs.items()}
        own0 = time.process_time()
        m0, w0 = machine_cpu(), time.monotonic()
        states.clear()
        diags.clear()
        t_sent = time.time()
        pub.publish(pose_msg(tgt.position, tgt.orientation))
        duration = CartesianPlanner(KIN).plan(tgt, 0.0, joint_to_cartesian(
            KIN, Q0, np.zeros(6), np.zeros(6)), Q0).duration  # fmt: skip
        end = time.monotonic() + duration + RT_SETTLE
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        m1, w1 = machine_cpu(), time.monotonic()
        cpu1 = {n: _cpu_seconds(p.pid) for n, p in procs.items()}
        own = time.process_time() - own0
        ex.shutdown()
    finally:
        if node is not None:
            node.destroy_node()
        if ctx is not None:
            rclpy.try_shutdown(context=ctx)
        rcs = _stop(procs)
    servo_log = (logs / f'servo_node_{run}.log').read_text()
    wall = w1 - w0
    total_pct = 100.0 * (m1[0] - m0[0]) / max(1, m1[1] - m0[1]) * os.cpu_count()
    ours = {n: 100.0 * (cpu1[n] - cpu0[n]) / wall for n in procs}
    t = np.array([s for s, _ in states])
    q = np.array([x for _, x in states])
    T = KIN.fk(q)
    p0 = KIN.fk(Q0)[:3, 3]
    u = (tgt.position - p0) / np.linalg.norm(tgt.position - p0)
    rel = KIN.wrist_centre(q) - p0
    line = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
    rates = [float(d['rate_hz']) for d in diags if 'rate_hz' in d]
    return {
        'run': run,
        'final_position_mm': 1e3 * float(np.linalg.norm(T[-1, :3, 3] - tgt.position)),
        'final_orientation_deg': math.degrees(quat_angle(quat_from_matrix(T[-1, :3, :3]),
                                                         tgt.orientation)),
        'line_max_mm': 1e3 * float(line.max()),
        'samples': len(t), 'window_s': wall, 'sent_at': t_sent,
        'servo_rate_hz': rates,
        'stale_logs': servo_log.count('stale ('),
        'task_stale_logs': servo_log.count('task_terms stale'),
        'accepted': 'target_pose accepted' in servo_log,
        'cpu_pct': ours, 'bench_cpu_pct': 100.0 * own / wall,
        'machine_busy_pct_of_one_core': total_pct,
        'others_pct_of_one_core': total_pct - sum(ours.values()) - 100.0 * own / wall,
        'loadavg_before': load0, 'loadavg_after': loadavg(), 'exit_codes': rcs,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='fewer timing rounds, one RT run')
    ap.add_argument('--rt-runs', type=int, default=3, help='real-time runs (default 3)')
    ap.add_argument('--no-rt', action='store_true', help='skip the real-time runs')
    args = ap.parse_args(argv)
    import rclpy.logging as rlog

    for name in ('arm_sim', 'servo_node', 'dynamics_node'):
        rlog.set_logger_level(name, rlog.LoggingSeverity.ERROR)
    rounds = 3 if args.quick else 7
    info = machine_info()
    print(machine_line(info))
    times = timings(rounds)
    print(fmt_table(['single state', 'µs'], [[k, sig(v)] for k, v in times.items()],
                    title=f'\nTimings (best of {rounds} rounds)'))  # fmt: skip
    report = {'machine': info, 'timings_us': times}
    for key, label, fn in (('ros_free', 'ROS-free loop on the servo core', ros_free),
                           ('lockstep', 'the three nodes in lockstep', lockstep)):
        runs = [fn(tr, d) for tr in ('operational', 'joint') for d in (4, 1)]
        headers, rows = table(runs)
        title = (f'\nClosed loop, {label}: 0.4 m and 30 deg in {runs[0]["duration_s"]:.2f} s, '
                 'then 1 s (errors during the motion; final after settling)')
        print(fmt_table(headers, rows, title=title))
        for r in runs:
            extra = (f'servo {r["servo_us_per_period"]:.0f} µs/period, terms '
                     f'{r["terms_us_per_update"]:.0f} µs/update' if key == 'ros_free' else
                     f'local evaluations {r["local_evaluations"]}, task terms '
                     f'{r["task_local_evaluations"]}')  # fmt: skip
            print(f'  {r["tracking"]:<11} /{r["divider"]}: {r["periods"]} periods, '
                  f'{r["saturated_periods"]} saturated, wall {r["wall_s"]:.2f} s ({extra})')
        report[key] = {'runs': runs, 'markdown': fmt_markdown(headers, rows)}
    if not args.no_rt:
        n = 1 if args.quick else args.rt_runs
        rt = [realtime(k, OUT / 'cartesian_rt_logs') for k in range(n)]
        headers = ['run', 'final [mm]', 'final [deg]', 'line max [mm]', 'servo Hz (min-max)',
                   'stale logs', 'CPU arm/dyn/servo [%]', 'others [%]', 'load 1 min']
        rows = []
        for r in rt:
            rate = (f'{min(r["servo_rate_hz"]):.0f}-{max(r["servo_rate_hz"]):.0f}'
                    if r['servo_rate_hz'] else '-')  # fmt: skip
            c = r['cpu_pct']
            rows.append([r['run'], sig(r['final_position_mm']), sig(r['final_orientation_deg']),
                         sig(r['line_max_mm']), rate, r['stale_logs'],
                         f'{c["arm_sim"]:.0f}/{c["dynamics_node"]:.0f}/{c["servo_node"]:.0f}',
                         f'{r["others_pct_of_one_core"]:.0f}',
                         f'{r["loadavg_before"][0]:.2f}' if r['loadavg_before'] else '?'])
        print(fmt_table(headers, rows, title='\nReal time, three processes, config/puma560.yaml '
                        '(goal: 1 mm, 0.2 deg, 2 mm of the line); CPU in % of one core over '
                        'the window'))  # fmt: skip
        report['realtime'] = {'runs': rt, 'markdown': fmt_markdown(headers, rows)}
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / ('cartesian_quick.json' if args.quick else 'cartesian.json')
    path.write_text(json.dumps(report, indent=1, default=str))
    print(f'\nwrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
