"""
The servo without ROS: its policies and its compiled period, which ``servo_node`` wraps.

    core = ServoCore(ServoConfig(...), log=Log(info, warn, error), clock=time.monotonic)
    core.accept_state(msg) / core.accept_state_values(q, qd, stamp_ns)   # every joint state
    core.accept_terms(msg) / core.take_terms(terms)                     # dynamics_terms
    core.accept_goal(joint_names, points)                               # joint_trajectory
    command = core.step()        # the period: (6,) [N m], or None when not controlling
    command = core.watch()       # steady-clock check for lost states: a hold, or None

Each period (:meth:`ServoCore.step`):

1. reference (q_d, qd_d, qdd_d) sampled from the active trajectory at the stamp of the
   latest joint state;
2. configuration terms A, B, C, g: the newest received (computed at a slower rate: the
   paper's Table 2 decomposition), or, with ``local_model``, evaluated here every period.
   Terms older than ``stale_terms_s`` (the configuration node stopped, or lags) are stale:
   the servo says so once and evaluates the model itself until fresh terms return;
3. Gamma = A (qdd_d + Kv e' + Kp e) + B [qd qd] + C [qd^2] + g (computed torque), or the
   baselines pd_gravity (Kp' e + Kv' e' + g) and pd (Kp' e + Kv' e'), plus the friction
   feedforward, saturated and quantized to the D/A: one compiled call
   (:func:`kernels.servo_command`, the formulas of :mod:`control_law` and :mod:`dac`).

Policies (the node's docstring tells them from the outside):

- **Start and restart**: the reference starts from the first measured state
  (:func:`trajectory.reference_from_state`): e = 0, e' = 0 at the first period.
- **Goals** replace the active one from the current reference state (q, qd, qdd
  continuous); a bad goal is rejected with its reason and changes nothing; a goal faster
  than the limits is stretched and logged.
- **Stale terms**: local evaluation until fresh ones return; each stale episode logged once
  with its return, short flapping episodes only counted.
- **Non-finite torque** (finite but absurd inputs overflowing): never sent; the local
  model's torque instead, and if even that is not finite the gravity torque at q.
- **Lost joint states** (:meth:`watch`, steady clock): after ``state_timeout_s`` without a
  valid state, the gravity torque at the last q for ``hold_gravity_s``, then zero once, then
  silence (so the arm's brakes engage); goals are refused meanwhile. When states return,
  the goal is dropped and the reference restarts from the measured state.

Incoming data is validated once, at the entry (:class:`state_input.JointStateInput`,
:func:`terms_msg.unpack_terms`, :func:`trajectory.validate_goal`); the compiled period
trusts what it is given.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from puma560_dynamics import ExplicitModel

from . import kernels
from .control_law import ControlLaw, gains_from_bandwidth
from .dac import DAC
from .state_input import Decimator, JointStateInput
from .terms_msg import DynamicsTerms, check_terms, unpack_terms
from .trajectory import (
    GoalRejected,
    JointLimits,
    Trajectory,
    TrajectoryPoint,
    reference_from_state,
    validate_goal,
)
from .validation import RejectionLog

__all__ = ['Log', 'ServoConfig', 'ServoCore', 'StepRecord', 'points_of']


class Log(NamedTuple):
    """Where the core's messages go: three callables taking the text (a node's logger)."""

    info: Callable[[str], object]
    warn: Callable[[str], object]
    error: Callable[[str], object]


@dataclass
class ServoConfig:
    """Everything the servo is configured with (servo_node's parameters, in SI units)."""

    names: Sequence[str]
    limits: JointLimits
    mode: str = 'computed_torque'
    natural_frequency: Sequence[float] = (25.0, 25.0, 25.0, 40.0, 40.0, 40.0)  # [rad/s]
    damping: Sequence[float] = (1.0,) * 6
    nominal_configuration: Sequence[float] = (0.0,) * 6  # [rad], A's diagonal -> PD gains
    variant: str = 'full'
    constants: object = 'table_a3'  # 'table_a3' | 'measured' | a Constants
    local_model: bool = False
    stale_terms_s: float = 0.02
    period_s: float = 0.001
    state_timeout_s: float = 0.5
    hold_gravity_s: float = 1.0
    max_torque: Sequence[float] | None = None  # [N m], Table 7 if None
    dac_bits: int = 12
    dac_enabled: bool = True
    friction: tuple | None = None  # (coulomb (6,) [N m], viscous (6,) [N m s/rad], v_s [rad/s])
    max_points: int = 1000


class StepRecord(NamedTuple):
    """One period, kept when :attr:`ServoCore.record` is a list: t [s], q, qd, q_ref, qd_ref,
    qdd_ref, command (6,) each."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    command: np.ndarray


class _Points(Sequence):
    """A JointTrajectory's points as plain data, converted only when read, so that an
    oversized goal is rejected on its length alone."""

    def __init__(self, points):
        self._points = points

    def __len__(self):
        return len(self._points)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        pt = self._points[k]
        t = pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec
        return TrajectoryPoint(list(pt.positions), list(pt.velocities),
                               list(pt.accelerations), t)  # fmt: skip


def points_of(msg_points) -> Sequence:
    """trajectory_msgs/JointTrajectoryPoint[] as the plain points validate_goal takes."""
    return _Points(msg_points)


class ServoCore:
    """The servo's state and policies (module docstring); no ROS."""

    def __init__(self, config: ServoConfig, log: Log, clock: Callable[[], float] = time.monotonic):
        c = config
        self.config = c
        self.log = log
        self.clock = clock
        self.names = list(c.names)
        self.limits = c.limits
        self.model = ExplicitModel(c.variant, c.constants)
        kp, kv = gains_from_bandwidth(c.natural_frequency, c.damping)
        a_nom = np.diag(self.model.A(np.asarray(c.nominal_configuration, dtype=float))).copy()
        self.law = ControlLaw(c.mode, kp, kv, a_nom)
        self.dac = DAC(c.max_torque if c.max_torque is not None else DAC().max_torque,
                       c.dac_bits, c.dac_enabled)  # fmt: skip
        self.friction = c.friction
        self.local_model = c.local_model
        self.stale_after = c.stale_terms_s
        self.state_timeout = c.state_timeout_s
        self.hold_gravity = c.hold_gravity_s
        self.max_points = c.max_points
        self.state = JointStateInput(self.names, restart_after_s=self.state_timeout, clock=clock)
        self.rejections = RejectionLog(log.warn, clock=clock)
        self.schedule = Decimator(c.period_s)
        self.lost_since: float | None = None  # steady time states were declared lost
        self.released = False  # states lost and hold_gravity_s over: zero sent, silent
        self._hold_command: np.ndarray | None = None
        self.terms: DynamicsTerms | None = None
        self.traj: Trajectory | None = None
        self.ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # last period's
        self.record: list[StepRecord] | None = None  # a list: keep every period (tests)
        self._stale = False
        self._stale_logged = False
        self._stale_unlogged = 0
        self._fresh_since: float | None = None
        self._nonfinite_logged_at = -np.inf
        self.stats = {'periods': 0, 'saturated': 0, 'local_evaluations': 0, 'goals': 0,
                      'rejected_goals': 0, 'rejected_terms': 0, 'rejected_states': 0,
                      'stale_events': 0, 'stretched_goals': 0, 'state_lost_events': 0,
                      'hold_commands': 0, 'aborted_goals': 0, 'nonfinite_torques': 0,
                      'stops_beyond_limits': 0}  # fmt: skip
        # the compiled period's constant arguments and output buffers
        law, dac = self.law, self.dac
        zeros = np.zeros(6)
        self._mode = kernels.MODE_CODES[law.mode]
        self._gains = (law.kp, law.kv,
                       law.kp_joint if law.kp_joint is not None else zeros,
                       law.kv_joint if law.kv_joint is not None else zeros)  # fmt: skip
        fr = self.friction
        self._friction = ((True, np.asarray(fr[0], dtype=float), np.asarray(fr[1], dtype=float),
                           float(fr[2])) if fr is not None else (False, zeros, zeros, 1.0))
        self._dac = (dac.max_torque, dac.lsb, float(dac.code_min), float(dac.code_max),
                     dac.enabled)  # fmt: skip
        self._no_terms = (np.zeros((6, 6)), np.zeros((6, 15)), np.zeros((6, 6)), zeros)
        self._tau = np.empty(6)
        self._command = np.empty(6)
        self.model.terms(zeros)  # compile before the first period
        self._torque(self._no_terms, zeros, zeros, (zeros, zeros, zeros))

    # -- inputs ------------------------------------------------------------------------
    def accept_state(self, msg) -> bool:
        """A sensor_msgs/JointState-like message (complete checks); False if rejected."""
        before = self._before_state()
        reason = self.state.accept(msg)
        return self._after_state(before, reason)

    def accept_state_values(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int) -> bool:
        """A state already known to be well formed, finite and in model order (the fast
        reader, or the arm in the same process): only the stamp order is checked."""
        before = self._before_state()
        reason = self.state.accept_values(q, qd, stamp_ns)
        return self._after_state(before, reason)

    def _before_state(self):
        return self.state.restarts, self.state.stamp, self.state.accepted_at

    def _after_state(self, before, reason: str | None) -> bool:
        if reason:
            self.stats['rejected_states'] += 1
            self.rejections.reject('joint_states', reason)
            return False
        restarts, last_stamp, last_wall = before
        if self.traj is None:
            self._set_traj(reference_from_state(self.state.q, self.state.qd, self.state.stamp,
                                                self.limits))  # fmt: skip
        elif self.lost_since is not None or self.state.restarts != restarts:
            self._resume(last_stamp, self.state.accepted_at - last_wall,
                         self.state.restarts != restarts)  # fmt: skip
        return True

    def due(self) -> bool:
        """Whether the latest state is due for a period (at most one per ``period_s`` of
        stamps: the ``trigger: joint_state`` schedule)."""
        return self.schedule.due(self.state.stamp)

    def accept_terms(self, msg) -> bool:
        """A dynamics_terms message (layout and values checked); False if rejected."""
        try:
            self.terms = unpack_terms(msg)
        except ValueError as exc:
            self.stats['rejected_terms'] += 1
            self.rejections.reject('dynamics_terms', str(exc), '; keeping the previous terms')
            return False
        return True

    def take_terms(self, terms: DynamicsTerms) -> bool:
        """Terms from a configuration node in this process: checked as a message would be."""
        try:
            check_terms(terms.A, terms.B, terms.C, terms.g, terms.q, terms.stamp)
        except ValueError as exc:
            self.stats['rejected_terms'] += 1
            self.rejections.reject('dynamics_terms', str(exc), '; keeping the previous terms')
            return False
        self.terms = terms
        return True

    def accept_goal(self, joint_names, points) -> bool:
        """A joint_trajectory goal: names and plain points (:func:`points_of`)."""
        try:
            if not self.state.valid:
                raise GoalRejected('no joint state received yet')
            if self.lost_since is not None:
                raise GoalRejected('joint_states lost: no goal until they return')
            goal = validate_goal(list(joint_names), points, self.names, self.limits,
                                 self.max_points)  # fmt: skip
            t = self.state.stamp
            traj = Trajectory.from_goal(goal, t, self.traj.sample(t), self.limits)
        except ValueError as exc:  # GoalRejected, or a start state from_goal refuses
            self.stats['rejected_goals'] += 1
            self.rejections.reject('goal', str(exc))
            return False
        self.traj = traj
        self.stats['goals'] += 1
        self.log.info(f'goal accepted: {len(goal.times)} point(s), ends at '
                      f'{traj.end_time - t:.3f} s from now')  # fmt: skip
        if traj.stretched:
            self.stats['stretched_goals'] += 1
            late = traj.end_time - t - goal.times[-1]
            shown = ', '.join(f'{k}: {gap:.3f} s -> {actual:.3f} s'
                              for k, gap, actual in traj.stretched[:5])  # fmt: skip
            more = f' (+{len(traj.stretched) - 5} more)' if len(traj.stretched) > 5 else ''
            self.log.warn(
                f'goal timing stretched: {len(traj.stretched)} of {len(goal.times)} '
                f'segment(s) too short for the velocity/acceleration/jerk limits (segment '
                f'{shown}{more}); the goal ends {late:.3f} s later than requested')
        return True

    def _set_traj(self, traj: Trajectory) -> None:
        self.traj = traj
        if traj.beyond_limits:
            self.stats['stops_beyond_limits'] += 1
            self.log.warn('the measured velocity cannot be stopped within the position limits '
                          f'(acceleration and jerk limits): the stop ends at '
                          f'{np.round(traj.final_position, 4).tolist()} rad')  # fmt: skip

    def set_model(self, model: ExplicitModel) -> None:
        """Use ``model`` for local evaluation from the next period on (a payload changed
        it); the PD baselines keep the gains they started with."""
        model.terms(np.zeros(6))  # compiled and finite before it is swapped in
        self.model = model

    # -- lost joint states ---------------------------------------------------------------
    def watch(self, now: float | None = None) -> np.ndarray | None:
        """Steady-clock check for lost joint states (module docstring): the command to
        send now (a gravity hold, or zero once), or None."""
        if not self.state.valid or self.released:
            return None
        now = self.clock() if now is None else now
        if self.lost_since is None:
            age = self.state.age(now)
            if age <= self.state_timeout:
                return None
            self.lost_since = now
            self.stats['state_lost_events'] += 1
            self._hold_command = self.dac.quantize(self.model.g(self.state.q)).command
            self.log.error(
                f'no valid joint_states for {age:.3f} s (last stamped {self.state.stamp:.3f} '
                f's): holding the gravity torque at the last measured q for '
                f'{self.hold_gravity:g} s, then zero torque')
        if now - self.lost_since < self.hold_gravity:
            self.stats['hold_commands'] += 1
            return self._hold_command
        self.released = True
        self.log.error(f'joint_states still lost after {self.hold_gravity:g} s of gravity '
                       'hold: zero torque commanded, no further commands until they return')
        return np.zeros(6)

    def _resume(self, last_stamp: float, outage: float, restarted: bool) -> None:
        """Valid states again after an outage or a stream restart: start over from them.
        last_stamp: stamp of the last state before [s]; outage: steady time since it [s]."""
        aborted = not self.traj.done(last_stamp)
        self.stats['aborted_goals'] += int(aborted)
        self.lost_since = None
        self.released = False
        self._set_traj(reference_from_state(self.state.q, self.state.qd, self.state.stamp,
                                            self.limits))  # fmt: skip
        self.schedule.reset()
        why = ('joint_states restarted (an older stamp after the outage)' if restarted
               else 'joint_states back')  # fmt: skip
        self.log.warn(f'{why} after {outage:.3f} s without a valid state: resuming from the '
                      'measured state' + ('; the active goal is dropped' if aborted else ''))

    # -- the period --------------------------------------------------------------------
    def current_terms(self, q: np.ndarray, t: float):
        """
        (A, B, C, g) for this period: received, or evaluated here (module docstring).

        Each stale episode is logged once, with its return; episodes that follow a fresh
        spell shorter than 0.5 s (of state time: terms flapping on a loaded machine) are
        only counted, and the count is reported with the next logged one.
        """
        if not self.local_model:
            # terms stamped ahead of the state by more than the same margin are not trusted
            fresh = self.terms is not None and abs(t - self.terms.stamp) <= self.stale_after
            if fresh:
                if self._stale:
                    self._stale = False
                    self._fresh_since = t
                    if self._stale_logged:
                        self.log.info('fresh dynamics_terms again: using them')
                tr = self.terms
                return tr.A, tr.B, tr.C, tr.g
            if not self._stale:
                self._stale = True
                self.stats['stale_events'] += 1
                self._stale_logged = self._fresh_since is None or t - self._fresh_since >= 0.5
                if self._stale_logged:
                    if self.terms is None:
                        age = 'none received'
                    elif self.terms.stamp > t:
                        age = f'stamped {self.terms.stamp - t:.3f} s ahead of the joint state'
                    else:
                        age = f'{t - self.terms.stamp:.3f} s old'
                    flaps = (f' ({self._stale_unlogged} short episodes since the last report)'
                             if self._stale_unlogged else '')  # fmt: skip
                    self._stale_unlogged = 0
                    self.log.warn(f'dynamics_terms stale ({age}): evaluating the model '
                                  f'locally until fresh terms return{flaps}')  # fmt: skip
                else:
                    self._stale_unlogged += 1
        self.stats['local_evaluations'] += 1
        return self.model.terms(q)

    def _torque(self, terms, q, qd, ref) -> int:
        """The compiled period into self._tau / self._command; its status code."""
        A, B, C, g = terms
        return kernels.servo_command(self._mode, A, B, C, g, q, qd, ref[0], ref[1], ref[2],
                                     *self._gains, *self._friction, *self._dac, self._tau,
                                     self._command)  # fmt: skip

    def step(self) -> np.ndarray | None:
        """
        The period for the latest state: the command (6,) [N m] (a buffer the next period
        overwrites: send or copy it), or None when not controlling (no state yet, or states
        lost). Always a finite D/A value (module docstring).
        """
        if not self.state.valid or self.lost_since is not None:
            return None
        q, qd, t = self.state.q, self.state.qd, self.state.stamp
        ref = self.traj.sample(t)
        terms = self._no_terms if self.law.mode == 'pd' else self.current_terms(q, t)
        status = self._torque(terms, q, qd, ref)
        if status < 0:
            status = self._nonfinite(terms, q, qd, t, ref)
        self.stats['periods'] += 1
        self.stats['saturated'] += status
        self.ref = ref
        if self.record is not None:
            self.record.append(StepRecord(t, q, qd, ref[0], ref[1], ref[2], self._command.copy()))
        return self._command

    def _nonfinite(self, terms, q, qd, t, ref) -> int:
        self.stats['nonfinite_torques'] += 1
        status = -1
        if self.law.mode != 'pd' and not self.local_model:
            status = self._torque(self.model.terms(q), q, qd, ref)
        if status >= 0:
            what = 'the local model'
        else:
            what = 'the gravity torque at q'
            status = int(kernels.dac_command(self.model.g(q), *self._dac, self._command))
        now = self.clock()
        if now - self._nonfinite_logged_at >= 1.0:
            self._nonfinite_logged_at = now
            self.log.error(f'non-finite torque at t = {t:.3f} s (absurd terms or state); '
                           f'commanding {what} instead')  # fmt: skip
        return status

    def status_line(self) -> str:
        s = self.stats
        return (f'periods {s["periods"]}, saturated {s["saturated"]}, local evaluations '
                f'{s["local_evaluations"]}, goals {s["goals"]} (+{s["rejected_goals"]} '
                f'rejected), rejected joint_states {s["rejected_states"]}, dynamics_terms '
                f'{s["rejected_terms"]}')  # fmt: skip
