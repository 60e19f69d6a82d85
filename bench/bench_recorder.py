"""
Does recording disturb the servo loop? The three console scripts in real time with the
shipped config/puma560.yaml, the standard goal (send_goal --deg 45 -30 60 30 45 60 --time 2),
and the servo's rate counted from /servo_node/error over a window, alternately without and
with ``python -m puma560_control.record`` running as a fourth process (ABAB...).

    .venv/bin/python bench/bench_recorder.py [--rounds 2] [--window 8]

Prints per run the servo rate [Hz], and with the recorder its CPU [% of a core] and what it
recorded. Indicative only: the machine is shared and the nodes are being changed.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from puma560_control.ros_domain import isolate  # noqa: E402

BIN = Path(sys.executable).parent
CONFIG = ROOT / 'config' / 'puma560.yaml'
TICK = os.sysconf('SC_CLK_TCK')
EXECUTOR = 'single'
COMPRESSION = 'zstd'


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s] (/proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
                            start_new_session=True)  # fmt: skip


def stop(procs, grace=8.0):
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    return [p.returncode for p in procs]


def sequence_gaps(path: Path) -> dict[str, int]:
    """Per topic, messages missing between the recorded publication sequence numbers."""
    from mcap.reader import make_reader

    seqs: dict[str, list[int]] = {}
    with open(path, 'rb') as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            seqs.setdefault(channel.topic, []).append(message.sequence)
    return {t: int(np.clip(np.diff(s) - 1, 0, None).sum()) for t, s in seqs.items()}


def one_run(with_recorder: bool, window: float, tmp: Path, k: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    log = open(tmp / f'run{k}.log', 'w')  # noqa: SIM115
    procs = []
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('bench_counter', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stamps = []
    node.create_subscription(JointState, '/servo_node/error',
                             lambda m: stamps.append(time.monotonic()),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    out = {'recorder': with_recorder}
    try:
        for name in ('arm_sim', 'dynamics_node', 'servo_node'):
            procs.append(start([str(BIN / name), '--ros-args', '--params-file', str(CONFIG)],
                               log))  # fmt: skip
        rec = None
        if with_recorder:
            rec = start([sys.executable, '-m', 'puma560_control.record', '--out',
                         str(tmp / f'run{k}.mcap'), '--duration', str(window + 20),
                         '--executor', EXECUTOR, '--compression', COMPRESSION], log)
            procs.append(rec)
        deadline = time.monotonic() + 60
        while len(stamps) < 200:
            ex.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, 'the servo loop did not start'
        time.sleep(1.0 if with_recorder else 0.0)  # the recorder subscribes (0.1 s period)
        goal = subprocess.run([str(BIN / 'send_goal'), '--deg', '45', '-30', '60', '30', '45',
                               '60', '--time', '2'], cwd=ROOT, capture_output=True,
                              timeout=60)  # fmt: skip
        out['goal_rc'] = goal.returncode
        n0, t0 = len(stamps), time.monotonic()
        c0 = cpu_seconds(rec.pid) if rec else 0.0
        while time.monotonic() - t0 < window:
            ex.spin_once(timeout_sec=0.05)
        n1, t1 = len(stamps), time.monotonic()
        out['servo_hz'] = (n1 - n0) / (t1 - t0)
        if rec:
            out['recorder_cpu'] = 100 * (cpu_seconds(rec.pid) - c0) / (t1 - t0)
    finally:
        out['exit'] = stop(procs)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        log.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--window', type=float, default=8.0, help='counting window [s]')
    ap.add_argument('--executor', choices=('single', 'events'), default='single',
                    help="the recorder's executor")
    ap.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    args = ap.parse_args()
    global EXECUTOR, COMPRESSION
    EXECUTOR, COMPRESSION = args.executor, args.compression
    isolate(localhost=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results = []
        for k in range(2 * args.rounds):
            r = one_run(bool(k % 2), args.window, tmp, k)
            results.append(r)
            extra = ''
            if r['recorder']:
                from puma560_control.recording import recording_info
                info = recording_info(tmp / f'run{k}.mcap')
                counts = {t: c for t, _, c, _ in info.topics}
                gaps = sequence_gaps(tmp / f'run{k}.mcap')
                extra = (f', recorder CPU {r["recorder_cpu"]:.0f} % of a core, recorded '
                         f'{info.message_count} messages in {info.duration_s:.1f} s '
                         f'(/servo_node/error {counts.get("/servo_node/error", 0)}), '
                         f'sequence gaps {sum(gaps.values())} {gaps}')
            print(f'run {k}: recorder {"on " if r["recorder"] else "off"}: servo '
                  f'{r["servo_hz"]:.1f} Hz{extra}; exit codes {r["exit"]}', flush=True)
        for on in (False, True):
            hz = [r['servo_hz'] for r in results if r['recorder'] == on]
            rates = ', '.join(f'{h:.1f}' for h in hz)
            print(f'recorder {"on " if on else "off"}: servo rate {rates} Hz '
                  f'(mean {sum(hz) / len(hz):.1f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
