"""
The real-time loop measurement shared by bench_servo_loop (part 2, loopback) and
bench_distributed (part 4, two network namespaces): start a layout of the nodes as
processes, monitor them from another, move the arm, and reduce what was seen to the table's
numbers.

What is measured comes from the loops themselves and from the kernel, not from extra
subscribers on the 1 kHz streams (which would add their own cost to the loop):

- every loop publishes its statistics on ``/diagnostics`` once a second
  (:func:`puma560_control.wire.contract.loop_status`): rate, period and execution time (mean,
  p50, p99, max), missed periods (> 1.5 x nominal); the servo also its tracking RMS and the
  age of the terms it used, arm_sim the effort commands it received per second and the
  latency from publishing a state to receiving the command computed from it (the loop's
  stamp -> command time, as the hardware sees it);
- CPU per process: utime + stime of all its threads from /proc/<pid>/stat over the window,
  in % of one core.

The monitor (``python bench/loopmon.py monitor --out FILE.json``) is its own process (it
can run in a network namespace next to the servo): it subscribes ``/diagnostics`` only,
prints ``READY`` once every expected loop reports periods, publishes the motion (one
JointTrajectory: the standard target and back, twice, 10 s) when it receives SIGUSR1, and
writes what it received on SIGINT.

Floors, for the same machine in the same run (:func:`floor`): an empty 1 kHz timer alone
in a process; two processes exchanging a JointState and a 6-value command each period, and
the same two nodes in one process; a plain Python loop sleeping to 1 ms deadlines.

Run without arguments (as ``make bench`` does with every ``bench/*.py``) it prints this
summary's first line and exits 0.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
CLK_TCK = os.sysconf('SC_CLK_TCK')

# The motion during the measurement: the standard target and back, twice (time_from_start [s]).
TARGET_DEG = (45.0, -30.0, 60.0, 30.0, 45.0, 60.0)
ZERO_DEG = (0.0,) * 6
MOTION = ((TARGET_DEG, 2.5), (ZERO_DEG, 5.0), (TARGET_DEG, 7.5), (ZERO_DEG, 10.0))
MOTION_S = 10.0

# What runs where: per layout, the processes and the nodes in each (the console scripts of
# the venv; 'container' is puma560_control.composition.container).
LAYOUTS = {
    'three processes': [('arm_sim', ['arm_sim']), ('dynamics_node', ['dynamics_node']),
                        ('servo_node', ['servo_node'])],
    'container (arm_sim + servo_node), dynamics_node separate':
        [('container', ['arm_sim', 'servo_node']), ('dynamics_node', ['dynamics_node'])],
    'container, topics inside (no direct links), dynamics_node separate':
        [('container', ['arm_sim', 'servo_node', '--topics']),
         ('dynamics_node', ['dynamics_node'])],
    'one container (all three)': [('container', ['arm_sim', 'servo_node', 'dynamics_node'])],
}  # fmt: skip
SHORT = {'three processes': 'three processes',
         'container (arm_sim + servo_node), dynamics_node separate': 'container + dynamics',
         'container, topics inside (no direct links), dynamics_node separate':
             'container (topics) + dynamics',
         'one container (all three)': 'one container'}  # fmt: skip


# -- the monitor process --------------------------------------------------------------------
def monitor_main(argv: list[str]) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog='loopmon.py monitor')
    ap.add_argument('--out', required=True)
    ap.add_argument('--expect', nargs='+', default=['arm_sim', 'servo_node', 'dynamics_node'],
                    help='loops (node names) that must report before READY')
    args = ap.parse_args(argv)

    stop, go = [], []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    signal.signal(signal.SIGUSR1, lambda *a: go.append(1))

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from trajectory_msgs.msg import JointTrajectory

    from puma560_control.wire.contract import (
        DIAGNOSTICS,
        DIAGNOSTICS_QOS,
        GOAL_QOS,
        JOINT_TRAJECTORY,
        trajectory_msg,
    )

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node('loop_monitor')
    rows = []

    def on_diag(msg) -> None:
        now = time.time()
        for s in msg.status:
            rows.append({'recv': now, 'name': s.name, 'level': int.from_bytes(s.level, 'little')
                         if isinstance(s.level, bytes) else int(s.level),
                         'values': {kv.key: kv.value for kv in s.values}})  # fmt: skip

    node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, DIAGNOSTICS_QOS)
    goal_pub = node.create_publisher(JointTrajectory, JOINT_TRAJECTORY, GOAL_QOS)
    ex = EventsExecutor()
    ex.add_node(node)
    ready = False
    sent = None
    try:
        while not stop and rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
            if not ready:
                seen = {r['name'].split(':')[0] for r in rows
                        if float(r['values'].get('periods', 0)) > 0}  # fmt: skip
                if set(args.expect) <= seen and goal_pub.get_subscription_count() > 0:
                    ready = True
                    print('READY', flush=True)
            if go and sent is None:
                goal_pub.publish(trajectory_msg([q for q, _ in MOTION], [t for _, t in MOTION],
                                                degrees=True))  # fmt: skip
                sent = time.time()
                print('SENT', flush=True)
    finally:
        Path(args.out).write_text(json.dumps({'goal_sent': sent, 'rows': rows}))
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# -- floors -------------------------------------------------------------------------------
def floor_main(argv: list[str]) -> int:
    """One floor process (:func:`floor`); prints one JSON line."""
    import argparse

    ap = argparse.ArgumentParser(prog='loopmon.py floor')
    ap.add_argument('kind', choices=('sleep', 'timer', 'ping', 'pong', 'pingpong'))
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--reliability', choices=('reliable', 'best_effort'), default='reliable')
    args = ap.parse_args(argv)
    T = 1.0 / args.rate
    ticks = []
    count = [0]
    if args.kind == 'sleep':
        t0 = time.monotonic_ns()
        for k in range(1, int(args.seconds * args.rate)):
            wait = (t0 + round(k * T * 1e9) - time.monotonic_ns()) * 1e-9
            if wait > 0:
                time.sleep(wait)
            ticks.append(time.monotonic_ns())
    else:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from puma560_control.wire.contract import Float64ArrayWire, JointStateWire

        rel = (ReliabilityPolicy.RELIABLE if args.reliability == 'reliable'
               else ReliabilityPolicy.BEST_EFFORT)  # fmt: skip
        qos = QoSProfile(depth=1, reliability=rel)
        rclpy.init()
        nodes = []
        # The messages of the loop, pre-serialized as the nodes send them (contract wires).
        if args.kind in ('timer', 'ping', 'pingpong'):
            ping = rclpy.create_node('floor_ping')
            nodes.append(ping)
            if args.kind == 'timer':
                ping.create_timer(T, lambda: ticks.append(time.monotonic_ns()))
            else:
                wire = JointStateWire()
                pub = ping.create_publisher(JointState, 'floor_state', qos)
                z = np.zeros(6)

                def tick():
                    ticks.append(time.monotonic_ns())
                    pub.publish(wire.encode(time.time_ns(), z, z, z))

                ping.create_timer(T, tick)
                ping.create_subscription(Float64MultiArray, 'floor_command',
                                         lambda m: count.__setitem__(0, count[0] + 1), qos,
                                         raw=True)  # fmt: skip
        if args.kind in ('pong', 'pingpong'):
            pong = rclpy.create_node('floor_pong')
            nodes.append(pong)
            cmd = Float64ArrayWire()
            cpub = pong.create_publisher(Float64MultiArray, 'floor_command', qos)
            z = np.zeros(6)
            pong.create_subscription(JointState, 'floor_state',
                                     lambda m: cpub.publish(cmd.encode(z)), qos, raw=True)
        ex = EventsExecutor()
        for n in nodes:
            ex.add_node(n)
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    per = np.diff(ticks[10:]) * 1e-9 if len(ticks) > 11 else np.empty(0)
    dev = np.abs(per - T)
    print(json.dumps({'kind': args.kind, 'rate_hz': args.rate, 'periods': len(per),
                      'replies': count[0],
                      'dev_p99_pct': 100 * _pct(dev, 99) / T,
                      'missed': int(np.sum(per > 1.5 * T))}))  # fmt: skip
    return 0


def floor(kind: str, env: dict, rate: float = 1000.0, seconds: float = 6.0,
          reliability: str = 'reliable', prefix=()) -> dict:  # fmt: skip
    """
    A floor measured in subprocesses, CPU from /proc over the last ``seconds`` - 2 s:
    'sleep' (a Python loop sleeping to 1/rate deadlines), 'timer' (an empty rclpy timer at
    ``rate`` on the EventsExecutor's spin_once loop), 'two processes' (one publishing a
    JointState each period, the other answering each with a 6-value command, as arm_sim and
    servo_node do) and 'one process' (the same two nodes on one executor).
    """
    kinds = {'sleep': ['sleep'], 'timer': ['timer'], 'two processes': ['ping', 'pong'],
             'one process': ['pingpong']}[kind]  # fmt: skip
    procs = []
    logs = Path(tempfile.mkdtemp(prefix='loopmon_floor_'))
    try:
        for k in reversed(kinds):  # the answering side first
            cmd = [sys.executable, str(HERE), 'floor', k, '--rate', str(rate), '--seconds',
                   str(seconds), '--reliability', reliability]  # fmt: skip
            procs.append(start(k, cmd, env, logs / f'{k}.log', prefix, stdout_pipe=True))
        time.sleep(2.0)  # start-up and discovery
        for p in procs:
            p.snap()
        b0 = machine_cpu()
        time.sleep(max(1.0, seconds - 3.0))
        b1 = machine_cpu()
        for p in procs:
            p.snap()
        outs = [json.loads(p.popen.communicate(timeout=60)[0].strip().splitlines()[-1])
                for p in procs]  # fmt: skip
    finally:
        stop_all(procs)
    cpu = {p.name: p.cpu_pct() for p in procs}
    main = next(o for o in outs if o['kind'] in ('sleep', 'timer', 'ping', 'pingpong'))
    return {'kind': kind, 'reliability': reliability, 'rate_hz': rate,
            'cpu_pct': sum(v for v in cpu.values() if v is not None), 'cpu_by_process': cpu,
            'dev_p99_pct': main['dev_p99_pct'], 'missed': main['missed'],
            'periods': main['periods'], 'replies': main['replies'],
            'machine_busy_pct': busy_pct(b0, b1)}  # fmt: skip


# -- processes ------------------------------------------------------------------------------
def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process, all its threads [s], or None if it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14, 15 of proc(5)


def machine_cpu() -> tuple[int, int]:
    """(busy, total) jiffies of all CPUs from /proc/stat."""
    vals = [int(x) for x in Path('/proc/stat').read_text().split('\n', 1)[0].split()[1:]]
    idle = vals[3] + vals[4]
    total = sum(vals[:8])
    return total - idle, total


def cpu_jiffies() -> dict[str, list[int]]:
    """Each CPU's row of /proc/stat ('cpu0': [user, nice, system, idle, iowait, irq,
    softirq, steal], jiffies)."""
    rows = {}
    for line in Path('/proc/stat').read_text().splitlines():
        name, *vals = line.split()
        if name.startswith('cpu') and name != 'cpu':
            rows[name] = [int(x) for x in vals[:8]]
    return rows


def cpu_shares(j0: dict[str, list[int]], j1: dict[str, list[int]]) -> dict[str, dict]:
    """Per CPU between two :func:`cpu_jiffies`: 'busy_pct' (all but idle and iowait) and
    'steal_pct' (time the hypervisor gave another guest: the VM's CPU was not ours) [% of
    that CPU's time]."""
    out = {}
    for name, v1 in j1.items():
        d = [b - a for a, b in zip(j0.get(name, v1), v1, strict=True)]
        total = max(1, sum(d))
        out[name] = {'busy_pct': 100.0 * (total - d[3] - d[4]) / total,
                     'steal_pct': 100.0 * d[7] / total}  # fmt: skip
    return out


def busy_pct(b0, b1) -> float:
    """How busy the whole machine was between two :func:`machine_cpu` [% of all cores]."""
    return 100.0 * (b1[0] - b0[0]) / max(1, b1[1] - b0[1])


def wait_quiet(max_busy_pct: float = 25.0, max_wait_s: float = 10.0) -> float:
    """Before a measurement: sample the machine's CPU over 1 s windows until it is at most
    ``max_busy_pct`` busy (% of all cores; other users), for at most ``max_wait_s``. Returns
    the last sample [% of all cores]."""
    deadline = time.monotonic() + max_wait_s
    while True:
        b0 = machine_cpu()
        time.sleep(1.0)
        busy = busy_pct(b0, machine_cpu())
        if busy <= max_busy_pct or time.monotonic() > deadline:
            return busy


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log: Path
    cpu: list = field(default_factory=list)  # (wall, cpu seconds) snapshots

    @property
    def pid(self) -> int:
        return self.popen.pid

    def snap(self) -> None:
        self.cpu.append((time.monotonic(), cpu_seconds(self.pid)))

    def cpu_pct(self) -> float | None:
        """CPU over the first to the last snapshot [% of one core]."""
        (w0, c0), (w1, c1) = self.cpu[0], self.cpu[-1]
        return None if c0 is None or c1 is None or w1 <= w0 else 100 * (c1 - c0) / (w1 - w0)


def pinned_params(extra: dict | None = None) -> tuple[dict, tuple]:
    """As ``make demo`` pins (with at least two usable CPUs, else nothing): the loop's nodes
    (arm_sim, servo_node: their loop threads, through ``cpu_affinity``) on the last usable CPU,
    dynamics_node on the others; merged over ``extra`` (node -> parameters). Returns (the
    merged extra parameters, the command prefix that puts another process on the others)."""
    cpus = sorted(os.sched_getaffinity(0))
    extra = {n: dict(v) for n, v in (extra or {}).items()}
    if len(cpus) < 2:
        return extra, ()
    loop, rest = cpus[-1:], cpus[:-1]
    for node, where in (('arm_sim', loop), ('servo_node', loop), ('dynamics_node', rest)):
        extra.setdefault(node, {}).setdefault('cpu_affinity', list(where))  # no YAML aliases
    return extra, ('taskset', '-c', ','.join(map(str, rest)))


def start(name: str, cmd: list[str], env: dict, log: Path, prefix=(), stdout_pipe=False) -> Proc:
    """Start ``cmd`` (optionally after ``prefix``, e.g. ``ip netns exec ns``) in its own
    session, with its stderr (and stdout unless piped) in ``log``."""
    log.parent.mkdir(parents=True, exist_ok=True)
    fh = open(log, 'w')  # noqa: SIM115 (kept by Popen)
    p = subprocess.Popen([*prefix, *cmd], env=env, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE if stdout_pipe else fh, stderr=fh,
                         text=True, start_new_session=True)  # fmt: skip
    fh.close()
    return Proc(name, p, log)


def stop_all(procs: list[Proc], timeout: float = 15.0) -> dict[str, int | None]:
    """SIGINT every process that still runs (they exit 0 on it), then wait; SIGKILL of the
    whole session after ``timeout``. Only the processes started here."""
    for p in procs:
        if p.popen.poll() is None:
            try:
                p.popen.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass
    rcs = {}
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(p.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.popen.wait()
        rcs[p.name] = p.popen.returncode
    return rcs


def wait_line(p: Proc, word: str, timeout: float, others=()) -> None:
    """Block until the piped stdout of ``p`` prints ``word``; fail if it or one of ``others``
    exits first, or after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for o in (p, *others):
            if o.popen.poll() is not None:
                raise RuntimeError(f'{o.name} exited with {o.popen.returncode} during start-up '
                                   f'(log: {o.log})')  # fmt: skip
        r, _, _ = select.select([p.popen.stdout], [], [], 0.2)
        if r:
            line = p.popen.stdout.readline()
            if word in line:
                return
    raise TimeoutError(f'{p.name}: no {word!r} within {timeout:g} s')


def params_file(config: Path, rate_hz: float, out: Path, decimation: int = 4,
                extra: dict | None = None) -> Path:  # fmt: skip
    """The shipped parameters with the servo and arm at ``rate_hz``, the arm decimating by
    ``decimation`` and the dynamics node at rate / decimation; ``extra`` {node: {name:
    value}} on top."""
    import yaml

    cfg = yaml.safe_load(config.read_text())
    cfg['arm_sim']['ros__parameters'].update(publish_rate_hz=float(rate_hz),
                                             decimation=int(decimation))  # fmt: skip
    cfg['servo_node']['ros__parameters']['rate_hz'] = float(rate_hz)
    cfg['dynamics_node']['ros__parameters']['rate_hz'] = float(rate_hz) / decimation
    for node, values in (extra or {}).items():
        cfg[node]['ros__parameters'].update(values)
    out.write_text(yaml.safe_dump(cfg))
    return out


def run_layout(layout: str, rate_hz: float, duration_s: float = MOTION_S, *, env: dict,
               config: Path, bin_dir: Path, logs: Path, tag: str, prefix_for=lambda name: (),
               extra_params: dict | None = None, startup_timeout: float = 90.0,
               on_window=None, extra_processes=(), extra_ready=None) -> dict:  # fmt: skip
    """
    One measurement: the ``layout``'s processes (:data:`LAYOUTS`) at ``rate_hz`` (dynamics
    at a quarter), the monitor, the motion, a window of ``duration_s`` from the goal; the
    metrics (:func:`analyse`) plus CPU per process and the exit codes. ``prefix_for(name)``
    gives a process's command prefix (e.g. ``('ip', 'netns', 'exec', 'ns1')``);
    ``on_window(phase)`` is called at the window's 'start' and 'end' (its results are kept in
    ``m['window_hooks']``); ``extra_processes`` [(name, cmd)] are started after the
    layout (e.g. a recorder) and measured alike; ``extra_ready()``, if given, is waited for
    (it returns when they are ready, e.g. a browser showing the page) before the motion.
    """
    logs.mkdir(parents=True, exist_ok=True)
    params = params_file(config, rate_hz, logs / f'{tag}_params.yaml', extra=extra_params)
    out = logs / f'{tag}_monitor.json'
    busy_before = wait_quiet()
    procs: list[Proc] = []
    mon = None
    hooks = {}
    try:
        for name, args in LAYOUTS[layout]:
            cmd = [str(bin_dir / name), *args, '--ros-args', '--params-file', str(params)]
            procs.append(start(name, cmd, env, logs / f'{tag}_{name}.log', prefix_for(name)))
        for name, cmd in extra_processes:
            procs.append(start(name, cmd, env, logs / f'{tag}_{name}.log', prefix_for(name)))
        nodes = [n for name, args in LAYOUTS[layout]
                 for n in (args if name == 'container' else [name]) if not n.startswith('-')]
        mon = start('monitor', [sys.executable, str(HERE), 'monitor', '--out', str(out),
                                '--expect', *nodes], env, logs / f'{tag}_monitor.log',
                    prefix_for('monitor'), stdout_pipe=True)  # fmt: skip
        wait_line(mon, 'READY', startup_timeout, others=procs)
        if extra_ready is not None:
            extra_ready()
        time.sleep(1.5)  # let start-up transients (first terms, discovery) pass
        mon.popen.send_signal(signal.SIGUSR1)
        wait_line(mon, 'SENT', 10.0, others=procs)
        time.sleep(0.5)
        for p in (*procs, mon):
            p.snap()
        b0 = machine_cpu()
        if on_window is not None:
            hooks['start'] = on_window('start')
        t0 = time.time()
        time.sleep(duration_s)
        t1 = time.time()
        if on_window is not None:
            hooks['end'] = on_window('end')
        for p in (*procs, mon):
            p.snap()
        b1 = machine_cpu()
    finally:
        rcs = stop_all([*procs, *([mon] if mon is not None else [])])
    procs.append(mon)
    data = json.loads(out.read_text())
    m = analyse(data, t0, t1, rate_hz)
    m['cpu_pct'] = {p.name: p.cpu_pct() for p in procs}
    extra = {name for name, _ in extra_processes}
    m['cpu_loop_pct'] = sum(v for k, v in m['cpu_pct'].items()
                            if k != 'monitor' and k not in extra and v)  # fmt: skip
    m['machine_busy_pct'] = busy_pct(b0, b1)
    ours = sum(v for v in m['cpu_pct'].values() if v is not None)
    m['others_pct'] = m['machine_busy_pct'] * (os.cpu_count() or 1) - ours
    m['window_hooks'] = hooks
    m['busy_before_pct'] = busy_before
    m['exit_codes'] = rcs
    m.update(layout=layout, rate_hz=rate_hz, window_s=t1 - t0)
    return m


# -- analysis -------------------------------------------------------------------------------
def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else float('nan')


def _values(data: dict, loop: str, t0: float, t1: float) -> list[dict]:
    """The statuses of ``loop`` ('servo_node', ...) received in (t0 + 1, t1 + 0.5]: the
    1 s windows inside [t0, t1], as numbers where they are."""
    out = []
    for r in data['rows']:
        if r['name'].split(':')[0] == loop and t0 + 1.0 < r['recv'] <= t1 + 0.5:
            v = {}
            for k, x in r['values'].items():
                try:
                    v[k] = float(x)
                except ValueError:
                    v[k] = x
            out.append(v)
    return out


def analyse(data: dict, t0: float, t1: float, rate_hz: float) -> dict:
    """The metrics of one window from the loops' own statistics (module docstring)."""
    servo = _values(data, 'servo_node', t0, t1)
    arm = _values(data, 'arm_sim', t0, t1)
    dyn = _values(data, 'dynamics_node', t0, t1)

    def total(rows, key):
        return float(sum(r.get(key, 0.0) for r in rows))

    def worst(rows, key):
        xs = [r[key] for r in rows if isinstance(r.get(key), float) and np.isfinite(r[key])]
        return max(xs) if xs else float('nan')

    def median(rows, key):
        xs = [r[key] for r in rows if isinstance(r.get(key), float) and np.isfinite(r[key])]
        return float(np.median(xs)) if xs else float('nan')

    periods = total(servo, 'periods')
    span = total(servo, 'window_s')
    n = np.array([r.get('periods', 0.0) for r in servo])
    rms = np.array([r.get('tracking_rms_rad', np.nan) for r in servo])
    ok = np.isfinite(rms) & (n > 0)
    tracking = float(np.sqrt(np.sum(rms[ok] ** 2 * n[ok]) / np.sum(n[ok]))) if ok.any() else (
        float('nan'))
    return {
        'windows': len(servo),
        'servo_rate_hz': periods / span if span else float('nan'),
        'servo_periods': periods,
        'servo_missed': total(servo, 'missed'),
        'servo_period_p99_us': median(servo, 'period_p99_us'),
        'servo_period_max_us': worst(servo, 'period_max_us'),
        'servo_exec_p50_us': median(servo, 'exec_p50_us'),
        'servo_exec_p99_us': median(servo, 'exec_p99_us'),
        'terms_age_p50_us': median(servo, 'terms_age_p50_us'),
        'terms_age_p99_us': median(servo, 'terms_age_p99_us'),
        'tracking_rms_rad': tracking,
        'local_evaluations': worst(servo, 'local_evaluations'),
        'commands_hz': total(arm, 'commands_hz') / len(arm) if arm else float('nan'),
        'arm_rate_hz': total(arm, 'periods') / total(arm, 'window_s') if arm else float('nan'),
        'arm_exec_p99_us': median(arm, 'exec_p99_us'),
        'latency_p50_us': median(arm, 'latency_p50_us'),
        'latency_p99_us': median(arm, 'latency_p99_us'),
        'overruns': worst(arm, 'overruns'),
        'dynamics_rate_hz': (total(dyn, 'periods') / total(dyn, 'window_s') if dyn
                             else float('nan')),  # fmt: skip
        'goal_sent': data.get('goal_sent'),
    }


def lockstep_rms(rate_hz: float = 1000.0, duration_s: float = MOTION_S) -> float:
    """The same motion in lockstep (:class:`puma560_control.composition.harness.LockstepLoop`, the
    shipped parameters but lockstep): overall tracking RMS [rad] over ``duration_s`` from
    the goal, what the real-time runs are compared with."""
    from puma560_control.composition.harness import LockstepLoop, tracking_stats

    arm = {'publish_rate_hz': rate_hz}
    with LockstepLoop(arm=arm, servo={'rate_hz': rate_hz},
                      dynamics={'rate_hz': rate_hz / 4}) as loop:  # fmt: skip
        loop.run_until(0.1)
        if loop.send_goal([q for q, _ in MOTION], [t for _, t in MOTION], degrees=True) != (
                'accepted'):
            raise RuntimeError('the motion was rejected in lockstep')
        t_goal = loop.time
        loop.run_until(t_goal + duration_s)
        rec = loop.record()
    keep = rec['t'] >= t_goal
    st = tracking_stats({k: v[keep] for k, v in rec.items()})
    return float(np.sqrt(np.mean(st['rms'] ** 2)))


def sustains(m: dict) -> bool:
    """A rate holds: >= 99 % of it achieved, and the layout's CPU under one core."""
    return m['servo_rate_hz'] >= 0.99 * m['rate_hz'] and m['cpu_loop_pct'] < 100.0


def median_run(runs: list[dict]) -> dict:
    """One run-like dict of the median of every number over ``runs`` (CPU per process too);
    the rest from the first run."""
    out = dict(runs[0])
    for key, v in runs[0].items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            xs = [r[key] for r in runs if isinstance(r.get(key), (int, float))]
            out[key] = float(np.median(xs)) if xs else v
    out['cpu_pct'] = {name: float(np.median([r['cpu_pct'][name] or 0.0 for r in runs]))
                      for name in runs[0]['cpu_pct']}  # fmt: skip
    out['runs'] = len(runs)
    return out


def layout_table(runs: list[dict], labels=None) -> tuple[list[str], list[list[str]]]:
    headers = ['layout', 'CPU %', 'per process %', 'floor %', 'CPU / floor', 'servo Hz',
               'commands Hz', 'missed', 'period p99 us', 'exec p99 us', 'lat p50/p99 us',
               'RMS x', 'dyn Hz', 'others %']  # fmt: skip
    rows = []
    for k, m in enumerate(runs):
        per = '/'.join(f'{v:.0f}' for n, v in m['cpu_pct'].items() if n != 'monitor' and v)
        rows.append([labels[k] if labels else SHORT[m['layout']],
                     f'{m["cpu_loop_pct"]:.0f}', per, f'{m["floor_pct"]:.0f}',
                     f'{m["cpu_loop_pct"] / m["floor_pct"]:.2f}', f'{m["servo_rate_hz"]:.1f}',
                     f'{m["commands_hz"]:.1f}', f'{m["servo_missed"]:.0f}',
                     f'{m["servo_period_p99_us"]:.0f}', f'{m["servo_exec_p99_us"]:.0f}',
                     f'{m["latency_p50_us"]:.0f}/{m["latency_p99_us"]:.0f}',
                     f'{m["rms_ratio"]:.2f}', f'{m["dynamics_rate_hz"]:.1f}',
                     f'{max(0.0, m["others_pct"]):.0f}'])  # fmt: skip
    return headers, rows



if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == 'monitor':
        sys.exit(monitor_main(sys.argv[2:]))
    if len(sys.argv) > 1 and sys.argv[1] == 'floor':
        sys.exit(floor_main(sys.argv[2:]))
    print(__doc__.strip().split('\n\n')[0])
