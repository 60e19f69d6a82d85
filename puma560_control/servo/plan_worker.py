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

The child is a fresh interpreter, ``python -m puma560_control.servo.plan_worker FD``
(forking a process whose middleware threads run is unsafe; multiprocessing's 'spawn' would
import the parent's main script again, which a user's script need not allow), talking
over one end of a socket pair (:class:`multiprocessing.connection.Connection`: pickled
messages). It stays in the parent's process group (a group kill ends both), ignores SIGINT
(Ctrl-C in a terminal reaches the whole group; the parent ends it), and ends when the
parent closes the socket or dies (its read sees the end). :meth:`PlanWorker.close` ends it
on every path.
If it dies, :meth:`PlanWorker.plan` raises :class:`PlanWorkerLost` and the caller plans in
its own process from then on. No ROS.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
from multiprocessing.connection import Connection

from puma560_control.servo.cartesian_trajectory import (
    CartesianPlanner,
    CartesianTrajectory,
    PoseRejected,
)

__all__ = ['PlanWorker', 'PlanWorkerLost']

_CLOSE_S = 5.0  # [s] for the child to end after the pipe is closed, before it is killed


class PlanWorkerLost(RuntimeError):
    """The planning process is gone (killed, crashed) or refused to answer: plan in place."""


def serve(conn) -> None:
    """The child's loop: ('planner', token, planner) keeps a planner; ('plan', token,
    target, start_time, start, q_start) answers ('ok', PathPlan), ('rejected', PoseRejected)
    or ('invalid', message) (a ValueError of the arguments); ('close',) or the end of the
    pipe ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    current: tuple[int, CartesianPlanner] | None = None  # (token, planner): the newest
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg[0] == 'close':
            return
        if msg[0] == 'planner':
            current = (msg[1], msg[2])
            continue
        _, token, target, start_time, start, q_start = msg
        try:
            if current is None or current[0] != token:
                raise RuntimeError(f'no planner {token} (the newest: '
                                   f'{None if current is None else current[0]})')
            answer = ('ok', current[1].plan_path(target, start_time, start, q_start))
        except PoseRejected as exc:
            answer = ('rejected', exc)
        except ValueError as exc:
            answer = ('invalid', str(exc))
        except Exception as exc:  # noqa: BLE001 (reported to the parent, which plans itself)
            answer = ('error', f'{type(exc).__name__}: {exc}')
        try:
            conn.send(answer)
        except (EOFError, OSError):
            return


class PlanWorker:
    """The parent's end (module docstring). ``plan`` is called from one thread at a time
    (a lock serialises callers); ``close`` from any."""

    def __init__(self):
        mine, theirs = socket.socketpair()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, '-m', __name__, str(theirs.fileno())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        except BaseException:
            mine.close()
            raise
        finally:
            theirs.close()
        self._conn = Connection(mine.detach())
        self._lock = threading.Lock()
        self._planner: CartesianPlanner | None = None
        self._token = 0
        self.closed = False
        self.plans = 0  # answered by the child

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def alive(self) -> bool:
        return not self.closed and self._proc.poll() is None

    def plan(self, planner: CartesianPlanner, target, start_time: float, start,
             q_start) -> CartesianTrajectory:  # fmt: skip
        """``planner.plan(target, start_time, start, q_start)``, its path checked in the
        child: the same trajectory, or the same PoseRejected / ValueError. PlanWorkerLost if
        the child is gone (or closed)."""
        with self._lock:
            if self.closed:
                raise PlanWorkerLost('the planning process was closed')
            try:
                if planner is not self._planner:
                    self._token += 1
                    self._conn.send(('planner', self._token, planner))
                    self._planner = planner
                self._conn.send(('plan', self._token, target, start_time, start, q_start))
                kind, value = self._conn.recv()  # waits without the interpreter lock
            except (EOFError, OSError) as exc:
                self._planner = None
                raise PlanWorkerLost(f'the planning process (pid {self.pid}) is gone: '
                                     f'{type(exc).__name__}') from None  # fmt: skip
        if kind == 'ok':
            self.plans += 1
            return planner.rebuild(target, start_time, start, value)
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
    """The child's entry: ``python -m puma560_control.servo.plan_worker FD``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print('usage: python -m puma560_control.servo.plan_worker FD (started by '
              'PlanWorker, not by hand)', file=sys.stderr)  # fmt: skip
        return 2
    conn = Connection(int(args[0]))
    try:
        serve(conn)
    finally:
        conn.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
