"""
The latest valid joint state, as the dynamics and servo nodes consume it.

``JointStateInput.accept(msg)`` maps the message's names to the expected order, checks the
values and that stamps do not go backwards (:mod:`puma560_control.validation`), and keeps
q [rad], qd [rad/s] and the stamp [s]. A bad message is rejected with the reason (returned,
and counted); the previous state stays. Message-type agnostic: it reads ``name``,
``position``, ``velocity`` and ``header.stamp`` (sec, nanosec).
"""

from __future__ import annotations

import numpy as np

from .validation import StampMonotonic, map_joint_state

__all__ = ['JointStateInput', 'stamp_seconds']


def stamp_seconds(stamp) -> float:
    """builtin_interfaces/Time -> float seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


class JointStateInput:
    """Latest valid (q, qd, stamp) of a joint_states stream."""

    def __init__(self, joint_names):
        self.names = list(joint_names)
        self.q: np.ndarray | None = None
        self.qd: np.ndarray | None = None
        self.stamp: float | None = None
        self.received = 0
        self.rejected = 0
        self._stamps = StampMonotonic()

    def accept(self, msg) -> str | None:
        """Take msg if valid; returns None, or the reason it was rejected."""
        self.received += 1
        try:
            q, qd = map_joint_state(msg.name, msg.position, msg.velocity, self.names)
            ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            self._stamps.accept(ns)
        except ValueError as exc:
            self.rejected += 1
            return str(exc)
        self.q, self.qd, self.stamp = q, qd, ns * 1e-9
        return None

    @property
    def valid(self) -> bool:
        return self.q is not None

    def reset(self) -> None:
        """Forget the stamp order (after a clock jump back, e.g. a restarted simulation)."""
        self._stamps.reset()
