"""
``python -m puma560_control.demo``: the closed loop as users run it, recorded and drawn.

    python -m puma560_control.demo                      # computed torque, writes demo.png
    python -m puma560_control.demo --mode pd --out pd.png
    python -m puma560_control.demo --mode all           # the three laws, one after the other
    python -m puma560_control.demo --quick              # a small, short move (the test)

For each control mode it starts ``arm_sim``, ``dynamics_node`` and ``servo_node`` as
separate processes (the console scripts of this venv, the shipped ``config/puma560.yaml``,
real time) on a fresh ROS domain restricted to loopback, waits until ``joint_states``,
``dynamics_terms`` and the servo's ``~/error`` flow and the servo subscribes to
``joint_trajectory``, then moves the arm with ``send_goal --wait``: the standard large move
0 -> (45, -30, 60, 30, 45, 60) deg in 2 s and its return to 0 in 2 s. An in-process recorder
(its own rclpy Context, an executor spun in a thread) keeps every ``joint_states``,
``/servo_node/reference``, ``/servo_node/error`` and ``dynamics_terms`` message it receives,
with its receive time. The nodes are then stopped with SIGINT (SIGKILL after a grace
period), also on Ctrl-C, SIGTERM or a failure.

Printed per joint, over each move and the second after it (the same windows whatever the
mode, however long the arm took to settle): max and RMS tracking error e = q_ref - q [deg],
peak |commanded torque| as a fraction of Table 7's maximum, and the number of servo periods
whose D/A code is at -2048 or 2047 (saturated). Then, over the whole run from the first
goal: the achieved servo rate (``~/error`` messages per second as received, with the p50
and p99 of their period), the dynamics update rate (``dynamics_terms`` per second), the
plant's ``joint_states`` rate, the CPU share of each process, and the warnings the nodes
logged. The figure shows, per joint, reference vs actual position, tracking error and
commanded torque (3 x 6 panels). ``--mode all`` adds a table and a figure comparing the
tracking error of the three modes.

Times: message stamps are the joint state's ROS time (wall clock in real time), receive
times are the recorder's wall clock, so both share one time base.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from puma560_dynamics.parameters import MAX_TORQUE

from .control_law import MODES
from .dac import DAC
from .ros_domain import pick_domain

__all__ = [
    'main',
    'pick_domain',
    'move_starts',
    'accepted_goals',
    'summarize',
    'format_table',
    'Move',
    'STANDARD',
    'QUICK',
]

NODES = ('arm_sim', 'dynamics_node', 'servo_node')
JOINTS = [f'joint_{i}' for i in range(1, 7)]
BIN = Path(sys.executable).parent  # this venv's console scripts
SETTLE_TOLERANCE_DEG = 0.5  # send_goal --wait: every |e| below this ...
SETTLE_SPEED_DEG = 1.0  # ... and every |qd| below this [deg/s]
HOLD_AFTER_S = 0.5  # recorded after the last goal settled [s]
SETTLE_WINDOW_S = 1.0  # statistics: each move's duration and this long after it [s]
STARTUP_TIMEOUT_S = 45.0
STOP_GRACE_S = 8.0  # SIGINT -> SIGKILL


@dataclass(frozen=True)
class Move:
    """One goal: reach ``target_deg`` (6,) [deg] ``duration`` [s] after it is received."""

    target_deg: tuple[float, ...]
    duration: float


# The standard motion of the control issue (harness.STANDARD_SCHEDULE) and a small one.
STANDARD = (Move((45.0, -30.0, 60.0, 30.0, 45.0, 60.0), 2.0), Move((0.0,) * 6, 2.0))
QUICK = (Move((10.0, -5.0, 10.0, 5.0, 10.0, 10.0), 1.0), Move((0.0,) * 6, 1.0))


class DemoError(RuntimeError):
    """The demo could not run (a node died, did not come up, ...); the message says why."""


def _config_file() -> Path:
    here = Path(__file__).resolve().parents[1] / 'config' / 'puma560.yaml'
    if here.exists():  # a source checkout (editable install)
        return here
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('puma560_control')) / 'config' / 'puma560.yaml'


# -- progress --------------------------------------------------------------------------------
class Progress:
    """One line per phase on stderr: ``begin`` opens it, ``done`` closes it with the time."""

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self._open = False
        self._t = 0.0

    def begin(self, msg: str) -> None:
        self.close_line()
        print(f'[demo {self.label}] {msg} ...', end='', file=self.stream, flush=True)
        self._open = True
        self._t = time.monotonic()

    def done(self, msg: str = 'done') -> None:
        dt = time.monotonic() - self._t
        print(f' {msg} ({dt:.1f} s)', file=self.stream, flush=True)
        self._open = False

    def note(self, msg: str) -> None:
        self.close_line()
        print(f'[demo {self.label}] {msg}', file=self.stream, flush=True)

    def close_line(self) -> None:
        if self._open:
            print(file=self.stream, flush=True)
            self._open = False


# -- processes -------------------------------------------------------------------------------
# Run in the child before it becomes the console script (same pid, exec): if the demo dies
# without cleaning up (SIGKILL, e.g. a test's timeout), the kernel sends the child SIGTERM,
# on which the nodes exit cleanly. Done here rather than in a preexec_fn, which is unsafe
# once the recorder's thread runs; the getppid check closes the race with an early death.
_EXEC_WITH_PDEATHSIG = """
import ctypes, os, signal, sys
ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
if os.getppid() != int(sys.argv[1]):
    sys.exit(1)
os.execv(sys.argv[2], sys.argv[2:])
"""


class Processes:
    """The child processes of one run, each logging to its own file in ``log_dir``."""

    def __init__(self, env: dict[str, str], log_dir: Path):
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self._files = []

    def start(self, name: str, args: list[str], log_name: str | None = None):
        exe = BIN / name
        if not exe.exists():
            raise DemoError(f'{exe} is missing: is the package installed in this venv?')
        log = open(self.log_dir / f'{log_name or name}.log', 'w')
        self._files.append(log)
        cmd = [str(exe), *args]
        if sys.platform.startswith('linux'):
            cmd = [sys.executable, '-S', '-c', _EXEC_WITH_PDEATHSIG, str(os.getpid()), *cmd]
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, env=self.env)  # fmt: skip
        self.procs[log_name or name] = p
        return p

    def check_alive(self, names=NODES) -> None:
        for name in names:
            p = self.procs.get(name)
            if p is not None and p.poll() is not None:
                raise DemoError(f'{name} exited with status {p.returncode}\n{self.tail(name)}')

    def log(self, name: str) -> str:
        try:
            return (self.log_dir / f'{name}.log').read_text(errors='replace')
        except OSError:
            return ''

    def tail(self, name: str, lines: int = 15) -> str:
        text = self.log(name).splitlines()[-lines:]
        return '\n'.join(f'  {name}| {line}' for line in text)

    def cpu_seconds(self, name: str) -> float | None:
        """User + system CPU time [s] of a live child (Linux /proc), else None."""
        p = self.procs.get(name)
        try:
            fields = Path(f'/proc/{p.pid}/stat').read_text().rsplit(')', 1)[1].split()
        except (AttributeError, OSError, IndexError):
            return None
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')

    def stop(self, grace: float = STOP_GRACE_S) -> dict[str, int]:
        """SIGINT to every live child, wait up to ``grace`` s, then SIGKILL; exit codes."""
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace
        codes = {}
        for name, p in self.procs.items():
            try:
                codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                codes[name] = -signal.SIGKILL
        for f in self._files:
            f.close()
        self._files.clear()
        return codes


# -- recorder --------------------------------------------------------------------------------
class _Rows:
    """A growing (N, width) float64 table. Rows of numbers, not Python objects: thousands of
    kept messages would make each full garbage collection stall the recorder for ~0.5 s."""

    def __init__(self, width: int):
        self._data = np.empty((8192, width))
        self.n = 0

    def __len__(self) -> int:
        return self.n

    def row(self) -> np.ndarray:
        """The next row, to be filled in place."""
        if self.n == len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self.n += 1
        return self._data[self.n - 1]

    def array(self) -> np.ndarray:
        return self._data[: self.n].copy()


class Recorder:
    """
    An rclpy node in its own Context, spun by an EventsExecutor in a thread (spin_once in a
    loop: its spin() does not return on shutdown), that keeps every message of the demo's
    topics with its receive time [s, wall clock, as the stamps].
    """

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        # JointState rows: recv, stamp, position (6), velocity (6), effort (6)
        self.state, self.ref, self.err = _Rows(20), _Rows(20), _Rows(20)
        self.terms = _Rows(2)  # recv, stamp
        self.names: dict[str, list[str]] = {}
        self.node = None
        self.executor = None
        self._thread = None
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self.cpu_seconds = 0.0  # of the spin thread, set when it ends
        try:
            self.node = Node('demo_recorder', context=self.context)
            # Reliable like the publishers (arm_sim.STATE_QOS), but a deep reader queue: the
            # writers keep only their newest sample, the recorder wants every one it can get
            # while its thread waits for the GIL.
            qos = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
            sub = self.node.create_subscription
            sub(JointState, 'joint_states', self._keep('state'), qos)
            sub(JointState, '/servo_node/reference', self._keep('ref'), qos)
            sub(JointState, '/servo_node/error', self._keep('err'), qos)
            sub(Float64MultiArray, 'dynamics_terms', self._on_terms, qos)
            self.executor = EventsExecutor(context=self.context)
            self.executor.add_node(self.node)
            self._thread = threading.Thread(target=self._spin, name='demo_recorder')
            self._thread.start()
        except BaseException:
            self.close()
            raise

    def _keep(self, key: str):
        rows = getattr(self, key)

        def callback(msg) -> None:
            r = rows.row()
            r[0] = time.time()
            r[1] = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            for k, values in enumerate((msg.position, msg.velocity, msg.effort)):
                if len(values) == 6:
                    r[2 + 6 * k : 8 + 6 * k] = values
                else:
                    r[2 + 6 * k : 8 + 6 * k] = np.nan
            if key not in self.names:
                self.names[key] = list(msg.name)

        return callback

    def _on_terms(self, msg) -> None:
        # the stamp block is first (terms_msg.BLOCKS); validation is the servo's job
        r = self.terms.row()
        r[0] = time.time()
        r[1] = msg.data[0] if len(msg.data) else np.nan

    def _spin(self) -> None:
        try:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.05)
        except BaseException as exc:  # reported by the main thread
            self.error = exc
        finally:
            self.cpu_seconds = time.thread_time()

    def check(self) -> None:
        if self.error is not None:
            raise DemoError(f'the recorder failed: {self.error!r}')

    def servo_subscribed(self) -> bool:
        infos = self.node.get_subscriptions_info_by_topic('/joint_trajectory')
        return any(i.node_name == 'servo_node' for i in infos)

    def close(self) -> None:
        """Stop and join the spin thread, then tear the node and the Context down."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self.executor is not None:
            self.executor.shutdown()
            self.executor = None
        if self.node is not None:
            self.node.destroy_node()
            self.node = None
        self._rclpy.try_shutdown(context=self.context)

    def arrays(self) -> dict[str, dict[str, np.ndarray]]:
        """Per stream: recv, stamp (N,) [s]; position, velocity, effort (N, 6) in JOINTS
        order (joint_states, reference, error); for ``terms`` recv and stamp only."""
        out = {}
        for key in ('state', 'ref', 'err'):
            a = getattr(self, key).array()
            names = self.names.get(key, JOINTS)
            order = np.array([names.index(n) for n in JOINTS] if set(JOINTS) <= set(names)
                             else range(6))  # fmt: skip
            out[key] = {'recv': a[:, 0], 'stamp': a[:, 1],
                        **{k: a[:, 2 + 6 * i:8 + 6 * i][:, order]
                           for i, k in enumerate(('position', 'velocity', 'effort'))}}  # fmt: skip
        t = self.terms.array()
        out['terms'] = {'recv': t[:, 0], 'stamp': t[:, 1]}
        return out


# -- statistics (pure numpy) -----------------------------------------------------------------
def _rate(recv: np.ndarray) -> tuple[float, np.ndarray]:
    """Messages per second over recv (N,) [s], and the periods (N-1,) [s]."""
    if recv.size < 2:
        return 0.0, np.empty(0)
    dt = np.diff(recv)
    return (recv.size - 1) / (recv[-1] - recv[0]), dt


def move_starts(rec: dict, sent: list[float]) -> list[float]:
    """
    Stamp [s] at which each goal started: for each send time in ``sent`` [s], the last
    reference sample at rest before the first moving one at or after it (a goal's reference
    starts from rest here); the send time itself if the reference never starts moving.
    """
    ref = rec['ref']
    moving = np.any(ref['velocity'] != 0.0, axis=1)
    onsets = np.flatnonzero(moving[1:] & ~moving[:-1]) + 1
    starts = []
    for t in sent:
        k = onsets[ref['stamp'][onsets] >= t]
        starts.append(float(ref['stamp'][k[0] - 1]) if k.size else float(t))
    return starts


def accepted_goals(servo_log: str) -> list[float]:
    """Wall times [s] of the servo's 'goal accepted' log lines."""
    pattern = r'^\[INFO\] \[([\d.]+)\] \[servo_node\]: goal accepted'
    return [float(m.group(1)) for m in re.finditer(pattern, servo_log, re.M)]


def summarize(rec: dict, windows, t_end: float, max_torque=MAX_TORQUE) -> dict:
    """
    Statistics of a recording (:meth:`Recorder.arrays`). Over the servo ``~/error`` messages
    stamped in the union of ``windows`` [(t0, t1), ...] [s] (one per move: comparable across
    modes however long each took to settle), per joint (6,): ``e_max``, ``e_rms`` [deg],
    ``peak`` |command| / max_torque, ``saturated`` (periods at D/A code -2048 or 2047).
    From the first window's start to ``t_end`` [s]: rates [Hz] and periods [ms] of
    ``~/error`` (``servo_*``, receive times), ``joint_states`` (``state_*``, its stamps: the
    plant's publish times) and ``dynamics_terms`` (``dyn_hz``, receive times);
    ``latency_ms``: p50 of an error message's receive time minus its joint state's stamp.
    """
    err = rec['err']
    sel = np.zeros(err['stamp'].shape, dtype=bool)
    for t0, t1 in windows:
        sel |= (err['stamp'] >= t0) & (err['stamp'] <= t1)
    if sel.sum() < 2:
        raise DemoError("no servo error messages in the moves' windows")
    e = np.rad2deg(err['position'][sel])
    cmd = err['effort'][sel]
    max_torque = np.asarray(max_torque, dtype=float)
    codes = np.rint(cmd / DAC(max_torque).lsb)
    t_begin = min(t0 for t0, _ in windows)
    s = {
        'e_max': np.abs(e).max(axis=0),
        'e_rms': np.sqrt(np.mean(e**2, axis=0)),
        'peak': np.abs(cmd).max(axis=0) / max_torque,
        'saturated': ((codes <= -2048) | (codes >= 2047)).sum(axis=0),
        'moves_s': float(sum(t1 - t0 for t0, t1 in windows)),
        'duration': t_end - t_begin,
    }
    run = (err['recv'] >= t_begin) & (err['recv'] <= t_end)
    if run.sum() < 2:
        raise DemoError('no servo error messages received during the run')
    hz, dt = _rate(err['recv'][run])
    s.update(
        servo_hz=hz,
        servo_n=int(run.sum()),
        servo_p50_ms=1e3 * np.percentile(dt, 50),
        servo_p99_ms=1e3 * np.percentile(dt, 99),
        servo_max_ms=1e3 * dt.max(),
        servo_new_states=int(np.unique(err['stamp'][run]).size),
        latency_ms=1e3 * np.percentile(err['recv'][run] - err['stamp'][run], 50),
    )
    st = rec['state']
    # the plant's own clock: stamps are its publish times
    hz, dt = _rate(st['stamp'][(st['stamp'] >= t_begin) & (st['stamp'] <= t_end)])
    s.update(state_hz=hz, state_p99_ms=1e3 * np.percentile(dt, 99) if dt.size else np.nan,
             state_max_ms=1e3 * dt.max() if dt.size else np.nan)  # fmt: skip
    tr = rec['terms']
    s['dyn_hz'], _ = _rate(tr['recv'][(tr['recv'] >= t_begin) & (tr['recv'] <= t_end)])
    return s


def format_table(mode: str, s: dict, title: str = '') -> str:
    """The per-joint table and the rate lines, as printed."""
    lines = [f'{mode}: {title}' if title else mode,
             f'  (per joint over each move and the {SETTLE_WINDOW_S:g} s after it, '
             f'{s["moves_s"]:.1f} s in all; rates over the whole run)',
             f'{"joint":<8} {"max|e| [deg]":>12} {"RMS e [deg]":>12} {"peak|tau|/max":>14} '
             f'{"D/A sat":>8}']  # fmt: skip
    for j, name in enumerate(JOINTS):
        lines.append(f'{name:<8} {s["e_max"][j]:12.4f} {s["e_rms"][j]:12.4f} '
                     f'{s["peak"][j]:14.3f} {int(s["saturated"][j]):8d}')  # fmt: skip
    lines.append(f'servo rate     {s["servo_hz"]:7.1f} Hz  (~/error: {s["servo_n"]} messages in '
                 f'{s["duration"]:.2f} s, {s["servo_new_states"]} distinct joint states; period '
                 f'p50 {s["servo_p50_ms"]:.2f} ms, p99 {s["servo_p99_ms"]:.2f} ms, max '
                 f'{s["servo_max_ms"]:.1f} ms)')  # fmt: skip
    lines.append(f'dynamics rate  {s["dyn_hz"]:7.1f} Hz  (dynamics_terms)')
    lines.append(f'arm_sim rate   {s["state_hz"]:7.1f} Hz  (joint_states stamps; period p99 '
                 f'{s["state_p99_ms"]:.2f} ms, max {s["state_max_ms"]:.1f} ms; joint state -> '
                 f'~/error received, p50 {s["latency_ms"]:.2f} ms)')  # fmt: skip
    return '\n'.join(lines)


_NUMBER = re.compile(r'[-+]?\d+(\.\d+)?')
_LOG_LINE = re.compile(r'^\[(WARN|ERROR|FATAL)\] \[[\d.]+\] \[[^\]]+\]: (.*)$')


def log_warnings(text: str) -> Counter:
    """WARN/ERROR lines of a node's log, grouped with their numbers replaced by '#'."""
    c = Counter()
    for line in text.splitlines():
        m = _LOG_LINE.match(line.strip())
        if m:
            c[f'{m.group(1)} {_NUMBER.sub("#", m.group(2))}'] += 1
        elif line.startswith('Traceback'):
            c['Traceback'] += 1
    return c


# -- figures ---------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def plot_run(rec: dict, s: dict, mode: str, starts, t_end: float, path: Path,
             title: str = '') -> None:  # fmt: skip
    """Reference vs actual position, tracking error and commanded torque per joint (3 x 6),
    against time since the first goal started; dotted lines mark the goals' starts."""
    plt = _pyplot()
    ref, err, st = rec['ref'], rec['err'], rec['state']
    t0 = starts[0]

    def window(d):
        k = (d['stamp'] >= t0 - 0.3) & (d['stamp'] <= t_end)
        return d['stamp'][k] - t0, k

    tr, kr = window(ref)
    te, ke = window(err)
    ts, ks = window(st)
    fig, axes = plt.subplots(3, 6, figsize=(22, 9.5), sharex=True, layout='constrained')
    for j in range(6):
        ax = axes[0, j]
        ax.plot(tr, np.rad2deg(ref['position'][kr, j]), 'k--', lw=1.2, label='reference')
        ax.plot(ts, np.rad2deg(st['position'][ks, j]), 'C0', lw=1.0, label='actual')
        ax.set_title(f'joint {j + 1}')
        ax = axes[1, j]
        ax.plot(te, np.rad2deg(err['position'][ke, j]), 'C3', lw=0.8)
        ax.axhline(0.0, color='0.6', lw=0.5)
        ax.set_title(f'max {s["e_max"][j]:.3f}, RMS {s["e_rms"][j]:.3f} deg', fontsize=9)
        ax = axes[2, j]
        ax.plot(te, err['effort'][ke, j], 'C2', lw=0.8)
        ax.set_title(f'peak {100 * s["peak"][j]:.0f}% of {MAX_TORQUE[j]:g} N m, '
                     f'{int(s["saturated"][j])} saturated', fontsize=9)  # fmt: skip
        ax.set_xlabel('time since the first goal [s]')
        for row in range(3):
            for t in starts:
                axes[row, j].axvline(t - t0, color='0.7', lw=0.6, ls=':')
    axes[0, 0].set_ylabel('position [deg]')
    axes[1, 0].set_ylabel('tracking error q_ref - q [deg]')
    axes[2, 0].set_ylabel('commanded torque [N m]')
    axes[0, 0].legend(loc='best', fontsize=8)
    fig.suptitle(f'PUMA 560, mode {mode}: {title}\nthree processes in real time: servo '
                 f'{s["servo_hz"]:.0f} Hz, dynamics {s["dyn_hz"]:.0f} Hz, arm_sim '
                 f'{s["state_hz"]:.0f} Hz achieved')  # fmt: skip
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_comparison(runs: dict, moves, path: Path, title: str = '') -> None:
    """Tracking error per joint (columns) and move (rows) against time since the move's
    start, one line per mode."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(moves), 6, figsize=(22, 3.6 * len(moves)), squeeze=False,
                             layout='constrained')  # fmt: skip
    for mode, r in runs.items():
        err = r['rec']['err']
        for i, (start, move) in enumerate(zip(r['starts'], moves, strict=True)):
            span = move.duration + SETTLE_WINDOW_S + 1.0
            k = (err['stamp'] >= start - 0.2) & (err['stamp'] <= start + span)
            t, e = err['stamp'][k] - start, np.rad2deg(err['position'][k])
            for j in range(6):
                label = f'{mode} (RMS {r["stats"]["e_rms"][j]:.3f})'
                axes[i, j].plot(t, e[:, j], lw=0.8, label=label)
    for i, move in enumerate(moves):
        target = ', '.join(f'{x:g}' for x in move.target_deg)
        for j in range(6):
            ax = axes[i, j]
            ax.axhline(0.0, color='0.6', lw=0.5)
            ax.axvspan(move.duration, move.duration + SETTLE_WINDOW_S, color='0.93', lw=0)
            ax.set_title(f'joint {j + 1}, move {i + 1} (to {target})', fontsize=9)
            if i == 0:
                ax.legend(fontsize=7)
            if i == len(moves) - 1:
                ax.set_xlabel('time since the goal started [s]')
        axes[i, 0].set_ylabel('tracking error [deg]')
    fig.suptitle(f'PUMA 560 tracking error by control mode: {title} (RMS over the moves and '
                 f'{SETTLE_WINDOW_S:g} s after each, shaded)')  # fmt: skip
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- one run ---------------------------------------------------------------------------------
def _describe(moves) -> str:
    m0 = moves[0]
    target = ', '.join(f'{x:g}' for x in m0.target_deg)
    rest = ', '.join(f'{m.duration:g} s' for m in moves[1:])
    return f'0 -> ({target}) deg in {m0.duration:g} s, and back in {rest}'


def _wait_until(pred, timeout: float, procs: Processes, rec: Recorder, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        procs.check_alive()
        rec.check()
        if time.monotonic() > deadline:
            raise DemoError(f'{what}: not within {timeout:g} s\n'
                            + '\n'.join(procs.tail(n) for n in NODES))  # fmt: skip
        time.sleep(0.05)


def run_mode(mode: str, moves, progress: Progress) -> dict:
    """Start the nodes, run the moves, stop everything; the recording and what happened."""
    domain = pick_domain()
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}  # fmt: skip
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; it would override the range
    # the recorder's rmw reads the discovery range from this process's environment
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.pop('ROS_STATIC_PEERS', None)
    log_dir = Path(tempfile.mkdtemp(prefix=f'puma560_demo_{mode}_'))
    procs = Processes(env, log_dir)
    rec = None
    ok = interrupted = False
    ros = ['--ros-args', '--params-file', str(_config_file()), '-p', f'mode:={mode}', '-p',
           'observation_rate_hz:=1000.0']
    result = {'domain': domain, 'settled': [], 'sent': [], 'log_dir': log_dir}
    try:
        progress.begin(f'ROS_DOMAIN_ID={domain}, starting {", ".join(NODES)}')
        t_start = time.monotonic()
        for name in NODES:
            procs.start(name, ros[:3] if name != 'servo_node' else ros)
        rec = Recorder(domain)

        def up() -> bool:
            return (len(rec.state) > 50 and len(rec.err) > 50 and len(rec.terms) > 5
                    and rec.servo_subscribed())  # fmt: skip

        _wait_until(up, STARTUP_TIMEOUT_S, procs, rec, 'the nodes did not come up')
        progress.done(
            f'up: joint_states, dynamics_terms and ~/error flowing, servo '
            f'subscribed to joint_trajectory, after {time.monotonic() - t_start:.1f} s'
        )
        for k, move in enumerate(moves, start=1):
            deg = ' '.join(f'{x:g}' for x in move.target_deg)
            progress.begin(f'move {k}/{len(moves)}: send_goal --deg {deg} --time '
                           f'{move.duration:g} --wait')  # fmt: skip
            timeout = move.duration + 10.0  # [s] of wall time, send_goal start-up included
            args = [
                '--deg',
                *(f'{x:g}' for x in move.target_deg),
                '--time',
                f'{move.duration:g}',
                '--wait',
                '--tolerance-deg',
                f'{SETTLE_TOLERANCE_DEG:g}',
                '--settle-speed-deg',
                f'{SETTLE_SPEED_DEG:g}',
                '--timeout',
                f'{timeout:g}',
            ]
            result['sent'].append(time.time())
            goal = procs.start('send_goal', args, log_name=f'send_goal_{k}')
            cpu = 0.0
            while True:
                try:
                    code = goal.wait(timeout=0.1)
                    break
                except subprocess.TimeoutExpired:
                    cpu = procs.cpu_seconds(f'send_goal_{k}') or cpu
                    procs.check_alive()
                    rec.check()
            result.setdefault('cpu_send_goal', []).append(cpu)
            out = procs.log(f'send_goal_{k}')
            m = re.search(r'settled: error to the goal \[deg\] (.*?); position \[deg\] (.*)',
                          out)  # fmt: skip
            if code == 0 and m:
                q = np.array([float(x) for x in m.group(2).split()])
                off = np.abs(q - move.target_deg).max() if q.shape == (6,) else np.inf
                # send_goal checks the error to the servo's reference; an aborted goal
                # (the servo lost joint_states) settles on a reference that is not the goal
                at_target = off < 2 * SETTLE_TOLERANCE_DEG
                result['settled'].append(at_target)
                progress.done(
                    f'settled, error [deg] {m.group(1)}'
                    if at_target
                    else f'settled, but {off:.1f} deg from the goal (aborted by the servo?)'
                )
            elif code == 1 and 'did not settle' in out:
                result['settled'].append(False)
                progress.done(f'NOT settled within {SETTLE_TOLERANCE_DEG:g} deg in {timeout:g} s')
            else:
                raise DemoError(f'send_goal exited {code}\n{procs.tail(f"send_goal_{k}")}')
        time.sleep(HOLD_AFTER_S)
        result['t_end'] = time.time()
        wall = time.monotonic() - t_start
        result['cpu'] = {n: procs.cpu_seconds(n) for n in NODES}
        result['wall'] = wall
        ok = True
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        progress.close_line()
        # a second Ctrl-C must not abort the clean-up (children exec'd later are none)
        old = {s: signal.signal(s, lambda *a: None) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            if ok:
                progress.begin('stopping the nodes (SIGINT)')
            codes = procs.stop()
            if rec is not None:
                rec.close()
                result['cpu_recorder'] = rec.cpu_seconds
        finally:
            for s, h in old.items():
                signal.signal(s, h)
        if ok:
            bad = {n: c for n, c in codes.items() if n in NODES and c != 0}
            progress.done('all exited 0' if not bad else f'exit codes {bad}')
            result['exit_codes'] = codes
        elif interrupted:
            shutil.rmtree(log_dir, ignore_errors=True)
        else:
            print(f'[demo {mode}] node logs kept in {log_dir}', file=sys.stderr)
    result['rec'] = rec.arrays()
    result['logs'] = {n: procs.log(n) for n in NODES}
    shutil.rmtree(log_dir, ignore_errors=True)
    return result


def _paths(out: Path, modes) -> dict[str, Path]:
    if len(modes) == 1:
        return {modes[0]: out}
    return {m: out if m == 'computed_torque' else out.with_name(f'{out.stem}_{m}{out.suffix}')
            for m in modes}  # fmt: skip


def _warnings_text(logs: dict[str, str]) -> str:
    lines = []
    for name, text in logs.items():
        found = log_warnings(text).items()
        for msg, n in sorted(found, key=lambda kv: (not kv[0].startswith('E'), -kv[1]))[:6]:
            lines.append(f'  {name}: {n} x {msg[:110]}')
    return 'node warnings:\n' + '\n'.join(lines) if lines else 'node warnings: none'


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m puma560_control.demo', description=__doc__.strip().split('\n\n')[0]
    )
    ap.add_argument('--mode', choices=[*MODES, 'all'], default='computed_torque')
    ap.add_argument('--out', type=Path, default=Path('demo.png'), help='figure (PNG) path')
    ap.add_argument('--quick', action='store_true', help='a smaller, shorter move')
    args = ap.parse_args(argv)
    # explicitly: a process started in the background by a shell inherits SIGINT ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    signal.signal(signal.SIGHUP, _raise_interrupt)
    modes = list(MODES) if args.mode == 'all' else [args.mode]
    moves = QUICK if args.quick else STANDARD
    title = _describe(moves)
    paths = _paths(args.out, modes)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    t_begin = time.monotonic()
    runs, status = {}, 0
    try:
        for mode in modes:
            progress = Progress(mode)
            r = run_mode(mode, moves, progress)
            # the goals' starts: after the servo accepted them (its log), else after they
            # were sent; not just any onset: a resume after lost joint states is one too
            accepted = accepted_goals(r['logs']['servo_node'])
            after = [t - 0.05 for t in accepted] if len(accepted) == len(moves) else r['sent']
            starts = move_starts(r['rec'], after)
            windows = [(t, min(t + m.duration + SETTLE_WINDOW_S, r['t_end']))
                       for t, m in zip(starts, moves, strict=True)]  # fmt: skip
            s = summarize(r['rec'], windows, r['t_end'])
            runs[mode] = {'rec': r['rec'], 'stats': s, 'starts': starts}
            progress.begin(f'writing {paths[mode]}')
            plot_run(r['rec'], s, mode, starts, r['t_end'], paths[mode], title)
            progress.done()
            print(format_table(mode, s, title))
            if not all(r['settled']):
                print(
                    f'NOTE: not every move settled within {SETTLE_TOLERANCE_DEG:g} deg of its goal'
                )
            cpu = {
                **r['cpu'],
                'send_goal': sum(r['cpu_send_goal']),
                'recorder': r.get('cpu_recorder'),
            }
            print(f'CPU load over {r["wall"]:.1f} s (of {os.cpu_count()} cores): '
                  + ', '.join(f'{n} {100 * c / r["wall"]:.0f}%' for n, c in cpu.items()
                              if c is not None))  # fmt: skip
            print(_warnings_text(r['logs']))
            print(flush=True)
            if any(c != 0 for n, c in r['exit_codes'].items() if n in NODES):
                status = 1
        if len(modes) > 1:
            print(f'RMS tracking error [deg], by mode ({title})')
            print(f'{"joint":<8}' + ''.join(f'{m:>17}' for m in modes))
            for j, name in enumerate(JOINTS):
                print(f'{name:<8}' + ''.join(f'{runs[m]["stats"]["e_rms"][j]:17.4f}'
                                             for m in modes))  # fmt: skip
            print(f'{"max|e|":<8}' + ''.join(f'{runs[m]["stats"]["e_max"].max():17.4f}'
                                             for m in modes))  # fmt: skip
            cmp_path = args.out.with_name(f'{args.out.stem}_compare{args.out.suffix}')
            plot_comparison(runs, moves, cmp_path, title)
            print(f'wrote {", ".join(str(p) for p in paths.values())}, {cmp_path}')
        else:
            print(f'wrote {paths[modes[0]]}')
    except KeyboardInterrupt:
        print('\ndemo: interrupted; all processes stopped', file=sys.stderr)
        return 130
    except DemoError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 1
    print(f'demo: finished in {time.monotonic() - t_begin:.1f} s', file=sys.stderr)
    return status


if __name__ == '__main__':
    sys.exit(main())
