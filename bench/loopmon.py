"""
The real-time loop measurement shared by bench_servo_loop (part 2, loopback) and
bench_distributed (part 4, two network namespaces): start the three nodes as processes,
monitor them from a fourth, move the arm, and reduce what the monitor saw to the table's
numbers.

The monitor (``python bench/loopmon.py monitor --out FILE.npz``) is its own process so that
it can run inside a network namespace next to the servo. It subscribes to

- ``joint_states`` and ``/servo_node/error`` (raw, never deserialized: the stamp is read from
  the CDR bytes) and
- ``dynamics_terms`` (its first value is the stamp of the joint state it was computed from),

all reliable with a deep reader history (1000), polled every 5 ms without an executor
(cheap: the timestamps below are taken by the middleware, not by the monitor), and keeps
for every message the header stamp,
the middleware's ``source_timestamp`` (the publisher's write time), ``received_timestamp``
(the time the monitor's DDS reader received it) and the ``publication_sequence_number``
(gaps = messages the *monitor* lost; periods are measured across consecutive sequence
numbers only). It prints ``READY`` once the loop runs (error and terms messages arriving),
and writes the arrays on SIGINT.

What is measured from those (``analyse``), over the window [t0, t1] of wall time:

- servo period: differences of consecutive ``/servo_node/error`` source timestamps (the error
  message is published right after the command, once per servo period);
- latency: receipt of the error message minus its stamp (= the stamp of the joint state it
  was computed from, which arm_sim takes from the clock just before publishing it). With
  ``trigger: timer`` (the shipped configuration) this includes the wait from the joint
  state's arrival to the servo's next tick (0..1 period), as well as the computation and two
  DDS hops (arm -> servo, servo -> monitor); ``servo pub`` is the part up to the servo's write;
- dynamics: rate of ``dynamics_terms`` publications, and the age of the terms at receipt
  (receipt minus stamp);
- CPU per process: utime + stime from /proc/<pid>/stat over the window, in % of one core.

Run without arguments (as ``make bench`` does with every ``bench/*.py``) it prints this
summary's first line and exits 0.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
CLK_TCK = os.sysconf('SC_CLK_TCK')
NODES = ('arm_sim', 'dynamics_node', 'servo_node')

# The motion during the measurement: the standard target and back, twice (time_from_start [s]).
TARGET_DEG = (45.0, -30.0, 60.0, 30.0, 45.0, 60.0)
ZERO_DEG = (0.0,) * 6
MOTION = ((TARGET_DEG, 2.5), (ZERO_DEG, 5.0), (TARGET_DEG, 7.5), (ZERO_DEG, 10.0))


# -- the monitor process --------------------------------------------------------------------
def monitor_main(argv: list[str]) -> int:
    import argparse
    import struct

    ap = argparse.ArgumentParser(prog='loopmon.py monitor')
    ap.add_argument('--out', required=True)
    ap.add_argument('--servo', default='servo_node')
    ap.add_argument('--ready-errors', type=int, default=200)
    ap.add_argument('--poll-s', type=float, default=0.005, help='polling period [s]')
    args = ap.parse_args(argv)

    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))

    import rclpy
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node('loop_monitor')
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)  # fmt: skip
    subs = {
        'js': node.create_subscription(JointState, 'joint_states', _never, qos, raw=True),
        'err': node.create_subscription(JointState, f'/{args.servo}/error', _never, qos,
                                        raw=True),
        'terms': node.create_subscription(Float64MultiArray, 'dynamics_terms', _never, qos),
    }  # fmt: skip
    streams = {k: [] for k in subs}
    header = struct.Struct('<iI')  # after the 4-byte CDR encapsulation: stamp sec, nanosec
    ready = False
    try:
        # No executor: the DDS reader stamps each sample on reception and keeps up to 1000 in
        # its history, so polling every few ms loses nothing and costs ~5 us per message.
        while not stop and rclpy.ok():
            time.sleep(args.poll_s)
            for key, sub in subs.items():
                rows = streams[key]
                while (got := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    msg, info = got
                    if key == 'terms':
                        stamp = round(msg.data[0] * 1e9)
                    else:
                        sec, nsec = header.unpack_from(msg, 4)
                        stamp = sec * 1_000_000_000 + nsec
                    rows.append((stamp, info['source_timestamp'], info['received_timestamp'],
                                 info['publication_sequence_number'] or 0))  # fmt: skip
            if not ready and len(streams['err']) >= args.ready_errors and streams['terms']:
                ready = True
                print('READY', flush=True)
    finally:
        arrays = {k: np.array(v, dtype=np.int64).reshape(-1, 4) for k, v in streams.items()}
        np.savez(args.out, **arrays)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _never(msg) -> None:  # the monitor takes its messages itself (no executor)
    raise AssertionError('not spun')


# -- the timer floor -----------------------------------------------------------------------
def floor_main(argv: list[str]) -> int:
    """The period jitter this machine allows at all, before any of the project's code runs:
    an empty rclpy timer at --rate alone in a process (``single`` / ``events`` executor; no
    DDS traffic), or ``sleep``: a plain Python loop sleeping to absolute 1/rate deadlines
    (no ROS). Prints one JSON line."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog='loopmon.py floor')
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--seconds', type=float, default=3.0)
    ap.add_argument('--executor', choices=('single', 'events', 'sleep'), default='single')
    args = ap.parse_args(argv)
    T = 1.0 / args.rate
    ticks = []
    if args.executor == 'sleep':
        t0 = time.monotonic_ns()
        for k in range(1, int(args.seconds * args.rate)):
            wait = (t0 + round(k * T * 1e9) - time.monotonic_ns()) * 1e-9
            if wait > 0:
                time.sleep(wait)
            ticks.append(time.monotonic_ns())
    else:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.experimental import EventsExecutor

        rclpy.init()
        node = rclpy.create_node('timer_floor')
        node.create_timer(T, lambda: ticks.append(time.monotonic_ns()))
        ex = SingleThreadedExecutor() if args.executor == 'single' else EventsExecutor()
        ex.add_node(node)
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    per = np.diff(ticks[10:]) * 1e-9
    dev = np.abs(per - T)
    print(json.dumps({'rate_hz': args.rate, 'executor': args.executor, 'periods': len(per),
                      'dev_p50_pct': 100 * _pct(dev, 50) / T,
                      'dev_p99_pct': 100 * _pct(dev, 99) / T,
                      'dev_max_pct': 100 * float(dev.max()) / T,
                      'missed': int(np.sum(per > 1.5 * T))}))  # fmt: skip
    return 0


def timer_floor(rate: float, executor: str, env: dict, seconds: float = 3.0, prefix=()) -> dict:
    """Run :func:`floor_main` in a subprocess; its JSON, plus the machine's busy % meanwhile."""
    import json

    b0 = machine_cpu()
    r = subprocess.run([*prefix, sys.executable, str(HERE), 'floor', '--rate', str(rate),
                        '--seconds', str(seconds), '--executor', executor], env=env,
                       capture_output=True, text=True, timeout=seconds + 60)  # fmt: skip
    b1 = machine_cpu()
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out['machine_busy_pct'] = 100.0 * (b1[0] - b0[0]) / max(1, b1[1] - b0[1])
    return out


# -- processes ------------------------------------------------------------------------------
def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process [s], or None if it is gone."""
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


def wait_quiet(max_busy_pct: float = 25.0, max_wait_s: float = 10.0) -> float:
    """Before a measurement: sample the machine's CPU over 1 s windows until it is at most
    ``max_busy_pct`` busy (% of all cores; other users), for at most ``max_wait_s``. Returns
    the last sample [% of all cores]."""
    deadline = time.monotonic() + max_wait_s
    while True:
        b0 = machine_cpu()
        time.sleep(1.0)
        b1 = machine_cpu()
        busy = 100.0 * (b1[0] - b0[0]) / max(1, b1[1] - b0[1])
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


def start(name: str, cmd: list[str], env: dict, log: Path, prefix=(), stdout_pipe=False) -> Proc:
    """Start ``cmd`` (optionally after ``prefix``, e.g. ``ip netns exec ns``) with its
    stderr (and stdout unless piped) in ``log``."""
    log.parent.mkdir(parents=True, exist_ok=True)
    fh = open(log, 'w')  # noqa: SIM115 (closed by the child's exit; kept by Popen)
    p = subprocess.Popen([*prefix, *cmd], env=env, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE if stdout_pipe else fh, stderr=fh,
                         text=True, start_new_session=True)  # fmt: skip
    fh.close()
    return Proc(name, p, log)


def stop_all(procs: list[Proc], timeout: float = 15.0) -> dict[str, int | None]:
    """SIGINT every process that still runs (they exit 0 on it), then wait; SIGKILL after
    ``timeout``. Only the processes started here, by pid."""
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
            p.popen.kill()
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


def node_cmd(name: str, config: Path, bin_dir: Path, params: dict,
             executor: str = 'single') -> list[str]:  # fmt: skip
    """The node's console script (EventsExecutor, as shipped), or with ``executor='single'``
    the same node spun by a SingleThreadedExecutor (bench/single_runner.py, a what-if)."""
    if executor == 'single':
        cmd = [sys.executable, str(HERE.parent / 'single_runner.py'), name]
    else:
        cmd = [str(bin_dir / name)]
    cmd += ['--ros-args', '--params-file', str(config)]
    for k, v in params.items():
        cmd += ['-p', f'{k}:={v}']
    return cmd


def goal_cmd(bin_dir: Path) -> list[str]:
    cmd = [str(bin_dir / 'send_goal')]
    for q, t in MOTION:
        cmd += ['--deg', *(f'{x:g}' for x in q), '--time', f'{t:g}']
    return cmd


def run_loop(rate_hz: float, duration_s: float, *, env: dict, config: Path, bin_dir: Path,
             logs: Path, tag: str, prefix_for=lambda name: (), dyn_divider: int = 4,
             executor: str = 'single', startup_timeout: float = 90.0,
             on_window=None) -> dict:  # fmt: skip
    """
    One measurement: the three nodes at ``rate_hz`` (dynamics at rate / ``dyn_divider``), the
    monitor, a motion from send_goal, a window of ``duration_s``; returns the metrics
    (:func:`analyse`) plus CPU per process and the nodes' exit codes. ``prefix_for(name)``
    gives the command prefix of a process ('arm_sim', 'dynamics_node', 'servo_node',
    'monitor', 'send_goal'), e.g. ``('ip', 'netns', 'exec', 'ns1')``. ``on_window(phase)``,
    if given, is called at the window's 'start' and 'end'; what it returns is kept in
    ``m['window_hooks']``.
    """
    params = {
        'arm_sim': {'publish_rate_hz': float(rate_hz)},
        'dynamics_node': {'rate_hz': float(rate_hz) / dyn_divider},
        'servo_node': {'rate_hz': float(rate_hz)},
    }
    npz = logs / f'{tag}_monitor.npz'
    busy_before = wait_quiet()
    procs: list[Proc] = []
    hooks = {}
    try:
        for name in NODES:
            cmd = node_cmd(name, config, bin_dir, params[name], executor)
            procs.append(start(name, cmd, env,
                               logs / f'{tag}_{name}.log', prefix_for(name)))  # fmt: skip
        mon = start(
            'monitor',
            [sys.executable, str(HERE), 'monitor', '--out', str(npz)],
            env,
            logs / f'{tag}_monitor.log',
            prefix_for('monitor'),
            stdout_pipe=True,
        )
        procs.append(mon)
        wait_line(mon, 'READY', startup_timeout, others=procs[:3])
        time.sleep(1.0)  # let start-up transients (first terms, discovery) pass
        goal = subprocess.run([*prefix_for('send_goal'), *goal_cmd(bin_dir)], env=env,
                              capture_output=True, text=True, timeout=60)  # fmt: skip
        if goal.returncode != 0:
            raise RuntimeError(f'send_goal failed: {goal.stdout}{goal.stderr}')
        busy0 = machine_cpu()
        for p in procs:
            p.snap()
        if on_window is not None:
            hooks['start'] = on_window('start')
        t0 = time.time_ns()
        time.sleep(duration_s)
        t1 = time.time_ns()
        if on_window is not None:
            hooks['end'] = on_window('end')
        for p in procs:
            p.snap()
        busy1 = machine_cpu()
    finally:
        rcs = stop_all(procs)
    data = dict(np.load(npz))
    m = analyse(data, t0, t1, rate_hz, rate_hz / dyn_divider)
    m['cpu_pct'] = {}
    for p in procs:
        (w0, c0), (w1, c1) = p.cpu[0], p.cpu[-1]
        m['cpu_pct'][p.name] = None if c0 is None or c1 is None else 100 * (c1 - c0) / (w1 - w0)
    db, dt = busy1[0] - busy0[0], busy1[1] - busy0[1]
    m['machine_busy_pct'] = 100.0 * db / dt if dt else None  # of all cores
    # Everything else on the machine (other users, the kernel), in % of one core.
    ours = sum(v for v in m['cpu_pct'].values() if v is not None)
    m['others_pct'] = m['machine_busy_pct'] * (os.cpu_count() or 1) - ours
    m['window_hooks'] = hooks
    m['busy_before_pct'] = busy_before  # the machine just before the nodes started
    m['exit_codes'] = rcs
    m['servo_log'] = servo_log_summary(logs / f'{tag}_servo_node.log')
    m['rate_hz'] = rate_hz
    m['dynamics_hz_nominal'] = rate_hz / dyn_divider
    m['executor'] = executor
    return m


def servo_log_summary(path: Path) -> dict:
    """From the servo's log: stale-terms warnings, and its last status line."""
    text = path.read_text(errors='replace') if path.exists() else ''
    status = [ln for ln in text.splitlines() if 'local evaluations' in ln]
    local = None
    if status:
        try:
            local = int(status[-1].split('local evaluations')[1].split(',')[0])
        except (IndexError, ValueError):
            pass
    return {'stale_warnings': text.count('dynamics_terms stale'),
            'local_evaluations_last_status': local,
            'tracebacks': text.count('Traceback')}  # fmt: skip


# -- analysis -------------------------------------------------------------------------------
def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else float('nan')


def _window(a: np.ndarray, t0: int, t1: int, col: int = 1) -> np.ndarray:
    return a[(a[:, col] >= t0) & (a[:, col] <= t1)]


def _periods(a: np.ndarray) -> tuple[np.ndarray, int]:
    """Periods [s] between consecutive publications (source timestamps, consecutive sequence
    numbers only), and the number of messages the monitor lost."""
    if len(a) < 2:
        return np.empty(0), 0
    seq = a[:, 3]
    ds = np.diff(a[:, 1]) * 1e-9
    if np.all(seq == 0):  # no sequence numbers from this middleware
        return ds, 0
    dseq = np.diff(seq)
    return ds[dseq == 1], int(np.sum(np.maximum(dseq - 1, 0)))


def _rate(a: np.ndarray) -> float:
    """Publications per second over the window (sequence numbers, or counts)."""
    if len(a) < 2:
        return float('nan')
    n = (a[-1, 3] - a[0, 3]) if a[-1, 3] else len(a) - 1
    return float(n / ((a[-1, 1] - a[0, 1]) * 1e-9))


def analyse(data: dict, t0: int, t1: int, rate_hz: float, dyn_hz: float) -> dict:
    """The metrics of one window (module docstring); times in s unless the key says."""
    T = 1.0 / rate_hz
    err, js, terms = (_window(data[k], t0, t1) for k in ('err', 'js', 'terms'))
    per, lost_err = _periods(err)
    dev = np.abs(per - T)
    lat = (err[:, 2] - err[:, 0]) * 1e-9
    pub = (err[:, 1] - err[:, 0]) * 1e-9
    same_state = float(np.mean(np.diff(err[:, 0]) == 0)) if len(err) > 1 else float('nan')
    js_per, lost_js = _periods(js)
    t_per, lost_terms = _periods(terms)
    age = (terms[:, 2] - terms[:, 0]) * 1e-9
    return {
        'window_s': (t1 - t0) * 1e-9,
        'servo_messages': int(len(err)),
        'servo_rate_hz': _rate(err),
        'period_dev_p50_s': _pct(dev, 50), 'period_dev_p99_s': _pct(dev, 99),
        'period_dev_max_s': float(dev.max()) if len(dev) else float('nan'),
        'missed_deadlines': int(np.sum(per > 1.5 * T)),
        'periods_measured': int(len(per)),
        'latency_p50_s': _pct(lat, 50), 'latency_p99_s': _pct(lat, 99),
        'latency_max_s': float(lat.max()) if len(lat) else float('nan'),
        'servo_pub_p50_s': _pct(pub, 50), 'servo_pub_p99_s': _pct(pub, 99),
        'same_state_fraction': same_state,
        'arm_rate_hz': _rate(js),
        'arm_period_dev_p99_s': _pct(np.abs(js_per - T), 99),
        'dynamics_rate_hz': _rate(terms),
        'dynamics_period_dev_p99_s': _pct(np.abs(t_per - 1.0 / dyn_hz), 99),
        'terms_age_p50_s': _pct(age, 50), 'terms_age_p99_s': _pct(age, 99),
        'terms_age_max_s': float(age.max()) if len(age) else float('nan'),
        'monitor_lost': {'err': lost_err, 'js': lost_js, 'terms': lost_terms},
        'periods_s': per.tolist(),
        'latency_s': lat.tolist(),
    }  # fmt: skip


def pct_of(x: float, T: float) -> str:
    return f'{100 * x / T:.1f}'


def loop_table(results: list[dict]) -> tuple[list[str], list[list[str]]]:
    """Rows of the loop table (one per measured rate)."""
    headers = ['servo Hz', 'achieved Hz', 'dev p50 %', 'dev p99 %', 'dev max %', 'missed',
               'lat p50 us', 'lat p99 us', 'dyn Hz', 'terms age p50/p99 ms',
               'CPU arm/dyn/servo/mon %', 'servo CPU us/period', 'others %', 'busy %',
               'busy before %', 'p99<10%']  # fmt: skip
    rows = []
    for m in results:
        T = 1.0 / m['rate_hz']
        missed = 100 * m['missed_deadlines'] / max(1, m['periods_measured'])
        c = m['cpu_pct']
        cpu = '/'.join('-' if c.get(n) is None else f'{c[n]:.0f}'
                       for n in ('arm_sim', 'dynamics_node', 'servo_node', 'monitor'))  # fmt: skip
        servo_us = ('-' if c.get('servo_node') is None
                    else f'{1e4 * c["servo_node"] / m["servo_rate_hz"]:.0f}')  # fmt: skip
        rows.append([
            f'{m["rate_hz"]:g}', f'{m["servo_rate_hz"]:.1f}',
            pct_of(m['period_dev_p50_s'], T), pct_of(m['period_dev_p99_s'], T),
            pct_of(m['period_dev_max_s'], T),
            f'{m["missed_deadlines"]} ({missed:.2f}%)',
            f'{m["latency_p50_s"] * 1e6:.0f}', f'{m["latency_p99_s"] * 1e6:.0f}',
            f'{m["dynamics_rate_hz"]:.1f}',
            f'{m["terms_age_p50_s"] * 1e3:.2f}/{m["terms_age_p99_s"] * 1e3:.2f}',
            cpu, servo_us, f'{max(0.0, m["others_pct"]):.0f}', f'{m["machine_busy_pct"]:.0f}',
            f'{m.get("busy_before_pct", float("nan")):.0f}',
            'yes' if m['period_dev_p99_s'] < 0.1 * T else 'no',
        ])  # fmt: skip
    return headers, rows


def sustains(m: dict) -> bool:
    """The rate counts as sustained: p99 period deviation under 10 % of the period and the
    achieved rate within 1 % of nominal."""
    T = 1.0 / m['rate_hz']
    return m['period_dev_p99_s'] < 0.1 * T and m['servo_rate_hz'] > 0.99 * m['rate_hz']


def plot_histograms(results: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    n = len(results)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for ax, m in zip(axes.flat, results, strict=False):
        T = 1.0 / m['rate_hz']
        per = np.asarray(m['periods_s']) / T
        bins = np.linspace(0, 3.0, 121)
        ax.hist(np.clip(per, 0, 3.0), bins=bins, color='tab:blue')
        for x, ls in ((1.0, '-'), (0.9, ':'), (1.1, ':'), (1.5, '--')):
            ax.axvline(x, color='k' if x != 1.5 else 'tab:red', ls=ls, lw=0.8)
        ax.set_yscale('log')
        head = m.get('label') or f'{m["rate_hz"]:g} Hz'
        ax.set_title(f'{head}\np99 dev {100 * m["period_dev_p99_s"] / T:.0f} %, missed '
                     f'{m["missed_deadlines"]}, achieved {m["servo_rate_hz"]:.0f} Hz',
                     fontsize=9)  # fmt: skip
        ax.set_xlabel('servo period / nominal (clipped at 3)')
        ax.set_ylabel('periods')
    for ax in list(axes.flat)[n:]:
        ax.axis('off')
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == 'monitor':
        sys.exit(monitor_main(sys.argv[2:]))
    if len(sys.argv) > 1 and sys.argv[1] == 'floor':
        sys.exit(floor_main(sys.argv[2:]))
    print(__doc__.strip().split('\n\n')[0])
