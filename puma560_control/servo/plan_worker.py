"""
A planning process for Cartesian targets (servo_node's ``planning: process``): the path
check of :meth:`~.cartesian_trajectory.CartesianPlanner.plan` (a few ms of Python: ruckig
samples, IK along the path, joint rates) run in a child process, so that it never holds the
interpreter lock the period's thread needs. A planning *thread* shares that lock: every
time the period's thread lets go of it (a publish, the executor's wait) it waits up to the
switch interval for the planner to give it back, and periods come late while a plan is
made (issue 17: the largest gaps after a target's arrival).

The child answers a :class:`~.cartesian_trajectory.PathPlan` (plain values) or the
planner's refusal; the caller's process makes the trajectory of it
(:meth:`~.cartesian_trajectory.CartesianPlanner.rebuild`: the ruckig profile once more,
tens of microseconds, the same trajectory to the bit as planning in place). The planner
(its kinematics, limits and thresholds) is sent when it is a new object (a run-time
parameter change makes a new one), then named by a token.

The start of a target. A target is planned from the active reference's state at its swap
time, and for a Cartesian reference that state's joint angles come from an IK
(:func:`~.reference.target_start`: 0.6-0.9 ms of the parent's lock). The child keeps its
newest :data:`KEPT_PLANS` trajectories for its current planner, each under an id it
answers with; the parent's rebuilt trajectory carries (worker serial, planner token, id) as
its ``origin``. When the active reference is such a trajectory, :meth:`PlanWorker.plan_from`
sends only the target, the time, the measured q and the id: the child computes the start
on its copy (the same function on the same numbers: the same start to the bit), plans from
it and sends the start back with the plan, which the parent rebuilds from. A copy the
child no longer has (evicted; a new planner) is answered 'unknown' and the caller computes
the start itself, as before: the same plan, slower.

The child is a fresh interpreter, ``python -m puma560_control.servo.plan_worker FD``
(forking a process whose middleware threads run is unsafe; multiprocessing's 'spawn' would
import the parent's main script again, which a user's script need not allow), talking
over one end of a socket pair (:class:`multiprocessing.connection.Connection`: pickled
messages). It stays in the parent's process group (a group kill ends both), ignores SIGINT
(Ctrl-C in a terminal reaches the whole group; the parent ends it), and ends when the
parent closes the socket or dies (its read sees the end). :meth:`PlanWorker.close` ends it
on every path.
If it dies, :meth:`PlanWorker.plan` raises :class:`PlanWorkerLost` and the caller plans in
its own process from then on.

Its CPUs. The child inherits the affinity of the thread that started it; the demo pins the
servo's whole process (the 1 kHz loop) to one CPU, where the child's planning would compete
with the loop. So the child's first act (before its imports, ~1.3 s of CPU) is
:func:`leave_parent_cpus`: if it inherited a strict subset of the machine's CPUs it moves
to the others.

Its priority. Where it still shares a CPU with the loop (an unpinned servo: the kernel may
put the planner on the loop's CPU), it lowers itself to SCHED_IDLE (:func:`run_in_background`)
once it answered its first plan (the servo's warm-up: its imports and compiled code at the
normal priority, a second of CPU that an idle process on a busy machine could take minutes
over). The loop then preempts it the moment its period is due, where a planner at the
normal priority held the CPU for up to its ~3 ms plan (measured: the largest command gap
after a streamed target, container layout, 2.2 ms at the normal priority against 1.7 ms
idle, the joint mode's 1.2 ms; ``bench/bench_cartesian_rate.py``). An idle process still
gets a small share of a CPU that normal work keeps busy (the kernel's weight 3 against
1024), so there a plan comes late and is planned again with a longer lead. Moved off a
pinned loop's CPUs it keeps the normal priority: it competes with no loop there, and
idle on a CPU that the rest of the machine saturates (the demo's CPU 0, with dynamics_node
and every other process) it would wait seconds for a plan. Sharing the loop's CPUs it also
moves, with its first lowered priority, into an idle cpu cgroup where the system lets it
make one (:mod:`.idle_cgroup`: root, or a delegated cgroup): with the kernel's autogroups
on, a loop started in another session meets the planner's session group, not its thread,
and a SCHED_IDLE thread in a normal group is not idle to it; an idle cgroup is. Where the
cgroup cannot be made the start line says why, and SCHED_IDLE alone applies. Its first
message says where and how it runs (:attr:`PlanWorker.where`, in the servo's start line).
No ROS.
"""

from __future__ import annotations

import errno
import functools
import itertools
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING

from puma560_control.servo.idle_cgroup import IdleGroup, enter, prepare_idle_group

if TYPE_CHECKING:  # imported by the child only once it left its parent's CPUs (main)
    from puma560_control.servo.cartesian_trajectory import CartesianPlanner, CartesianTrajectory

__all__ = ['PlanWorker', 'PlanWorkerLost', 'KEPT_PLANS', 'cpu_list', 'machine_cpus',
           'leave_parent_cpus', 'run_in_background']  # fmt: skip

_CLOSE_S = 5.0  # [s] for the child to end after the pipe is closed, before it is killed
# The child's copies of its newest plans. More than one: the active reference is not always
# the newest plan (a plan dropped or made again after it came late was planned from the
# same active reference); a handful bounds the child's memory (~10 kB a 2 s motion).
KEPT_PLANS = 4
_ONLINE = '/sys/devices/system/cpu/online'


class PlanWorkerLost(RuntimeError):
    """The planning process is gone (killed, crashed) or refused to answer: plan in place."""


# -- the child's CPUs --------------------------------------------------------------------
def cpu_list(text: str) -> set[int]:
    """The CPUs of a kernel CPU list such as '0-3,6' (ValueError if malformed)."""
    cpus: set[int] = set()
    for part in text.strip().split(','):
        lo, sep, hi = part.partition('-')
        first, last = int(lo), int(hi) if sep else int(lo)
        if first < 0 or last < first:
            raise ValueError(f'not a CPU list: {text!r}')
        cpus.update(range(first, last + 1))
    return cpus


def machine_cpus() -> set[int]:
    """The machine's online CPUs (the kernel's list; os.cpu_count() if unreadable)."""
    try:
        with open(_ONLINE) as fh:
            return cpu_list(fh.read())
    except (OSError, ValueError):
        return set(range(os.cpu_count() or 1))


def leave_parent_cpus(machine: set[int],
                      get: Callable[[int], set[int]] = os.sched_getaffinity,
                      put: Callable[[int, set[int]], None] = os.sched_setaffinity) -> str:
    """
    Move this process off the CPUs it inherited when they are a strict subset of
    ``machine`` (a parent pinned to a CPU of its own: the loop's), onto the others; leave
    it where it is otherwise. A refusal (EINVAL: CPUs outside a cpuset; PermissionError)
    leaves it where it is. Returns where it runs, for the parent's start line.
    """
    inherited = set(get(0))
    if not inherited < machine:
        return f'on CPUs {sorted(inherited)}, as its parent'
    others = machine - inherited
    try:
        put(0, others)
    except OSError as exc:
        if not isinstance(exc, PermissionError) and exc.errno != errno.EINVAL:
            raise
        return (f'on CPUs {sorted(inherited)}, as its parent: not moved to {sorted(others)} '
                f'({type(exc).__name__}: {exc})')  # fmt: skip
    return f'on CPUs {sorted(get(0))}, moved off the CPUs {sorted(inherited)} it inherited'


def run_in_background(set_policy: Callable[[], None] | None = None) -> str:
    """Lower this process to SCHED_IDLE (module docstring: the loop preempts it); where the
    policy is refused (no SCHED_IDLE on this system) the nicest niceness instead. Returns
    how it runs."""
    if set_policy is None:
        def set_policy():
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    try:
        set_policy()
        return 'at SCHED_IDLE (the loop preempts it)'
    except (OSError, AttributeError) as exc:  # AttributeError: no os.SCHED_IDLE here
        os.nice(19 - os.nice(0))
        return f'at nice {os.nice(0)} (SCHED_IDLE refused: {type(exc).__name__}: {exc})'


def _lower_priority(group: IdleGroup | str) -> None:
    """The child's priority after its first plan (module docstring): SCHED_IDLE, and into
    the idle cpu cgroup ``group`` when there is one (:mod:`.idle_cgroup`; a str: why there
    is none, said in the start line). A fallback or a refused move is said on its stderr
    (the servo's log), there being no message for it."""
    how = run_in_background()
    if not how.startswith('at SCHED_IDLE'):
        print(f'planning process: {how}', file=sys.stderr, flush=True)
    if isinstance(group, IdleGroup):
        try:
            enter(group)
        except OSError as exc:
            print(f'planning process: not moved into the idle cpu cgroup {group} '
                  f'({type(exc).__name__}: {exc})', file=sys.stderr, flush=True)  # fmt: skip


# -- the child ---------------------------------------------------------------------------
class _Child:
    """The child's state: its newest planner (token, planner) and the copies of its newest
    plans for it (id -> CartesianTrajectory, the least recently used first)."""

    def __init__(self):
        # imported here, not at the top: the child leaves its parent's CPUs first (main)
        from puma560_control.servo.cartesian_trajectory import PoseRejected
        from puma560_control.servo.reference import target_start

        self._rejected = PoseRejected
        self._target_start = target_start
        self.current: tuple[int, CartesianPlanner] | None = None
        self.kept: OrderedDict[int, CartesianTrajectory] = OrderedDict()
        self._ids = itertools.count(1)

    def answer(self, msg) -> tuple[str, object] | None:
        """The answer to one message (None: a planner, kept without an answer)."""
        if msg[0] == 'planner':
            self.current = (msg[1], msg[2])
            self.kept.clear()  # copies of an older planner's plans are never asked for
            return None
        kind, token, target, start_time = msg[:4]
        try:
            if self.current is None or self.current[0] != token:
                raise RuntimeError(f'no planner {token} (the newest: '
                                   f'{None if self.current is None else self.current[0]})')
            planner = self.current[1]
            if kind == 'plan':
                start, q_start = msg[4], msg[5]
            else:  # 'plan_from': the start on the copy of the reference
                q, ref_id = msg[4], msg[5]
                ref = self.kept.get(ref_id)
                if ref is None:
                    return ('unknown', ref_id)
                self.kept.move_to_end(ref_id)
                start, q_start = self._target_start(planner.kin, ref, start_time, q)
            traj, path = planner.plan_with_path(target, start_time, start, q_start)
            n = next(self._ids)
            self.kept[n] = traj
            while len(self.kept) > KEPT_PLANS:
                self.kept.popitem(last=False)
            back = (start, q_start) if kind == 'plan_from' else None
            return ('ok', (path, n, back))
        except self._rejected as exc:
            return ('rejected', exc)
        except ValueError as exc:
            return ('invalid', str(exc))
        except Exception as exc:  # noqa: BLE001 (reported to the parent, which plans itself)
            return ('error', f'{type(exc).__name__}: {exc}')


def serve(conn, after_first: Callable[[], None] | None = None) -> None:
    """The child's loop: ('planner', token, planner) keeps a planner; ('plan', token,
    target, start_time, start, q_start) and ('plan_from', token, target, start_time, q,
    id) answer ('ok', (PathPlan, id, None or (start, q_start))), ('unknown', id) (no copy
    of that reference), ('rejected', PoseRejected) or ('invalid', message) (a ValueError of
    the arguments); ('close',) or the end of the pipe ends it. ``after_first`` is called once
    the first answer was sent (:func:`main`: the priority, after the warm-up)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    child = _Child()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg[0] == 'close':
            return
        answer = child.answer(msg)
        if answer is None:
            continue
        try:
            conn.send(answer)
        except (EOFError, OSError):
            return
        if after_first is not None:
            after_first()
            after_first = None


# -- the parent's end --------------------------------------------------------------------
# The BLAS libraries' own threads: numpy's and scipy's OpenBLAS each start a worker thread
# per further CPU at import, and a worker that got work spins for a while before it sleeps.
# SCHED_IDLE (run_in_background) is per thread: it lowered the child's main thread only,
# and its two OpenBLAS workers (normal priority) took the CPU from arm_sim's tick while a
# target was planned: three processes, unpinned, the largest command gap within 20 ms of
# a streamed target came from an arm_sim tick 2-4 ms late in most windows (a trace of the
# ticks, the servo's periods and the planning steps). The child computes on one thread.
SINGLE_THREADED = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}


def child_env() -> dict[str, str]:
    """The planning process's environment: the parent's, its BLAS single-threaded."""
    return {**os.environ, **SINGLE_THREADED}


class PlanWorker:
    """The parent's end (module docstring). ``plan`` and ``plan_from`` are called from one
    thread at a time (a lock serialises callers); ``close`` from any.

    Counters: ``plans`` answered by the child, ``plans_from`` of them from a start computed
    there, ``unknown`` copies asked for that the child no longer had; ``wait_s`` [s] the
    time spent waiting for answers (blocked in the socket's read, without the interpreter
    lock), summed; ``where``: where the child runs (its first message, read with the first
    answer), or None before."""

    _serials = itertools.count(1)

    def __init__(self):
        mine, theirs = socket.socketpair()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, '-m', __name__, str(theirs.fileno())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, env=child_env())
        except BaseException:
            mine.close()
            raise
        finally:
            theirs.close()
        self._conn = Connection(mine.detach())
        self._lock = threading.Lock()
        self._planner: CartesianPlanner | None = None
        self._token = 0
        self.serial = next(PlanWorker._serials)  # this child's, for the trajectories' origin
        self.closed = False
        self.plans = 0
        self.plans_from = 0
        self.unknown = 0
        self.wait_s = 0.0
        self.where: str | None = None
        # called after an answer's bytes arrived, before they are decoded (the servo: wait
        # for the end of a period, ServoCore._window); None: decoded at once
        self.before_decode: Callable[[], object] | None = None

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def alive(self) -> bool:
        return not self.closed and self._proc.poll() is None

    def plan(self, planner: CartesianPlanner, target, start_time: float, start,
             q_start) -> CartesianTrajectory:  # fmt: skip
        """``planner.plan(target, start_time, start, q_start)``, its path checked in the
        child: the same trajectory (its ``origin`` set: the child keeps a copy), or the
        same PoseRejected / ValueError. PlanWorkerLost if the child is gone (or closed)."""
        with self._lock:
            token, (kind, value) = self._ask(planner, 'plan', target, start_time, start,
                                             q_start)  # fmt: skip
        return self._result(planner, target, start_time, start, token, kind, value)

    def plan_from(self, planner: CartesianPlanner, target, start_time: float, q,
                  reference) -> CartesianTrajectory | None:  # fmt: skip
        """
        The plan of ``target`` from the state of the active reference ``reference`` at
        start_time [s] (measured joint angles ``q`` (6,) [rad]), that start computed in the
        child on its copy of the reference (:func:`~.reference.target_start`: the same
        start, PoseRejected 'start' with the same text): what
        ``plan(planner, target, start_time, *target_start(kin, reference, start_time, q))``
        gives. None when the child has no copy: without asking for a reference it did not
        plan (a joint Trajectory, one planned in place or by another process, by an older
        planner), after asking for one it no longer keeps (evicted: ``unknown``); the
        caller then computes the start itself and calls :meth:`plan`.
        """
        origin = getattr(reference, 'origin', None)  # a joint Trajectory has none
        with self._lock:
            if origin is None or origin[0] != self.serial or planner is not self._planner \
                    or origin[1] != self._token:
                return None
            token, (kind, value) = self._ask(planner, 'plan_from', target, start_time, q,
                                             origin[2])  # fmt: skip
        if kind == 'unknown':
            self.unknown += 1
            return None
        traj = self._result(planner, target, start_time, None, token, kind, value)
        self.plans_from += 1
        return traj

    def _ask(self, planner, kind: str, *args):
        """Send the planner if new, then (kind, token, *args); (token, the answer). Holding
        self._lock."""
        if self.closed:
            raise PlanWorkerLost('the planning process was closed')
        try:
            if planner is not self._planner:
                self._token += 1
                self._conn.send(('planner', self._token, planner))
                self._planner = planner
            self._conn.send((kind, self._token, *args))
            return self._token, self._answer()
        except (EOFError, OSError) as exc:
            self._planner = None
            raise PlanWorkerLost(f'the planning process (pid {self.pid}) is gone: '
                                 f'{type(exc).__name__}') from None  # fmt: skip

    def _answer(self):
        """The next answer (kind, value); the child's first message (where it runs) is kept
        in ``where`` on the way."""
        while True:
            t = time.perf_counter()
            data = self._conn.recv_bytes()  # waits without the interpreter lock
            self.wait_s += time.perf_counter() - t
            if self.before_decode is not None:
                self.before_decode()
            kind, value = pickle.loads(data)  # what Connection.recv does, timed apart
            if kind != 'started':
                return kind, value
            self.where = value

    def _result(self, planner, target, start_time: float, start, token: int, kind: str,
                value) -> CartesianTrajectory:  # fmt: skip
        if kind == 'ok':
            path, n, back = value
            self.plans += 1
            traj = planner.rebuild(target, start_time, start if back is None else back[0],
                                   path)  # fmt: skip
            traj.origin = (self.serial, token, n)
            return traj
        if kind == 'rejected':
            raise value
        if kind == 'invalid':
            raise ValueError(value)
        raise PlanWorkerLost(f'the planning process failed: {value}')

    def close(self) -> None:
        """End the child (asked, then killed after _CLOSE_S) and wait for it; idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self._conn.send(('close',))
        except (EOFError, OSError):
            pass
        self._conn.close()
        try:
            self._proc.wait(_CLOSE_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(_CLOSE_S)


def main(argv: list[str] | None = None) -> int:
    """The child's entry: ``python -m puma560_control.servo.plan_worker FD``. It leaves its
    parent's CPUs before anything else (:func:`leave_parent_cpus`), says where and how it
    runs, then serves; sharing the loop's CPUs, it lowers its priority after its first plan
    (module docstring)."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print('usage: python -m puma560_control.servo.plan_worker FD (started by '
              'PlanWorker, not by hand)', file=sys.stderr)  # fmt: skip
        return 2
    inherited = os.sched_getaffinity(0)
    where = leave_parent_cpus(machine_cpus())
    shares = bool(os.sched_getaffinity(0) & inherited)  # not moved off a pinned loop's CPUs
    after_first = None
    if shares:
        group = prepare_idle_group()
        why = "it shares the loop's CPUs: the loop preempts it"
        if isinstance(group, IdleGroup):
            where += f', at SCHED_IDLE in the idle cpu cgroup {group} from its first plan on '
            where += f'({why})'
        else:
            where += f', at SCHED_IDLE from its first plan on ({why}; no idle cpu cgroup: {group})'
        after_first = functools.partial(_lower_priority, group)
    else:
        where += ', at the normal priority (no loop on its CPUs)'
    conn = Connection(int(args[0]))
    try:
        conn.send(('started', where))
        serve(conn, after_first=after_first)
    except (EOFError, OSError):  # the parent went away before the first message
        pass
    finally:
        conn.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
