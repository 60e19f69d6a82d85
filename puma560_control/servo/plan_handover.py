"""
Planning off the period's thread (:class:`PlanHandover`): the hand-over between the thread
that plans targets and long joint goals and the thread that runs the periods. No ROS.

    handover.submit(request)          # a validated target or goal (the newest wins)
    request = handover.take(timeout)  # the planning thread: the newest, once
    handover.offer(ready)             # ... its plan, to swap in at ready.t_swap
    handover.wait_idle(timeout)       # ... until the period's thread took or dropped it
    handover.ready                    # the period's thread: a plan waiting for its period
    handover.cancel()                 # the period's thread: a hold (or a reference taken at
                                      # once): nothing pending may swap in after it
    handover.after_period()           # the period's thread, each period's end: the window
    handover.await_window(timeout)    # ... the planning thread waits for before its Python

A plan is made from the active reference's state at a future time t_swap (the latest
state's stamp + the lead), so that it starts where the active reference will be then; the
period's thread keeps the active reference until the first period at or after t_swap and
swaps the plan in there, without a jump (both references agree at t_swap in q, qd, qdd, or
pose, twist and its rate). A plan that arrives after that period (it took longer than the
lead) is late: it would start behind the reference, so it is planned again from a new
t_swap (with a longer lead: :meth:`ServoCore.plan_next`), unless a newer request is
waiting (which wins). A request replaced by a newer one
before it was taken is never planned (``superseded``). One plan is in flight at a time:
the next request is taken only once the previous plan was swapped in or dropped, so every
plan starts from the reference that will be active at its t_swap.

:meth:`PlanHandover.cancel` ends an epoch: the request waiting is dropped, the plan waiting
for its period too, and a plan in flight (being made now) carries the old epoch, so the
period drops it when it is offered (:meth:`current`). A ``~/hold`` uses it, so that a
target sent before the hold never starts after it.

The windows between periods. The planning thread shares the interpreter lock with the
periods: Python it runs while a period is due delays that period by as much (pickling a
request and decoding its answer, the trajectory's rebuild: 0.4-0.8 ms per streamed target
with a planning process). With :meth:`await_window` it runs those right after a period
ended (:meth:`after_period`, called by the period's thread once its command is out), in
the loop's idle time before the next one, instead of whenever the socket wakes it. A
window that does not come within the timeout (no periods run: no states yet) is not waited
for (``window_timeouts``).
"""

from __future__ import annotations

import threading
import time
from typing import NamedTuple

__all__ = ['PlanRequest', 'ReadyPlan', 'PlanHandover']


class PlanRequest(NamedTuple):
    """kind: 'pose' (item: a PoseTarget) or 'goal' (item: a Goal); seq: its number (1, 2,
    ...); replans: how many times it was planned late before; epoch: the hand-over's epoch
    when it was submitted (:meth:`PlanHandover.cancel`)."""

    kind: str
    item: object
    seq: int
    replans: int = 0
    epoch: int = 0


class ReadyPlan(NamedTuple):
    """The plan ``traj`` of ``request``, from the state at t_swap [s] of the reference
    ``base`` (the active one when it was planned; a plan whose base is no longer active is
    dropped)."""

    request: PlanRequest
    traj: object
    t_swap: float
    base: object


class PlanHandover:
    """The slots between the two threads (module docstring). ``superseded``: requests
    replaced before they were planned; ``late``: plans re-made because they came late;
    ``cancelled``: requests and plans dropped by :meth:`cancel`; ``epoch``: the number of
    cancels so far; ``windows`` / ``window_timeouts``: windows waited for and got / not got
    (module docstring), ``window_s`` [s] the time spent waiting for them, summed."""

    def __init__(self):
        self._cond = threading.Condition()
        self.pending: PlanRequest | None = None
        self.ready: ReadyPlan | None = None  # read by the period's thread without the lock
        self.in_flight: PlanRequest | None = None
        self.seq = 0
        self.superseded = 0
        self.late = 0
        self.cancelled = 0
        self.epoch = 0
        self.closed = False
        self._window = threading.Event()
        self._window_wanted = False  # read by the period's thread every period, unlocked
        self.windows = 0
        self.window_timeouts = 0
        self.window_s = 0.0

    def submit(self, kind: str, item) -> int:
        """A new request (the newest wins over one not yet taken); its seq."""
        with self._cond:
            if self.pending is not None:
                self.superseded += 1
            self.seq += 1
            self.pending = PlanRequest(kind, item, self.seq, 0, self.epoch)
            self._cond.notify_all()
            return self.seq

    def take(self, timeout: float | None = None) -> PlanRequest | None:
        """The planning thread: the newest request, once it may be planned (none in flight),
        or None after ``timeout`` [s] or when closed."""
        with self._cond:
            ok = self._cond.wait_for(lambda: self.closed or (self.pending is not None
                                                             and self.in_flight is None),
                                     timeout)  # fmt: skip
            if not ok or self.closed:
                return None
            req, self.pending = self.pending, None
            self.in_flight = req
            return req

    def offer(self, ready: ReadyPlan) -> None:
        """The planning thread: the plan of the request in flight, ready to swap in."""
        self.ready = ready

    def finish(self) -> None:
        """The request in flight is done with (rejected, swapped in or dropped)."""
        with self._cond:
            self.in_flight = None
            self._cond.notify_all()

    def wait_idle(self, timeout: float | None = None) -> bool:
        """The planning thread: wait until the offered plan was taken or dropped (False
        after ``timeout`` [s] or when closed)."""
        with self._cond:
            return self._cond.wait_for(lambda: self.closed or self.ready is None, timeout) \
                and not self.closed  # fmt: skip

    def settle(self, replan: PlanRequest | None = None) -> None:
        """The period's thread: the ready plan was taken or dropped; ``replan``: plan this
        request again (a late plan), unless a newer request is waiting."""
        with self._cond:
            self.ready = None
            if replan is not None and self.pending is None and replan.epoch == self.epoch:
                self.late += 1
                self.pending = replan._replace(replans=replan.replans + 1)
            self._cond.notify_all()

    def current(self, request: PlanRequest) -> bool:
        """Whether ``request`` was submitted since the last :meth:`cancel`."""
        return request.epoch == self.epoch

    def cancel(self) -> int:
        """The period's thread: drop the request waiting and the plan waiting for its
        period, and start a new epoch so that the plan in flight is dropped when offered;
        returns how many requests were dropped now (the one in flight counted when its
        plan is dropped)."""
        with self._cond:
            dropped = int(self.pending is not None) + int(self.ready is not None)
            self.pending = self.ready = None
            self.epoch += 1
            self.cancelled += dropped
            self._cond.notify_all()
            return dropped

    @property
    def pose_pending(self) -> bool:
        """A target of this epoch waits, is being planned or waits for its period."""
        return any(r is not None and r.kind == 'pose' and r.epoch == self.epoch
                   for r in (self.pending, self.in_flight))  # fmt: skip

    def after_period(self) -> None:
        """The period's thread, at the end of every period (its command out): open the
        window a planning thread waits for; an attribute read when none waits."""
        if self._window_wanted:
            self._window_wanted = False
            self._window.set()

    def await_window(self, timeout: float) -> bool:
        """The planning thread: wait until the next period ended (True), or ``timeout``
        [s] passed or the hand-over was closed (False; module docstring)."""
        t = time.perf_counter()
        self._window.clear()
        self._window_wanted = True
        got = self._window.wait(timeout) and not self.closed
        self._window_wanted = False
        self.window_s += time.perf_counter() - t
        if got:
            self.windows += 1
        else:
            self.window_timeouts += 1
        return got

    def close(self) -> None:
        """Wake and stop the planning thread (its take, wait_idle and await_window
        return)."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()
        self._window.set()
