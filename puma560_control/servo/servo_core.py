"""
The servo without ROS: its policies and its compiled period, which ``servo_node`` wraps.

    core = ServoCore(ServoConfig(...), log=Log(info, warn, error), clock=time.monotonic)
    core.accept_state(msg) / core.accept_state_values(q, qd, stamp_ns)   # every joint state
    core.accept_terms(msg) / core.accept_terms_data(data)               # dynamics_terms
    core.take_terms(terms)                                              # (in one process)
    core.accept_goal(joint_names, points)                               # joint_trajectory
    core.accept_pose(position, orientation, frame_id)                   # target_pose
    command = core.step()        # the period: (6,) [N m], or None when not controlling
    command = core.watch()       # steady-clock check for lost states: a hold, or None

One active reference (``core.traj``): a joint :class:`~.trajectory.Trajectory` or a
:class:`~.cartesian.CartesianTrajectory` of the tool frame. Each period with a joint
reference (:meth:`ServoCore.step`):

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

Each period with a Cartesian reference (``cartesian_tracking: operational``, the default):

1. reference (pose, twist, its rate) sampled from the Cartesian trajectory at the stamp;
2. B, C, g as above, and the task terms J, Lambda_delta, D, E, Jbar (:mod:`task_terms`,
   computed by the configuration node at its rate from the same explicit model), or
   evaluated here (:func:`puma560_dynamics.operational.task_terms`) when ``task_terms`` are
   stale or ``local_model`` is set;
3. Khatib's operational-space law evaluated as Gamma = J^T Lambda_delta (xdd_d + Kv edot +
   Kp e - Jd qd) + B [qd qd] + C [qd^2] + g (:mod:`puma560_dynamics.operational`; x = FK(q)
   fresh every period), plus the friction feedforward on qd_ref = Jbar xd_d, saturated and
   quantized: one compiled call (:func:`kernels.cartesian_period`). The period's joint
   reference (``ref``, the record, ``~/reference``) is then the joint image of the Cartesian
   one: q + Jbar e, Jbar xd_d, Jbar (xdd_d - Jd qd).

With ``cartesian_tracking: joint`` (the baseline) the Cartesian reference is solved by IK on
the path's branch every period (q_d; qd_d = J^-1 xd_d; qdd_d = J^-1 (xdd_d - Jd qd_d)) and
followed by the joint law of ``mode`` (the joint period above).

Policies (the node's docstring tells them from the outside):

- **Start and restart**: the reference starts from the first measured state
  (:func:`trajectory.reference_from_state`): e = 0, e' = 0 at the first period.
- **Goals** replace the active one from the current reference state (q, qd, qdd
  continuous); a bad goal is rejected with its reason and changes nothing; a goal faster
  than the limits is stretched and logged. Joint goals and Cartesian targets replace each
  other the same way, the state converted between the two kinds
  (:func:`~.cartesian.joint_to_cartesian`, :func:`~.cartesian.cartesian_to_joint` on the
  path's IK branch): a target is planned from the active reference's pose, twist and its
  rate, a joint goal from the joint state of the active Cartesian reference. Streamed
  targets are a sequence of such replacements. A Cartesian motion ends holding its pose.
  Targets are validated and planned by :class:`~.cartesian.CartesianPlanner` (reasons in
  :data:`~.cartesian.REASONS`).
- **Stale terms**: local evaluation until fresh ones return; each stale episode logged once
  with its return, short flapping episodes only counted. The same, separately, for the
  ``task_terms`` while a Cartesian reference is active.
- **Non-finite torque** (finite but absurd inputs overflowing): never sent; the local
  model's torque instead, and if even that is not finite the gravity torque at q.
- **Lost joint states** (:meth:`watch`, steady clock): after ``state_timeout_s`` without a
  valid state, the gravity torque at the last q for ``hold_gravity_s``, then zero once, then
  silence (so the arm's brakes engage); goals are refused meanwhile. When states return,
  the goal (joint or Cartesian) is dropped and the reference restarts from the measured
  state, in joint space (a jerk-limited stop, then a hold: at rest, the measured pose).

The pieces, each tested alone (docs/SERVO.md): :class:`~.reference.ActiveReference` (the
active reference and the joint <-> Cartesian switching), :class:`~.terms_policy.TermsPolicy`
(received or local terms), :class:`~.lost_state.LostStatePolicy` (state timeout, gravity
hold, zero, silence), :class:`~.period.CompiledPeriod` (law + D/A in one kernel call, the
non-finite fallbacks) and :class:`~.servo_stats.ServoStats` (the counters); this module
composes them.

Incoming data is validated once, at the entry (:class:`state_input.JointStateInput`,
:func:`terms_msg.parse` (task blocks included) with a check that the task terms were
computed for this servo's tool offset and damping schedule (the source they carry),
:func:`trajectory.validate_goal`, :func:`cartesian.validate_pose` and the planner's path
checks); the compiled period trusts what it is given.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from puma560_control.servo.cartesian_law import CARTESIAN_DAMPING, CARTESIAN_WN, cartesian_gains
from puma560_control.servo.cartesian_trajectory import (
    BASE_FRAME,
    CARTESIAN_LIMITS,
    QUATERNION_TOLERANCE,
    CartesianLimits,
    CartesianPlanner,
    CartesianTrajectory,
    PoseRejected,
    PoseTarget,
    cartesian_to_joint,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.servo.control_law import ControlLaw, gains_from_bandwidth
from puma560_control.servo.dac import DAC
from puma560_control.servo.lost_state import LostStatePolicy
from puma560_control.servo.period import CompiledPeriod
from puma560_control.servo.plan_handover import PlanHandover, ReadyPlan
from puma560_control.servo.plan_worker import PlanWorker, PlanWorkerLost
from puma560_control.servo.reference import ActiveReference, points_of
from puma560_control.servo.servo_stats import ServoStats
from puma560_control.servo.state_input import Decimator, JointStateInput
from puma560_control.servo.terms_policy import TermsPolicy
from puma560_control.servo.trajectory import (
    Goal,
    JointLimits,
    Trajectory,
    validate_goal,
)
from puma560_control.servo.validation import RejectionLog
from puma560_control.wire import task_terms as task_msg
from puma560_control.wire.terms_msg import DynamicsTerms, parse, terms_data
from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import (
    DAMPING_ONSET,
    MAX_DAMPING,
    REJECT_THRESHOLDS,
    SingularityThresholds,
    TaskTerms,
)
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['Log', 'ServoConfig', 'ServoCore', 'StepRecord', 'points_of', 'TRACKING', 'PLANNING']

TRACKING = ('operational', 'joint')  # how a Cartesian reference is followed
PLANNING = ('inline', 'thread')  # where targets and long goals are planned
# the longest wait of the planning thread for the end of a period before its Python
# (PlanHandover.await_window): five periods at 1 kHz, well inside plan_lead_s [s]
WINDOW_TIMEOUT_S = 0.005
# a configuration far from every singularity, to compile the Cartesian period at start-up
_WARM_Q = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])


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
    # Cartesian targets and the operational-space law (docs/OPERATIONAL_SPACE.md)
    cartesian_tracking: str = 'operational'  # | 'joint' (IK every period, then `mode`)
    cartesian_natural_frequency: Sequence[float] = CARTESIAN_WN  # [rad/s] x y z rx ry rz
    cartesian_damping: Sequence[float] = CARTESIAN_DAMPING
    cartesian_limits: CartesianLimits = CARTESIAN_LIMITS
    singularity_reject: Sequence[float] = REJECT_THRESHOLDS  # wrist, elbow, shoulder [m]
    damping_onset: Sequence[float] = DAMPING_ONSET  # as the configuration node's
    max_damping: float = MAX_DAMPING  # as the configuration node's
    path_check_dt: float = 0.01  # [s]
    max_replans: int = 4
    target_frames: Sequence[str] = (BASE_FRAME,)
    quaternion_tolerance: float = QUATERNION_TOLERANCE
    tool: np.ndarray | None = None  # (4, 4) T_6t [m], None: frame 6 at the wrist centre
    # planning off the loop (plan_handover): 'inline' plans in the caller and swaps at once
    # (lockstep: deterministic); 'thread': a planning thread calls plan_next()
    planning: str = 'inline'
    plan_lead_s: float = 0.02  # [s] of state time from a request to its plan's swap
    plan_inline_points: int = 4  # joint goals up to this many points are planned inline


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


def _thresholds(values, name: str, strictly_positive: bool) -> SingularityThresholds:
    try:
        th = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be 3 numbers (wrist, elbow, shoulder)') from None
    if th.shape != (3,) or not np.isfinite(th).all() or np.any(th < 0.0) or (
            strictly_positive and np.any(th <= 0.0)):  # fmt: skip
        raise ValueError(f'{name} must be 3 finite values {">" if strictly_positive else ">="} '
                         f'0 (wrist, elbow, shoulder), got {th.tolist()}')  # fmt: skip
    return SingularityThresholds(*(float(x) for x in th))


def _tracking(value: str) -> str:
    if value not in TRACKING:
        raise ValueError(f'cartesian_tracking must be one of {TRACKING}, got {value!r}')
    return value


def _max_damping(value: float) -> float:
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f'max_damping must be finite and >= 0, got {value}')
    return float(value)


def _of(piece: str, name: str, doc: str, settable: bool = False) -> property:
    """An attribute of the core that is a piece's (``core.<piece>.<name>``)."""

    def get(self):
        return getattr(getattr(self, piece), name)

    def put(self, value):
        setattr(getattr(self, piece), name, value)

    return property(get, put if settable else None, doc=doc)


class ServoCore:
    """The servo's state and policies (module docstring), composed of its pieces; no ROS."""

    def __init__(self, config: ServoConfig, log: Log, clock: Callable[[], float] = time.monotonic):
        c = config
        self.config = c
        self.log = log
        self.clock = clock
        self.names = list(c.names)
        self.limits = c.limits
        model = ExplicitModel(c.variant, c.constants)
        kp, kv = gains_from_bandwidth(c.natural_frequency, c.damping)
        a_nom = np.diag(model.A(np.asarray(c.nominal_configuration, dtype=float))).copy()
        self.law = ControlLaw(c.mode, kp, kv, a_nom)
        self.dac = DAC(c.max_torque if c.max_torque is not None else DAC().max_torque,
                       c.dac_bits, c.dac_enabled)  # fmt: skip
        self.friction = c.friction
        self.state_timeout = c.state_timeout_s
        self.hold_gravity = c.hold_gravity_s
        self.max_points = c.max_points
        self.state = JointStateInput(self.names, restart_after_s=self.state_timeout, clock=clock)
        self.rejections = RejectionLog(log.warn, clock=clock)
        self.schedule = Decimator(c.period_s)
        self.record: list[StepRecord] | None = None  # a list: keep every period (tests)
        self.stats = ServoStats()
        self.tracking = _tracking(c.cartesian_tracking)
        self.kin = ToolKinematics(tool=c.tool)
        self.onset = _thresholds(c.damping_onset, 'damping_onset', True)
        self.max_damping = _max_damping(c.max_damping)
        self.planner = CartesianPlanner(
            self.kin, c.cartesian_limits, c.limits,
            _thresholds(c.singularity_reject, 'singularity_reject', False), c.path_check_dt,
            c.max_replans)  # fmt: skip
        self.target_frames = tuple(c.target_frames)
        self.quaternion_tolerance = float(c.quaternion_tolerance)
        # the pieces
        self.terms_policy = TermsPolicy(model, self.kin, self.onset, self.max_damping,
                                        c.local_model, c.stale_terms_s, log, self.stats,
                                        self.rejections)  # fmt: skip
        self.lost = LostStatePolicy(
            self.state, self.state_timeout, self.hold_gravity,
            lambda q: self.dac.quantize(self.model.g(q)).command, log, self.stats, clock)
        self.reference = ActiveReference(self.kin, self.limits, self.planner, log, self.stats)
        self.period = CompiledPeriod(self.law, self.dac, self.friction,
                                     cartesian_gains(c.cartesian_natural_frequency,
                                                     c.cartesian_damping), self.kin)  # fmt: skip
        if c.planning not in PLANNING:
            raise ValueError(f'planning must be one of {PLANNING}, got {c.planning!r}')
        if not (math.isfinite(c.plan_lead_s) and c.plan_lead_s > 0.0):
            raise ValueError(f'plan_lead_s must be finite and > 0, got {c.plan_lead_s}')
        self.deferred = c.planning == 'thread'
        self.plan_lead = float(c.plan_lead_s)
        self.plan_inline_points = int(c.plan_inline_points)
        self.handover = PlanHandover()
        self.worker: PlanWorker | None = None  # a planning process (start_worker), if any
        self._last_t = -math.inf  # the stamp of the last period [s]
        self._plan_s = 0.0  # wall time the last plan took [s]
        self._swap_lines: list = []  # the log lines of the last swap (the planning thread's)
        self.plan_seq = 0  # references planned from a goal or target and taken so far
        # (seq, cartesian 0/1, start [s], end [s]) of the last one taken: servo_node's ~/plan
        self.plan_info: tuple[int, int, float, float] | None = None
        self.task_used: TaskTerms | None = None  # those of the last Cartesian period
        self.saturated = False  # the last period's D/A saturated
        _warm_model(model)  # compile before the first period
        _warm_cartesian(self)

    # What a run-time parameter change replaces (servo_node's dynamic parameters): the law,
    # its gains and limits, thresholds, the compiled period's packed constants; never the
    # state, the reference, the terms, the model (with its payload) or the statistics.
    RECONFIGURED = ('config', 'limits', 'law', 'dac', 'friction', 'state_timeout',
                    'hold_gravity', 'max_points', 'planner', 'target_frames',
                    'quaternion_tolerance', 'period')

    def adopt(self, other: ServoCore) -> None:
        """Take the configuration of ``other`` (a core built from the new
        :class:`ServoConfig`, which validated it) between two periods: the active motion
        goes on under the new law and gains; new limits apply from the next goal."""
        for name in self.RECONFIGURED:
            setattr(self, name, getattr(other, name))
        self.stale_after = other.stale_after
        self.lost.timeout, self.lost.hold = self.state_timeout, self.hold_gravity
        self.reference.limits, self.reference.planner = self.limits, self.planner
        self.state.restart_after_s = self.state_timeout

    # -- the pieces' state, as attributes (the node, the harness and the tests read them)
    model = _of('terms_policy', 'model', 'The local model (ExplicitModel): set_model swaps it.')
    terms = _of('terms_policy', 'terms', 'The newest received DynamicsTerms, or None.')
    task = _of('terms_policy', 'task', 'The newest received TaskTerms, or None.')
    task_stamp = _of('terms_policy', 'task_stamp', 'Their stamp [s], or None.')
    local_model = _of('terms_policy', 'local_model', 'Evaluate the terms here every period.',
                      settable=True)  # fmt: skip
    stale_after = _of('terms_policy', 'stale_after', 'Terms further than this [s] from the '
                      "state's stamp are stale.", settable=True)  # fmt: skip
    lost_since = _of('lost', 'lost_since', 'Steady time [s] the states were declared lost.')
    released = _of('lost', 'released', 'States lost and hold_gravity_s over: zero sent.')
    traj = _of('reference', 'traj', 'The active reference.', settable=True)
    cartesian = _of('reference', 'cartesian', 'Whether the active reference is Cartesian.')
    ref = _of('reference', 'ref', "The last period's joint reference (q_d, qd_d, qdd_d).")
    cartesian_error = _of('period', 'cartesian_error', '(e, edot) (12,) of the last '
                          'operational period.')  # fmt: skip
    torque = _of('period', 'tau', "The last period's torque before saturation and the D/A "
                 '(6,) [N m] (a buffer).')  # fmt: skip

    def joint_start(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) of the active reference at t [s], a Cartesian one's by IK nearest the
        measured q (:meth:`ActiveReference.joint_start`)."""
        return self.reference.joint_start(t, self.state.q)

    def cartesian_start(self, t: float):
        """(CartesianState, q) of the active reference at t [s]
        (:meth:`ActiveReference.cartesian_start`)."""
        return self.reference.cartesian_start(t, self.state.q)

    def set_model(self, model: ExplicitModel) -> None:
        """Use ``model`` for local evaluation from the next period on (a payload changed
        it); the PD baselines keep the gains they started with."""
        _warm_model(model)  # compiled and finite before it is swapped in
        self.terms_policy.model = model

    # -- inputs ------------------------------------------------------------------------
    def accept_state(self, msg) -> bool:
        """A sensor_msgs/JointState-like message (complete checks); False if rejected."""
        before = self._before_state()
        return self._after_state(before, self.state.accept(msg))

    def accept_state_values(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int) -> bool:
        """A state already known to be well formed, finite and in model order (the fast
        reader, or the arm in the same process): only the stamp order is checked."""
        before = self._before_state()
        return self._after_state(before, self.state.accept_values(q, qd, stamp_ns))

    def _before_state(self):
        return self.state.restarts, self.state.stamp, self.state.accepted_at

    def _after_state(self, before, reason: str | None) -> bool:
        if reason:
            self.stats['rejected_states'] += 1
            self.rejections.reject('joint_states', reason)
            return False
        restarts, last_stamp, last_wall = before
        st = self.state
        if self.reference.traj is None:
            self.reference.restart(st.q, st.qd, st.stamp)
        elif self.lost.lost or st.restarts != restarts:
            self._resume(last_stamp, st.accepted_at - last_wall, st.restarts != restarts)
        return True

    def _resume(self, last_stamp: float, outage: float, restarted: bool) -> None:
        """Valid states again after an outage or a stream restart: start over from them.
        last_stamp: stamp of the last state before [s]; outage: steady time since it [s]."""
        aborted = not self.reference.traj.done(last_stamp)
        self.stats['aborted_goals'] += int(aborted)
        self.lost.clear()
        self.reference.restart(self.state.q, self.state.qd, self.state.stamp)
        self._cancel_plans()
        self.schedule.reset()
        why = ('joint_states restarted (an older stamp after the outage)' if restarted
               else 'joint_states back')  # fmt: skip
        self.log.warn(f'{why} after {outage:.3f} s without a valid state: resuming from the '
                      'measured state' + ('; the active goal is dropped' if aborted else ''))

    def due(self) -> bool:
        """Whether the latest state is due for a period (at most one per ``period_s`` of
        stamps: the ``trigger: joint_state`` schedule)."""
        return self.schedule.due(self.state.stamp)

    def accept_terms(self, msg) -> bool:
        """A dynamics_terms message (:meth:`TermsPolicy.accept_terms`)."""
        return self.terms_policy.accept_terms(msg)

    def take_terms(self, terms: DynamicsTerms) -> bool:
        """Terms from a configuration node in this process (:meth:`TermsPolicy.take_terms`)."""
        return self.terms_policy.take_terms(terms)

    def accept_terms_data(self, data: np.ndarray) -> bool:
        """The values of a serialized dynamics_terms (:meth:`TermsPolicy.accept_terms_data`)."""
        return self.terms_policy.accept_terms_data(data)

    def wants_task_terms(self) -> bool:
        """Whether task terms are of use: operational tracking and a Cartesian reference
        active or being planned (the configuration node adds them to its terms then)."""
        return self.tracking == 'operational' and (self.reference.cartesian
                                                   or self.handover.pose_pending)

    # -- goals -------------------------------------------------------------------------
    def accept_goal(self, joint_names, points) -> bool:
        """A joint_trajectory goal: names and plain points (:func:`points_of`); a rejected
        goal is logged with its reason (what 'goal') and changes nothing."""
        try:
            self.lost.gate()
            goal = validate_goal(list(joint_names), points, self.names, self.limits,
                                 self.max_points)  # fmt: skip
            if self.deferred and len(goal.times) > self.plan_inline_points:
                self.handover.submit('goal', goal)  # planned by the planning thread
                return True
            t = self.state.stamp
            traj = self.reference.joint_goal(goal, t, self.state.q)
        except ValueError as exc:  # GoalRejected, or a start state from_goal refuses
            self.stats['rejected_goals'] += 1
            self.rejections.reject('goal', str(exc))
            return False
        self.reference.take_joint_goal(goal, traj, t)
        self._taken(traj, t, 0)
        self._cancel_plans()  # the newest wins over an older one still being planned
        return True

    def send_joint_goal(self, goal: Goal) -> Trajectory:
        """A validated joint goal (:func:`trajectory.validate_goal`) from now (the latest
        state's stamp); raises GoalRejected (or ValueError) and changes nothing if refused.
        The library form of :meth:`accept_goal` (no rejection log)."""
        self.lost.gate()
        t = self.state.stamp
        traj = self.reference.joint_goal(goal, t, self.state.q)
        self.reference.take_joint_goal(goal, traj, t)
        self._taken(traj, t, 0)
        return traj

    def accept_pose(self, position, orientation, frame_id: str = BASE_FRAME) -> bool:
        """
        A target_pose: position (3,) [m] (x, y, z attributes or a sequence), orientation
        quaternion x y z w (attributes or a sequence) of the tool frame in ``frame_id``.
        Validated, planned from the active reference and made the active reference; a
        rejected target is logged with its reason (throttled per reason, what
        'target_pose') and changes nothing. Returns whether it was accepted.
        """
        try:
            target = validate_pose(position, orientation, frame_id, self.target_frames,
                                   self.quaternion_tolerance)  # fmt: skip
            if self.deferred:
                self.lost.gate(lambda m: PoseRejected('state', m))
                self.handover.submit('pose', target)  # planned by the planning thread
                return True
            self.send_pose(target)
        except ValueError as exc:  # PoseRejected, or a GoalRejected of the start state
            self.stats['rejected_goals'] += 1
            self.stats['rejected_poses'] += 1
            self.rejections.reject('target_pose', str(exc))
            return False
        return True

    def send_pose(self, target: PoseTarget) -> CartesianTrajectory:
        """A validated target (:func:`cartesian.validate_pose`) from now (the latest state's
        stamp); raises PoseRejected with its reason and changes nothing if refused. The
        library form of :meth:`accept_pose` (no rejection log)."""
        self.lost.gate(lambda m: PoseRejected('state', m))
        t = self.state.stamp
        traj = self.reference.pose(target, t, self.state.q)
        self._taken(traj, t, 1)
        return traj

    def _taken(self, traj, t: float, cartesian: int) -> None:
        self.plan_seq += 1
        self.plan_info = (self.plan_seq, cartesian, float(t), float(traj.end_time))

    # -- planning off the loop (thread mode) -----------------------------------------------
    def plan_next(self, timeout: float | None = None) -> bool:
        """
        The planning thread's work (``planning: thread``): take the newest request, plan it
        from the active reference's state at t_swap = the latest state's stamp + the lead,
        offer it to the periods and wait until one swapped it in (or dropped it), then log
        it. The lead is plan_lead_s, or 1.5 times the time the last plan took if that is
        longer, doubled for each time this request came late (so that on a slow machine a
        plan is late at most a few times, not forever). A refused request is logged with its
        reason and changes nothing. False when there was no request within ``timeout`` [s]
        (or the hand-over was closed).
        """
        h = self.handover
        req = h.take(timeout)
        if req is None:
            return False
        pose = req.kind == 'pose'
        started = time.perf_counter()
        self._window()
        try:
            base = self.reference.traj
            lead = max(self.plan_lead, 1.5 * self._plan_s) * 2.0 ** req.replans
            t_swap = self.state.stamp + lead
            q = self.state.q
            if pose:
                traj = self._plan_pose(req.item, t_swap, q)
            else:
                traj = self.reference.joint_goal(req.item, t_swap, q)
            self._plan_s = time.perf_counter() - started
        except ValueError as exc:
            self.stats['rejected_goals'] += 1
            self.stats['rejected_poses'] += int(pose)
            self._window()  # a log line: ~0.5 ms of the lock
            self.rejections.reject('target_pose' if pose else 'goal', str(exc))
            h.finish()
            return True
        h.offer(ReadyPlan(req, traj, t_swap, base))
        if h.wait_idle() and self._swap_lines:
            lines, self._swap_lines = self._swap_lines, []
            self._window()
            self.reference.emit(lines)
        h.finish()
        return True

    def _window(self) -> None:
        """With a planning process: wait for the end of a period before the planning
        thread's next Python (:meth:`PlanHandover.await_window`), so that it runs in the
        loop's idle time; in the thread alone the plan is milliseconds of Python, longer
        than a window, so it is not waited for."""
        if self.worker is not None:
            self.handover.await_window(WINDOW_TIMEOUT_S)

    def after_period(self) -> None:
        """The end of a period (its command out; servo_node calls it): a planning thread
        waiting for the loop's idle time may run now (:meth:`PlanHandover.after_period`)."""
        self.handover.after_period()

    def _plan_pose(self, target, t_swap: float, q: np.ndarray) -> CartesianTrajectory:
        """A target's plan for the planning thread: its path checked in the planning process
        when there is one (the same trajectory), else here. When the process planned the
        active reference, the start state (a sample and its IK: 0.6-0.9 ms of this
        process's lock) is computed there too (:meth:`PlanWorker.plan_from`). A lost
        process is logged and the targets are planned here from then on."""
        w = self.worker
        if w is not None:
            planner = self.reference.planner
            try:
                # the process's IK is its planner's kinematics: this reference's (the tool
                # offset is read-only), so the start is the one computed here, to the bit
                traj = w.plan_from(planner, target, t_swap, q, self.reference.traj)
                if traj is None:
                    # no copy there (a joint reference, one planned here, evicted): the start
                    # computed here as before, the same plan, only slower (the IK here)
                    traj = self.reference.plan_pose(target, t_swap, q,
                                                    plan=lambda *a: w.plan(planner, *a))
                return traj
            except PlanWorkerLost as exc:
                self.worker = None
                w.close()
                self.log.error(f'{exc}: planning targets in the planning thread from now on')
        return self.reference.plan_pose(target, t_swap, q)

    def start_worker(self) -> bool:
        """The planning thread (servo_node's ``planning: process``): start the planning
        process (:mod:`~.plan_worker`) and plan a warm-up target in it (its imports and
        compiled code loaded before the first target); until then, and if it fails (logged),
        targets are planned in the thread. Whether it runs."""
        try:
            w = PlanWorker()
        except OSError as exc:
            self.log.error(f'planning process not started ({exc}): planning targets in the '
                           'planning thread')  # fmt: skip
            return False
        try:
            _warm_worker(self, w)
        except PlanWorkerLost as exc:
            w.close()
            self.log.error(f'{exc}: planning targets in the planning thread')
            return False
        w.before_decode = self._window  # its answer decoded in the loop's idle time
        self.worker = w
        self.log.info(f'planning process started (pid {w.pid}, {w.where})')
        return True

    def close_worker(self) -> None:
        """End the planning process, if any (the planning thread, on its way out)."""
        w, self.worker = self.worker, None
        if w is not None:
            w.close()

    def _swap(self, ready: ReadyPlan, t: float) -> None:
        """The first period at or after a ready plan's t_swap: take it (no jump: it starts
        from the active reference's state at t_swap), or drop it if the reference it was
        planned from is no longer active or a hold came after its request, or plan it again
        if it came late."""
        h = self.handover
        if self.reference.traj is not ready.base or not h.current(ready.request):
            self.stats['dropped_plans'] += 1  # replaced, or cancelled (a hold) meanwhile
            h.settle()
            return
        if self._last_t >= ready.t_swap:  # a period passed t_swap without it: late
            h.settle(replan=ready.request)
            return
        req = ready.request
        if req.kind == 'pose':
            lines = self.reference.take_pose(req.item, ready.traj, ready.t_swap, log=False)
        else:
            lines = self.reference.take_joint_goal(req.item, ready.traj, ready.t_swap,
                                                   log=False)  # fmt: skip
        self._swap_lines = lines
        self._taken(ready.traj, ready.t_swap, int(req.kind == 'pose'))
        h.settle()

    def hold(self) -> tuple[np.ndarray, float]:
        """Stop the active motion and hold (servo_node's ``~/hold``) from the latest state's
        stamp (:meth:`ActiveReference.stop`): (held q (6,) [rad], stop duration [s]);
        ValueError (no state, states lost, no joint image of the reference) changes nothing.
        A target or goal still being planned off the loop is cancelled with it
        (:meth:`PlanHandover.cancel`): the hold wins, nothing sent before it starts after."""
        self.lost.gate(ValueError)
        held = self.reference.stop(self.state.stamp, self.state.q)
        self._cancel_plans()
        return held

    def _cancel_plans(self) -> None:
        """A reference taken here and now (a hold, a restart, a goal planned inline): every
        request planned off the loop before it is dropped, counted in ``dropped_plans``."""
        self.stats['dropped_plans'] += self.handover.cancel()

    # -- lost joint states ---------------------------------------------------------------
    def watch(self, now: float | None = None) -> np.ndarray | None:
        """Steady-clock check for lost joint states (:meth:`LostStatePolicy.watch`): the
        command to send now (a gravity hold, or zero once), or None."""
        return self.lost.watch(now)

    # -- the period --------------------------------------------------------------------
    def current_terms(self, q: np.ndarray, t: float):
        """(A, B, C, g) for this period: received, or evaluated here
        (:meth:`TermsPolicy.current`)."""
        return self.terms_policy.current(q, t)

    def current_task_terms(self, q: np.ndarray, t: float) -> TaskTerms:
        """The task terms for this period (:meth:`TermsPolicy.current_task`)."""
        return self.terms_policy.current_task(q, t)

    def step(self) -> np.ndarray | None:
        """
        The period for the latest state: the command (6,) [N m] (a buffer the next period
        overwrites: send or copy it), or None when not controlling (no state yet, or states
        lost). Always a finite D/A value (module docstring).
        """
        if not self.state.valid or self.lost.lost_since is not None:
            return None
        q, qd, t = self.state.q, self.state.qd, self.state.stamp
        ready = self.handover.ready
        if ready is not None and t >= ready.t_swap:
            self._swap(ready, t)
        self._last_t = t
        traj = self.reference.traj
        if isinstance(traj, CartesianTrajectory):
            if self.tracking == 'operational':
                ref, status = self._operational(q, qd, t, traj)
                self.stats['cartesian_periods'] += 1
                return self._done(t, q, qd, ref, status)
            ref = self.reference.ik(q, traj.sample(t), traj)
            self.stats['cartesian_periods'] += 1
        else:
            ref = traj.sample(t)
        period = self.period
        pd = self.law.mode == 'pd'
        terms = period.no_terms if pd else self.current_terms(q, t)
        status = period.joint(terms, q, qd, ref)
        if status < 0:
            self.stats['nonfinite_torques'] += 1
            status = period.joint_fallback(self.model, self.local_model, pd, q, qd, ref, t,
                                           self.log, self.clock)  # fmt: skip
        return self._done(t, q, qd, ref, status)

    def _done(self, t, q, qd, ref, status: int) -> np.ndarray:
        self.stats.period(status)
        self.saturated = bool(status)
        self.reference.ref = ref
        command = self.period.command
        if self.record is not None:
            self.record.append(StepRecord(t, q, qd, ref[0], ref[1], ref[2], command.copy()))
        return command

    def _operational(self, q, qd, t, traj: CartesianTrajectory):
        """The operational-space period: (joint image of the reference, status)."""
        s = traj.sample(t)
        ref = (np.empty(6), np.empty(6), np.empty(6))
        terms = self.current_terms(q, t)
        try:
            tt = self.current_task_terms(q, t)
        except ValueError:
            tt, status = None, -1
        else:
            status = self.period.cartesian(terms, tt, q, qd, s, ref)
        self.task_used = tt
        if status < 0:
            self.stats['nonfinite_torques'] += 1
            status = self.period.cartesian_fallback(self.model, self.local_model,
                                                    self.terms_policy.local_task, q, qd, s,
                                                    ref, t,
                                                    self.log, self.clock)  # fmt: skip
        return ref, status

    def status_line(self) -> str:
        """The node's periodic status line (:meth:`ServoStats.status_line`)."""
        return self.stats.status_line()


def _warm_model(model: ExplicitModel) -> None:
    """Compile (or load from numba's cache) what the core calls of a model: the terms
    (local evaluation, the fallbacks) and g (the gravity hold of lost states), so that no
    period and no hold compiles."""
    model.terms(np.zeros(6))
    model.g(np.zeros(6))


def _warm_target(core: ServoCore):
    """(the start state, q, a 1 cm target from it) of the warm-up plans."""
    q = _WARM_Q
    s = joint_to_cartesian(core.kin, q, np.zeros(6), np.zeros(6))
    return s, q, validate_pose(s.position + [0.0, 0.0, -0.01], s.orientation)


def _warm_worker(core: ServoCore, worker: PlanWorker) -> None:
    """The warm-up plan in a new planning process (PlanWorkerLost if it does not answer)."""
    s, q, target = _warm_target(core)
    try:
        worker.plan(core.planner, target, 0.0, s, q)
    except ValueError:  # limits that refuse even this: it answered
        pass


def _warm_cartesian(core: ServoCore) -> None:
    """Compile (or load from numba's cache) everything a Cartesian target and the
    task_terms use, before the first one arrives: the first would otherwise stall the
    loop for a while (and, in lockstep, change the order of the terms and states)."""
    q = _WARM_Q
    A, B, C, g = core.model.terms(q)
    tt = core.terms_policy.local_task(A, q)
    source = task_msg.TaskSource.of(core.kin.tool, core.onset, core.max_damping)
    got = parse(terms_data(A, B, C, g, q, 0.0, tt, source))
    task_msg.source_mismatch(got.source, core.terms_policy.source)
    s, _, target = _warm_target(core)
    ref = (np.empty(6), np.empty(6), np.empty(6))
    core.period.cartesian((A, B, C, g), tt, q, np.zeros(6), s, ref)
    try:
        traj = core.planner.plan(target, 0.0, s, q)
        traj.sample(0.5 * traj.duration)
        cartesian_to_joint(core.kin, traj.sample(0.5 * traj.duration), q, traj.branch)
    except ValueError:  # limits that refuse even this: the first target compiles it
        pass
