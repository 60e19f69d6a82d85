"""
What the servo sends when joint states stop (:class:`LostStatePolicy`), on the steady clock:
after ``timeout`` [s] without a valid state, the gravity torque at the last measured q for
``hold`` [s] (the arm does not fall while a sensor or a link recovers), then zero torque
once, then nothing (so the arm's brakes engage). Goals are refused meanwhile
(:meth:`LostStatePolicy.gate`). No ROS.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from puma560_control.servo.state_input import JointStateInput
from puma560_control.servo.trajectory import GoalRejected

__all__ = ['LostStatePolicy']


class LostStatePolicy:
    """
    state: the servo's joint-state input (its ``valid``, ``q``, ``stamp`` and ``age``);
    timeout, hold [s]; gravity_command: q (6,) [rad] -> the D/A command (6,) [N m] of the
    gravity torque at q; log: (info, warn, error); stats: the servo's counters
    (``state_lost_events``, ``hold_commands``); clock: the steady clock [s].

    ``lost_since``: the steady time the states were declared lost (None while they come);
    ``released``: lost and the hold over (zero sent, silent).
    """

    def __init__(self, state: JointStateInput, timeout: float, hold: float,
                 gravity_command: Callable[[np.ndarray], np.ndarray], log, stats: dict,
                 clock: Callable[[], float] = time.monotonic):  # fmt: skip
        self.state = state
        self.timeout = float(timeout)
        self.hold = float(hold)
        self.gravity_command = gravity_command
        self.log = log
        self.stats = stats
        self.clock = clock
        self.lost_since: float | None = None
        self.released = False
        self._hold_command: np.ndarray | None = None

    @property
    def lost(self) -> bool:
        """Whether the states are lost now (declared by :meth:`watch`, not yet returned)."""
        return self.lost_since is not None

    def gate(self, reject=GoalRejected) -> None:
        """Raise ``reject(reason)`` unless a goal may be taken now (a state received, and
        the states not lost)."""
        if not self.state.valid:
            raise reject('no joint state received yet')
        if self.lost_since is not None:
            raise reject('joint_states lost: no goal until they return')

    def watch(self, now: float | None = None) -> np.ndarray | None:
        """The command to send at steady time ``now`` [s] (default: the clock's): the gravity
        hold while it lasts, zero once at its end, else None (states coming, none yet, or
        released)."""
        if not self.state.valid or self.released:
            return None
        now = self.clock() if now is None else now
        if self.lost_since is None:
            age = self.state.age(now)
            if age <= self.timeout:
                return None
            self.lost_since = now
            self.stats['state_lost_events'] += 1
            self._hold_command = self.gravity_command(self.state.q)
            self.log.error(
                f'no valid joint_states for {age:.3f} s (last stamped {self.state.stamp:.3f} '
                f's): holding the gravity torque at the last measured q for '
                f'{self.hold:g} s, then zero torque')
        if now - self.lost_since < self.hold:
            self.stats['hold_commands'] += 1
            return self._hold_command
        self.released = True
        self.log.error(f'joint_states still lost after {self.hold:g} s of gravity '
                       'hold: zero torque commanded, no further commands until they return')
        return np.zeros(6)

    def clear(self) -> None:
        """The states are back (the servo restarts its reference from them)."""
        self.lost_since = None
        self.released = False
