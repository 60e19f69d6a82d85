"""
Jerk-limited profiles sampled by our own kernel (:class:`JerkProfile`): the time-optimal
profile ruckig computed for a Cartesian reference's six path axes, copied out of its
``Trajectory`` as one float table, and sampled here.

Why: with a planning process (:mod:`~.plan_worker`) the profile is computed in the child;
the servo's process used to compute it again from the same input (ruckig is deterministic:
the same profile to the bit), 130-230 us of its interpreter lock per streamed target, the
lock its periods need. Now the child sends the table (49 floats per axis, a few hundred
bytes) and the servo samples it; both sample with this kernel, so the copy kept in the child
and the servo's reference agree to the bit, as they did.

What ruckig's profile is, per axis (its ``Profile``; the state p, v, a at the start of each
of the 7 phases and at their end, a constant jerk j and a duration t per phase): the state
at time t after the start is the phase's start state integrated with its jerk over the time
into the phase (constant jerk: p + t v + t^2 a / 2 + t^3 j / 6, v + t a + t^2 j / 2,
a + t j; the same expressions, in the same order, as ruckig's ``integrate``). An axis whose
start state is beyond its limits first follows a two-phase braking profile (``brake``:
duration, t, j, a, v, p), and its seven phases begin after it. After an axis' last phase it
rests at its final state (constant acceleration from there, as ruckig does: zero for our
targets, which end at rest). A profile with a post-trajectory acceleration phase (``accel``,
a target state beyond the limits) is not one of ours and is refused (ValueError).

The table's row per axis (:data:`ROW`): brake duration; brake t, j, a, v, p (2 each);
the 7 phases' cumulative end times (ruckig's t_sum); j (7); a, v, p (8 each: the 7 phases'
start states and the final one).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from puma560_dynamics.rotations import path_state_into

__all__ = ['JerkProfile', 'ROW', 'sample_axes_into', 'path_sample_into']

PHASES = 7
# offsets into one axis' row
_BD, _BT, _BJ, _BA, _BV, _BP = 0, 1, 3, 5, 7, 9
_TS, _J, _A, _V, _P = 11, 18, 25, 33, 41
ROW = 49


@njit(cache=True)
def _axis(row, t):
    """(p, v, a) of one axis' row at t [s] from the profile's start (module docstring)."""
    if row[_BD] > 0.0:
        if t < row[_BD]:
            i = 0 if t < row[_BT] else 1
            if i > 0:
                t -= row[_BT]
            p0, v0, a0, j = row[_BP + i], row[_BV + i], row[_BA + i], row[_BJ + i]
            return (p0 + t * (v0 + t * (a0 / 2 + t * j / 6)), v0 + t * (a0 + t * j / 2),
                    a0 + t * j)  # fmt: skip
        t -= row[_BD]
    end = row[_TS + PHASES - 1]
    if t >= end:
        t -= end
        p0, v0, a0 = row[_P + PHASES], row[_V + PHASES], row[_A + PHASES]
        return p0 + t * (v0 + t * (a0 / 2)), v0 + t * a0, a0
    i = 0
    while row[_TS + i] <= t:  # the first phase ending after t (ruckig's upper_bound)
        i += 1
    if i > 0:
        t -= row[_TS + i - 1]
    p0, v0, a0, j = row[_P + i], row[_V + i], row[_A + i], row[_J + i]
    return p0 + t * (v0 + t * (a0 / 2 + t * j / 6)), v0 + t * (a0 + t * j / 2), a0 + t * j


@njit(cache=True)
def sample_axes_into(table, t, y, yd, ydd):
    """The axes' position, rate and acceleration at t [s] from the start into y, yd, ydd."""
    for k in range(table.shape[0]):
        y[k], yd[k], ydd[k] = _axis(table[k], t)


@njit(cache=True)
def path_sample_into(table, t, p0, q0, Qp, Qo, out):
    """The tool frame's state (:func:`~puma560_dynamics.rotations.path_state_into`, out (19,))
    at t [s] after the start of the path axes' profile ``table`` (6, ROW)."""
    y = np.empty(6)
    yd = np.empty(6)
    ydd = np.empty(6)
    sample_axes_into(table, t, y, yd, ydd)
    path_state_into(y, yd, ydd, p0, q0, Qp, Qo, out)


class JerkProfile:
    """
    A jerk-limited profile of n axes (module docstring): ``table`` (n, :data:`ROW`) float64,
    ``duration`` [s]. :meth:`from_ruckig` copies a ruckig Trajectory; :meth:`at_time` samples.
    Plain values: a planning process sends it in its PathPlan (pickled: the table and the
    duration).
    """

    __slots__ = ('table', 'duration')

    def __init__(self, table, duration: float):
        table = np.ascontiguousarray(table, dtype=float)
        if table.ndim != 2 or table.shape[1] != ROW or not np.isfinite(table).all():
            raise ValueError(f'a profile table is (n, {ROW}) finite values, got shape '
                             f'{table.shape}')  # fmt: skip
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ValueError(f'a profile duration is finite and >= 0, got {duration}')
        self.table = table
        self.duration = float(duration)

    @classmethod
    def from_ruckig(cls, trajectory) -> JerkProfile:
        """The profile of a ruckig Trajectory of one section (no intermediate waypoints)."""
        sections = trajectory.profiles
        if len(sections) != 1:
            raise ValueError(f'a profile of one section was expected, got {len(sections)}')
        rows = []
        for k, p in enumerate(sections[0]):
            if p.accel.duration > 0.0:
                raise ValueError(f'axis {k + 1}: a post-trajectory acceleration phase (a target '
                                 'state beyond the limits) is not supported')  # fmt: skip
            b = p.brake
            rows.append([b.duration, *b.t, *b.j, *b.a, *b.v, *b.p, *np.cumsum(p.t), *p.j,
                         *p.a, *p.v, *p.p])  # fmt: skip
        return cls(np.array(rows), trajectory.duration)

    def at_time(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, rate, acceleration) (n,) each at t [s] from the start."""
        n = self.table.shape[0]
        y, yd, ydd = np.empty(n), np.empty(n), np.empty(n)
        sample_axes_into(self.table, float(t), y, yd, ydd)
        return y, yd, ydd
