"""
Cartesian goals for the servo: a pose target as plain data, its validation, and a
time-optimal jerk-limited reference of the tool frame (straight line, slerp) checked on the
planned path against the workspace, the singularities and the joint limits. Pure numpy and
ruckig; no ROS. The node's shell turns a geometry_msgs/PoseStamped into
``validate_pose(msg.pose.position, msg.pose.orientation, msg.header.frame_id)``.

Frames. ``base_link`` is frame 0 of Table A1 (= frame 1 at q1 = 0, Z up); a pose target is
the pose of the tool frame (frame 6 at the wrist centre, or the kinematics' tool offset) in
it. Quaternions are (x, y, z, w) (geometry_msgs order). Twists and their rates are
(v [m/s], omega [rad/s]) of the tool point and frame in base_link, the rows of the
geometric Jacobian (:mod:`puma560_dynamics.tool_kinematics`).

The reference (:class:`CartesianTrajectory`) is one offline ruckig profile of six axes:
three for the position, in a frame whose first axis points from the start position to the
target, and three for the rotation vector phi of R(t) R_start^T, in a frame whose first axis
is the rotation axis from the start orientation to the target's (R(t) = exp([phi]x) R_start).
Every target is reached at rest, and held after (zero velocity and acceleration).

- From rest (or moving along the new line) ruckig's phase synchronization makes all axes
  scaled copies of one profile: the lateral axes stay at 0, so the position moves on the
  straight line and the orientation on the slerp, with one common path parameter s(t).
- A new target replaces the active motion at its current reference state (position,
  orientation, twist and its rate): the new profile starts from exactly that state, so
  nothing jumps. It cannot stay one straight line: the velocity the old motion had across
  the new line is braked by the lateral axes (jerk-limited, within their limits) and
  brought back to 0 there, so the path is a smooth curve that leaves the replacement point
  with the old velocity and ends on the target; ruckig's time synchronization then makes
  every axis arrive together. Streamed targets are a sequence of such replacements.

Limits (:class:`CartesianLimits`) bound each of the six axes of these frames: along the line
(and about the rotation axis) exactly the given ones, so a straight motion's speed is at most
the velocity limit; during a replacement the lateral axes add up to sqrt(3) x that. The
defaults move the wrist centre 0.4 m in 2.03 s.

Joint limits. The planned path is sampled every ``check_dt`` (10 ms) and solved by the
closed-form IK on the branch of the start configuration, each sample nearest the previous
one. A path is refused (:class:`PoseRejected`, nothing changes) if a sample is out of reach,
comes closer to a singularity than the rejection thresholds, jumps between samples (a branch
change), or leaves the joint position limits. Joint velocities J^-1 xd and accelerations
J^-1 (xdd - Jd qd) over the limits make the planner slow the profile down (time scaling: the
Cartesian limits divided by c, c^2, c^3) and plan again, up to ``max_replans`` times; a path
still over them is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import ruckig

from puma560_control.servo.jerk_profile import JerkProfile, path_sample_into
from puma560_control.servo.trajectory import INVALID_GOAL, PUMA560_LIMITS, GoalRejected, JointLimits
from puma560_control.servo.validation import real_vector
from puma560_control.wire.names import BASE_FRAME
from puma560_dynamics.operational import REJECT_THRESHOLDS, SingularityThresholds
from puma560_dynamics.rotations import (
    log_so3,
    matrix_from_quat,
    matrix_from_quat_k,
    quat_from_matrix,
    transforms_from_poses,
)
from puma560_dynamics.tool_kinematics import Branch, ToolKinematics, jdot_qd_of

__all__ = [
    'BASE_FRAME',
    'QUATERNION_TOLERANCE',
    'REASONS',
    'PoseRejected',
    'PoseTarget',
    'validate_pose',
    'tool_transform',
    'CartesianLimits',
    'CARTESIAN_LIMITS',
    'CartesianState',
    'CartesianTrajectory',
    'CartesianPlanner',
    'PathPlan',
    'PathAxes',
    'joint_to_cartesian',
    'cartesian_to_joint',
    'path_to_joint',
]

# |q| may differ from 1 by this much (a quaternion typed with 4 decimals passes); it is then
# normalised.
QUATERNION_TOLERANCE = 1e-3

# PoseRejected.reason values.
REASONS = ('quaternion', 'frame', 'position', 'state', 'start', 'unreachable', 'singularity',
           'joint_limit', 'joint_rate', 'planning')  # fmt: skip


class PoseRejected(GoalRejected):
    """A pose goal the planner refuses: ``reason`` (one of :data:`REASONS`) and the message
    naming what is wrong. A ValueError (through trajectory.GoalRejected), error code
    INVALID_GOAL."""

    def __init__(self, reason: str, message: str):
        super().__init__(f'{reason}: {message}', INVALID_GOAL)
        self.reason = reason
        self.detail = message

    def __reduce__(self):  # pickled as it was made (a planning process's refusal)
        return (type(self), (self.reason, self.detail))


@dataclass(frozen=True, eq=False)
class PoseTarget:
    """A validated pose of the tool frame: position (3,) [m], orientation (4,) unit
    quaternion (x, y, z, w) with w >= 0, frame_id."""

    position: np.ndarray
    orientation: np.ndarray
    frame_id: str = BASE_FRAME

    @property
    def matrix(self) -> np.ndarray:
        """The pose as a (4, 4) transform."""
        T = np.eye(4)
        T[:3, :3] = matrix_from_quat(self.orientation)
        T[:3, 3] = self.position
        return T


def _xyz(v, names: str):
    """Values of a Point/Quaternion-like (attributes), a mapping, or a sequence."""
    if hasattr(v, names[0]):
        return [getattr(v, c) for c in names]
    if isinstance(v, dict):
        return [v[c] for c in names]
    return v


def validate_pose(position, orientation, frame_id: str = BASE_FRAME,
                  frames: tuple[str, ...] = (BASE_FRAME,),
                  tolerance: float = QUATERNION_TOLERANCE) -> PoseTarget:  # fmt: skip
    """
    A pose goal as a :class:`PoseTarget`, or :class:`PoseRejected` with the reason.

    position: 3 finite numbers [m] (a sequence, or anything with x, y, z);
    orientation: a quaternion (x, y, z, w) (sequence or attributes), finite, with
    | |q| - 1 | <= tolerance (then normalised, sign chosen with w >= 0); frame_id: one of
    ``frames``. Reachability and the path are checked by :meth:`CartesianPlanner.plan`.
    """
    if not isinstance(frame_id, str) or frame_id not in frames:
        raise PoseRejected('frame', f'unknown frame {frame_id!r}: expected one of {list(frames)}')
    try:
        p = real_vector(_xyz(position, 'xyz'), 'position', 3)
    except (ValueError, KeyError, TypeError) as exc:
        raise PoseRejected('position', str(exc)) from None
    try:
        q = real_vector(_xyz(orientation, 'xyzw'), 'orientation', 4)
    except (ValueError, KeyError, TypeError) as exc:
        raise PoseRejected('quaternion', str(exc)) from None
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > tolerance:
        raise PoseRejected('quaternion', f'orientation is not a unit quaternion: |q| = {n:.6g}, '
                                         f'allowed 1 +- {tolerance:g}')  # fmt: skip
    q = q / n
    if q[3] < 0.0:
        q = -q
    p.setflags(write=False)
    q.setflags(write=False)
    return PoseTarget(p, q, frame_id)


def tool_transform(values, tolerance: float = QUATERNION_TOLERANCE) -> np.ndarray:
    """
    The tool offset T_6t (4, 4) from 7 values: the tool frame's origin in frame 6 (3,) [m]
    and its orientation as a quaternion (x, y, z, w) (normalised; | |q| - 1 | <= tolerance).
    The ``tool_offset`` parameter of dynamics_node and servo_node. ValueError if malformed.
    """
    v = real_vector(values, 'tool_offset', 7)
    n = float(np.linalg.norm(v[3:]))
    if abs(n - 1.0) > tolerance:
        raise ValueError(f'tool_offset quaternion (values 4-7) must be a unit quaternion, '
                         f'|q| = {n:.6g}')  # fmt: skip
    T = np.eye(4)
    T[:3, :3] = matrix_from_quat(v[3:] / n)
    T[:3, 3] = v[:3]
    return T


@dataclass(frozen=True)
class CartesianLimits:
    """
    Limits of each axis of the path frames (module docstring): velocity [m/s],
    acceleration [m/s^2], jerk [m/s^3] of the tool point; angular_velocity [rad/s],
    angular_acceleration [rad/s^2], angular_jerk [rad/s^3] of the tool frame. All > 0.
    """

    velocity: float = 0.3
    acceleration: float = 0.6
    jerk: float = 3.0
    angular_velocity: float = 1.0
    angular_acceleration: float = 2.5
    angular_jerk: float = 12.0

    def __post_init__(self):
        for name in ('velocity', 'acceleration', 'jerk', 'angular_velocity',
                     'angular_acceleration', 'angular_jerk'):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0.0:
                raise ValueError(f'CartesianLimits.{name} must be a number > 0, got {v!r}')
            object.__setattr__(self, name, float(v))

    def scaled(self, c: float) -> CartesianLimits:
        """The limits of the same path slowed down c >= 1 times (time scaling)."""
        return CartesianLimits(self.velocity / c, self.acceleration / c**2, self.jerk / c**3,
                               self.angular_velocity / c, self.angular_acceleration / c**2,
                               self.angular_jerk / c**3)  # fmt: skip


CARTESIAN_LIMITS = CartesianLimits()


class CartesianState(NamedTuple):
    """
    A reference state of the tool frame in base_link: position (3,) [m], orientation (4,)
    unit quaternion (x, y, z, w), velocity (6,) (v [m/s], omega [rad/s]), acceleration (6,)
    (vd [m/s^2], omegad [rad/s^2]).
    """

    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def _state(state) -> CartesianState:
    try:
        p, o, v, a = state
    except (TypeError, ValueError):
        raise ValueError('state must be (position, orientation, velocity, acceleration)') from None
    p = real_vector(p, 'state position', 3)
    o = real_vector(o, 'state orientation', 4)
    n = float(np.linalg.norm(o))
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f'state orientation must be a unit quaternion, |q| = {n}')
    return CartesianState(p, o / n, real_vector(v, 'state velocity', 6),
                          real_vector(a, 'state acceleration', 6))  # fmt: skip


def _trajectory(target: PoseTarget, t0: float, s0: CartesianState, axes: PathAxes,
                profile: JerkProfile, branch: Branch) -> CartesianTrajectory:  # fmt: skip
    """The trajectory of a path's profile from the start state s0 (copied) at t0 [s]:
    what planning and :meth:`CartesianPlanner.rebuild` both make."""
    start = CartesianState(s0.position.copy(), s0.orientation.copy(), s0.velocity.copy(),
                           s0.acceleration.copy())  # fmt: skip
    return CartesianTrajectory(t0, start, target, profile, axes.Qp, axes.Qo, branch)


def _frame_along(u: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose first column is the unit vector along u (identity for u ~ 0)."""
    n = float(np.linalg.norm(u))
    if n < 1e-12:
        return np.eye(3)
    e1 = u / n
    # the base axis least aligned with e1 completes the frame without loss of accuracy
    k = int(np.argmin(np.abs(e1)))
    a = np.zeros(3)
    a[k] = 1.0
    e2 = np.cross(e1, a)
    e2 /= np.linalg.norm(e2)
    return np.column_stack([e1, e2, np.cross(e1, e2)])


class PathAxes(NamedTuple):
    """The path frames of a motion from a start state to a target (Qp, Qo (3, 3): x along
    the translation and the rotation vector) and the six axes' start velocity and
    acceleration and distance (lists: ruckig's inputs)."""

    Qp: np.ndarray
    Qo: np.ndarray
    velocity: list
    acceleration: list
    distance: list


def _axes(target: PoseTarget, s0: CartesianState) -> PathAxes:
    dp = target.position - s0.position
    R0 = matrix_from_quat(s0.orientation)
    phi = log_so3(matrix_from_quat(target.orientation) @ R0.T)
    Qp, Qo = _frame_along(dp), _frame_along(phi)
    return PathAxes(Qp, Qo,
                    np.concatenate([Qp.T @ s0.velocity[:3], Qo.T @ s0.velocity[3:]]).tolist(),
                    np.concatenate([Qp.T @ s0.acceleration[:3],
                                    Qo.T @ s0.acceleration[3:]]).tolist(),
                    [float(np.linalg.norm(dp)), 0.0, 0.0, float(np.linalg.norm(phi)), 0.0,
                     0.0])  # fmt: skip


class PathPlan(NamedTuple):
    """What the planner settled on for a target (:meth:`CartesianPlanner.plan_path`): the
    Cartesian limits of the profile (after any slowdown), the IK branch, the slowdown
    factor, the path axes (:class:`PathAxes`), the checked joint path (path_t (M,) [s],
    path_q (M, 6) [rad]) with its smallest singularity measures (3,), and the profile of
    the path axes (:class:`~.jerk_profile.JerkProfile`). Plain values: a planning process
    sends it back, :meth:`CartesianPlanner.rebuild` makes the trajectory of it."""

    limits: CartesianLimits
    branch: Branch
    slowdown: float
    axes: PathAxes
    path_t: np.ndarray
    path_q: np.ndarray
    min_measures: np.ndarray
    profile: JerkProfile


class CartesianTrajectory:
    """
    A Cartesian reference defined for every t [s] (module docstring). Build with
    :meth:`hold` or :meth:`CartesianPlanner.plan`; ``sample(t)`` gives a
    :class:`CartesianState`.

    Attributes: start_time, end_time [s]; target (:class:`PoseTarget`); start (the state at
    start_time); branch (the IK branch of the joint path); slowdown (the time-scaling
    factor c >= 1 applied for the joint rates); path_t (M,) [s], path_q (M, 6) [rad] the
    checked joint path (IK every check_dt); min_measures (3,) the smallest singularity
    measures on it; origin: None, or (worker serial, planner token, id) when a planning
    process planned it and keeps an identical copy (:mod:`~.plan_worker`: a target planned
    from it gets its start state computed there).
    """

    def __init__(self, start_time: float, start: CartesianState, target: PoseTarget,
                 profile: JerkProfile | None, Qp: np.ndarray, Qo: np.ndarray,
                 branch: Branch | None = None):  # fmt: skip
        self.start_time = float(start_time)
        self.start = start
        self.target = target
        self._profile = profile
        self._Qp = Qp
        self._Qo = Qo
        self.duration = profile.duration if profile is not None else 0.0
        self.end_time = self.start_time + self.duration
        self.branch = branch
        self.slowdown = 1.0
        self.path_t = np.zeros(0)
        self.path_q = np.zeros((0, 6))
        self.min_measures = np.full(3, np.inf)
        self.origin: tuple[int, int, int] | None = None

    @classmethod
    def hold(cls, position, orientation, t: float = 0.0) -> CartesianTrajectory:
        """Hold a pose (position (3,) [m], quaternion (4,)) at rest, from t [s] on."""
        target = validate_pose(position, orientation, tolerance=1e-6)
        zeros = np.zeros(6)
        start = CartesianState(target.position.copy(), target.orientation.copy(), zeros,
                               zeros.copy())  # fmt: skip
        return cls(t, start, target, None, np.eye(3), np.eye(3))

    def done(self, t: float) -> bool:
        """True from end_time [s] on."""
        return t >= self.end_time

    def sample(self, t: float) -> CartesianState:
        """The reference state at t [s] (the start state before start_time, the target at
        rest after end_time); new arrays."""
        if not math.isfinite(t):
            raise ValueError(f't must be finite, got {t}')
        if self._profile is None or t <= self.start_time:
            s = self.start
            return CartesianState(s.position.copy(), s.orientation.copy(), s.velocity.copy(),
                                  s.acceleration.copy())  # fmt: skip
        if t >= self.end_time:
            zeros = np.zeros(6)
            return CartesianState(self.target.position.copy(), self.target.orientation.copy(),
                                  zeros, zeros.copy())  # fmt: skip
        out = np.empty(19)
        path_sample_into(self._profile.table, t - self.start_time, self.start.position,
                         self.start.orientation, self._Qp, self._Qo, out)  # fmt: skip
        return CartesianState(out[:3], out[3:7], out[7:13], out[13:])

    @property
    def profile(self) -> JerkProfile | None:
        """The path axes' jerk-limited profile (None for a hold)."""
        return self._profile

    def sample_many(self, times) -> CartesianState:
        """Samples at times (M,) [s], stacked: position (M, 3), orientation (M, 4), ...
        (rows of one array; each the values :meth:`sample` gives at that time)."""
        times = np.asarray(times, dtype=float).ravel()
        if not np.isfinite(times).all():
            raise ValueError('times must be finite')
        out = np.empty((len(times), 19))
        s, target, profile = self.start, self.target, self._profile
        rest = np.concatenate([target.position, target.orientation, np.zeros(12)])
        before = np.concatenate([s.position, s.orientation, s.velocity, s.acceleration])
        t0, t1 = self.start_time, self.end_time
        for k, t in enumerate(times.tolist()):
            if profile is None or t <= t0:
                out[k] = before
            elif t >= t1:
                out[k] = rest
            else:
                path_sample_into(profile.table, t - t0, s.position, s.orientation, self._Qp,
                                 self._Qo, out[k])  # fmt: skip
        return CartesianState(*(np.ascontiguousarray(out[:, a:b])
                                for a, b in ((0, 3), (3, 7), (7, 13), (13, 19))))


def joint_to_cartesian(kin: ToolKinematics, q, qd, qdd) -> CartesianState:
    """
    The tool frame's state for a joint state q [rad], qd [rad/s], qdd [rad/s^2] (6,) each:
    x = FK(q), xd = J qd, xdd = J qdd + Jd qd. (A Cartesian goal replacing a joint motion
    starts from this.)
    """
    q = real_vector(q, 'q', 6)
    qd = real_vector(qd, 'qd', 6)
    qdd = real_vector(qdd, 'qdd', 6)
    T, J, _, _ = kin.jacobian_terms(q)
    return CartesianState(T[:3, 3].copy(), quat_from_matrix(T[:3, :3]), J @ qd,
                          J @ qdd + kin.jdot_qd(q, qd))  # fmt: skip


def cartesian_to_joint(kin: ToolKinematics, state, q_near, branch: Branch | None = None,
                       thresholds: SingularityThresholds = REJECT_THRESHOLDS
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """
    The joint state (q [rad], qd [rad/s], qdd [rad/s^2]) (6,) each of a Cartesian state on
    the IK branch of ``q_near`` (6,) [rad] (or ``branch``), each angle nearest q_near:
    qd = J^-1 xd, qdd = J^-1 (xdd - Jd qd). A joint goal replacing a Cartesian motion starts
    from this (``Trajectory.from_goal(goal, t, cartesian_to_joint(...), limits)``).
    PoseRejected ('unreachable', 'singularity') where it is not defined.
    """
    s = _state(state)
    q_near = real_vector(q_near, 'q_near', 6)
    b = kin.branch(q_near) if branch is None else branch
    try:
        q = kin.ik_branch(_pose_matrix(s), b, q_near)
    except ValueError as exc:
        raise PoseRejected('unreachable', str(exc)) from None
    return _joint_rates(kin, s, q, thresholds)


def path_to_joint(kin: ToolKinematics, state: CartesianState, q_near: np.ndarray,
                  branch: Branch, thresholds: SingularityThresholds = REJECT_THRESHOLDS
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """
    :func:`cartesian_to_joint` of a sample of a checked path (:meth:`CartesianTrajectory.sample`
    of the planner's trajectory: float64 arrays of the right shapes, finite; ``branch`` the
    path's, q_near (6,) float64 finite [rad]), without the checks of its inputs: the same
    numbers, for a loop that samples the path every period (the servo's IK baseline).
    PoseRejected as cartesian_to_joint.
    """
    o = state.orientation
    s = CartesianState(state.position, o / float(np.linalg.norm(o)), state.velocity,
                       state.acceleration)  # fmt: skip (the normalisation of _state)
    flags = (float(branch[0]), float(branch[1]), float(branch[2]))
    try:
        q = kin.ik_branch_checked(_pose_matrix(s, checked=True), flags, q_near)
    except ValueError as exc:
        raise PoseRejected('unreachable', str(exc)) from None
    return _joint_rates(kin, s, q, thresholds)


def _pose_matrix(s: CartesianState, checked: bool = False) -> np.ndarray:
    """The tool pose T (4, 4) of a state with a unit orientation (normalised once more,
    as :func:`matrix_from_quat` does; ``checked``: without its input checks)."""
    T = np.eye(4)
    if checked:
        o = s.orientation
        T[:3, :3] = np.array(matrix_from_quat_k(*(o / float(np.linalg.norm(o))))).reshape(3, 3)
    else:
        T[:3, :3] = matrix_from_quat(s.orientation)
    T[:3, 3] = s.position
    return T


def _joint_rates(kin: ToolKinematics, s: CartesianState, q: np.ndarray,
                 thresholds: SingularityThresholds):  # fmt: skip
    """(q, qd, qdd) at the IK solution q: the singularity check, then the two solves."""
    if any(low > 0.0 for low in thresholds):  # the measures are >= 0: zero ones never refuse
        m = kin.singularity(q)
        for name, value, low in zip(m._fields, m, thresholds, strict=True):
            if value < low:
                raise PoseRejected('singularity', f'the state is {name}-singular '
                                                  f'({value:.3g} < {low:.3g})')  # fmt: skip
    _, J, D, E = kin.jacobian_terms(q)
    try:
        qd = np.linalg.solve(J, s.velocity)
        qdd = np.linalg.solve(J, s.acceleration - jdot_qd_of(D, E, qd))
    except np.linalg.LinAlgError:
        raise PoseRejected('singularity', 'J is singular at the state') from None
    return q, qd, qdd


class CartesianPlanner:
    """
    Plans and checks Cartesian motions (module docstring).

    kin: the tool kinematics. limits: :class:`CartesianLimits`. joint_limits: position,
    velocity and acceleration limits of the joints (the jerk limits are not checked).
    thresholds: the singularity measures a path must stay above (wrist |sin q5|, elbow
    |cos(q3 + psi)|, shoulder |r| [m]). check_dt [s]: the sampling of the checks.
    max_replans: how many times a path may be slowed down for the joint rates.
    """

    def __init__(self, kin: ToolKinematics, limits: CartesianLimits = CARTESIAN_LIMITS,
                 joint_limits: JointLimits = PUMA560_LIMITS,
                 thresholds: SingularityThresholds = REJECT_THRESHOLDS,
                 check_dt: float = 0.01, max_replans: int = 4):  # fmt: skip
        if not isinstance(kin, ToolKinematics):
            raise ValueError(f'kin must be a ToolKinematics, got {type(kin).__name__}')
        if not isinstance(limits, CartesianLimits):
            raise ValueError(f'limits must be a CartesianLimits, got {type(limits).__name__}')
        if not isinstance(joint_limits, JointLimits) or joint_limits.n != 6:
            raise ValueError('joint_limits must be a JointLimits for 6 joints')
        th = np.asarray(thresholds, dtype=float)
        if th.shape != (3,) or not np.isfinite(th).all() or np.any(th < 0.0):
            raise ValueError(f'thresholds must be 3 values >= 0, got {thresholds!r}')
        if not math.isfinite(check_dt) or check_dt <= 0.0:
            raise ValueError(f'check_dt must be > 0, got {check_dt}')
        if int(max_replans) != max_replans or max_replans < 0:
            raise ValueError(f'max_replans must be an integer >= 0, got {max_replans!r}')
        self.kin = kin
        self.limits = limits
        self.joint_limits = joint_limits
        self.thresholds = SingularityThresholds(*(float(x) for x in th))
        self.check_dt = float(check_dt)
        self.max_replans = int(max_replans)

    # -- planning ---------------------------------------------------------------------
    def plan(self, target: PoseTarget, start_time: float, start, q_start
             ) -> CartesianTrajectory:  # fmt: skip
        """
        The motion to ``target`` from ``start`` (a :class:`CartesianState`, e.g. the active
        reference's ``sample(start_time)`` or :func:`joint_to_cartesian` of the joint
        reference), starting at start_time [s]; q_start (6,) [rad] is the joint
        configuration of the start pose (the branch to track). PoseRejected with the reason
        if the path fails a check (module docstring); ValueError for bad arguments.
        """
        return self._plan(target, start_time, start, q_start)[0]

    def _plan(self, target: PoseTarget, start_time: float, start, q_start
              ) -> tuple[CartesianTrajectory, CartesianLimits, PathAxes]:  # fmt: skip
        """:meth:`plan`, with what it settled on: (trajectory, the profile's limits after any
        slowdown, the path axes)."""
        if not isinstance(target, PoseTarget):
            raise ValueError(f'target must be a PoseTarget (validate_pose), got '
                             f'{type(target).__name__}')  # fmt: skip
        if not math.isfinite(start_time):
            raise ValueError(f'start_time must be finite, got {start_time}')
        s0 = _state(start)
        q0 = real_vector(q_start, 'start configuration', 6)
        T0 = self.kin.fk(q0)
        gap = float(np.linalg.norm(T0[:3, 3] - s0.position))
        ang = 2.0 * math.acos(min(1.0, abs(float(quat_from_matrix(T0[:3, :3]) @ s0.orientation))))
        if gap > 1e-6 or ang > 1e-6:
            raise ValueError(f'the start configuration (joint angles) is not at the start pose '
                             f'(position off by {gap:.3g} m, orientation by {ang:.3g} rad)'
                             )  # fmt: skip
        self._check_start(q0)
        branch = self.kin.branch(q0)
        try:
            q_goal = self.kin.ik_branch(target.matrix, branch, q0)
        except ValueError as exc:
            raise PoseRejected('unreachable', f'target: {exc}') from None
        del q_goal  # reachable; the path check below solves it again, tracked
        limits = self.limits
        slowdown = 1.0
        axes = _axes(target, s0)
        for attempt in range(self.max_replans + 1):
            traj = self._profile_of(target, start_time, s0, axes, limits, branch)
            ratio = self._check_path(traj, q0)
            if ratio <= 1.0:
                traj.slowdown = slowdown
                return traj, limits, axes
            if attempt == self.max_replans:
                break
            # time scaling by c divides velocities by c and accelerations by c^2
            c = 1.05 * ratio
            slowdown *= c
            limits = limits.scaled(c)
        raise PoseRejected('joint_rate', f'the joint rates exceed their limits by a factor '
                                         f'{ratio:.3g} even after slowing down '
                                         f'{slowdown:.3g} times')  # fmt: skip

    def plan_path(self, target: PoseTarget, start_time: float, start, q_start) -> PathPlan:
        """:meth:`plan`, answered as a :class:`PathPlan` (plain values: what a planning
        process sends back); :meth:`rebuild` makes the trajectory of it."""
        return self.plan_with_path(target, start_time, start, q_start)[1]

    def plan_with_path(self, target: PoseTarget, start_time: float, start, q_start
                       ) -> tuple[CartesianTrajectory, PathPlan]:  # fmt: skip
        """(:meth:`plan`, :meth:`plan_path`) of one planning: the planning process keeps
        the trajectory (a later target may start from it) and sends the PathPlan back."""
        traj, limits, axes = self._plan(target, start_time, start, q_start)
        return traj, PathPlan(limits, traj.branch, traj.slowdown, axes, traj.path_t,
                              traj.path_q, traj.min_measures, traj.profile)  # fmt: skip

    def rebuild(self, target: PoseTarget, start_time: float, start,
                path: PathPlan) -> CartesianTrajectory:  # fmt: skip
        """The trajectory :meth:`plan` gave for these arguments, from its :class:`PathPlan`
        (made by :meth:`plan_path` of an equal planner, e.g. in a planning process): its
        profile (the table the planner copied out of ruckig, sampled by the same kernel: the
        same trajectory to the bit, without computing the profile again) and the checks'
        results attached."""
        if not isinstance(path, PathPlan):
            raise ValueError(f'path must be a PathPlan, got {type(path).__name__}')
        if not isinstance(path.profile, JerkProfile):
            raise ValueError(f'the PathPlan has no profile, got {type(path.profile).__name__}')
        traj = _trajectory(target, start_time, _state(start), path.axes, path.profile,
                           path.branch)  # fmt: skip
        traj.slowdown = path.slowdown
        traj.path_t, traj.path_q, traj.min_measures = path.path_t, path.path_q, path.min_measures
        return traj

    def _check_start(self, q0: np.ndarray) -> None:
        m = self.kin.singularity(q0)
        for name, value, low in zip(m._fields, m, self.thresholds, strict=True):
            if value < low:
                raise PoseRejected('start', f'the start configuration is {name}-singular '
                                            f'({name} measure {value:.3g} < {low:.3g}): move '
                                            'away with a joint goal first')  # fmt: skip

    def _profile_of(self, target: PoseTarget, t0: float, s0: CartesianState, axes: PathAxes,
                    lim: CartesianLimits, branch: Branch) -> CartesianTrajectory:  # fmt: skip
        inp = ruckig.InputParameter(6)
        inp.current_position = [0.0] * 6
        inp.current_velocity = axes.velocity
        inp.current_acceleration = axes.acceleration
        inp.target_position = axes.distance
        inp.target_velocity = [0.0] * 6
        inp.target_acceleration = [0.0] * 6
        inp.max_velocity = [lim.velocity] * 3 + [lim.angular_velocity] * 3
        inp.max_acceleration = [lim.acceleration] * 3 + [lim.angular_acceleration] * 3
        inp.max_jerk = [lim.jerk] * 3 + [lim.angular_jerk] * 3
        inp.synchronization = ruckig.Synchronization.Phase
        profile = ruckig.Trajectory(6)
        try:
            result = ruckig.Ruckig(6).calculate(inp, profile)
        except (ruckig.RuckigError, ValueError) as exc:
            raise PoseRejected('planning', f'ruckig refused the motion: {str(exc).strip()}'
                               ) from None  # fmt: skip
        if result not in (ruckig.Result.Working, ruckig.Result.Finished) or not \
                math.isfinite(profile.duration):
            raise PoseRejected('planning', f'ruckig failed with {result}')
        try:
            profile = JerkProfile.from_ruckig(profile)  # sampled by our kernel from here on
        except ValueError as exc:
            raise PoseRejected('planning', f'ruckig gave a profile not ours: {exc}') from None
        return _trajectory(target, t0, s0, axes, profile, branch)

    def _check_path(self, traj: CartesianTrajectory, q0: np.ndarray) -> float:
        """Raise PoseRejected for a path out of reach, too near a singularity, jumping or
        outside the position limits; return max(joint rate / limit) (velocity, and the
        square root for accelerations: the time-scaling factor that would be needed)."""
        n = max(2, int(math.ceil(traj.duration / self.check_dt)) + 1)
        times = traj.start_time + np.linspace(0.0, traj.duration, n)
        st = traj.sample_many(times)
        Ts = np.empty((n, 4, 4))
        if transforms_from_poses(st.position, st.orientation, Ts) >= 0:
            raise ValueError('the path has a quaternion of zero norm')  # never: unit by build
        Q, bad = self.kin.ik_path(Ts, traj.branch, q0)
        if bad >= 0:
            where = np.round(st.position[bad], 4).tolist()
            raise PoseRejected('unreachable', f'the path leaves the workspace at '
                                              f't = {times[bad] - traj.start_time:.3f} s '
                                              f'(position {where} m)')  # fmt: skip
        meas = self.kin.singularity(Q)
        mins = np.array([meas.wrist.min(), meas.elbow.min(), meas.shoulder.min()])
        for i, name in enumerate(('wrist', 'elbow', 'shoulder')):
            if mins[i] < self.thresholds[i]:
                k = int(np.argmin(meas[i]))
                raise PoseRejected('singularity', f'the path passes the {name} singularity at '
                                                  f't = {times[k] - traj.start_time:.3f} s '
                                                  f'({name} measure {meas[i][k]:.3g} < '
                                                  f'{self.thresholds[i]:.3g})')  # fmt: skip
        jl = self.joint_limits
        # a branch-consistent IK moves each joint at most (max rate x dt) per sample; more is
        # a jump through a singularity that the sampling stepped over
        dt = traj.duration / (n - 1) if n > 1 else 0.0
        steps = np.abs(np.diff(Q, axis=0))
        jump = steps > 4.0 * jl.velocity * max(dt, 1e-9) + 1e-6
        if jump.any():
            k, j = map(int, np.argwhere(jump)[0])
            raise PoseRejected('singularity', f'joint {j + 1} jumps by {steps[k, j]:.3g} rad at '
                                              f't = {times[k] - traj.start_time:.3f} s: the '
                                              'path crosses a singularity')  # fmt: skip
        low = (Q < jl.position_min) & (Q < q0 - 1e-9)
        high = (Q > jl.position_max) & (Q > q0 + 1e-9)
        if (low | high).any():
            k, j = map(int, np.argwhere(low | high)[0])
            raise PoseRejected('joint_limit', f'joint {j + 1} reaches {math.degrees(Q[k, j]):.2f} '
                                              f'deg at t = {times[k] - traj.start_time:.3f} s, '
                                              f'outside [{math.degrees(jl.position_min[j]):.1f}, '
                                              f'{math.degrees(jl.position_max[j]):.1f}] deg')
        _, J, D, E = self.kin.jacobian_terms(Q)
        qd = np.linalg.solve(J, st.velocity[..., None])[..., 0]
        jj, kk = np.triu_indices(6, 1)
        jdqd = (np.einsum('nip,np->ni', D, qd[:, jj] * qd[:, kk])
                + np.einsum('nij,nj->ni', E, qd * qd))  # fmt: skip
        qdd = np.linalg.solve(J, (st.acceleration - jdqd)[..., None])[..., 0]
        rv = float(np.max(np.abs(qd) / jl.velocity))
        ra = float(np.max(np.abs(qdd) / jl.acceleration))
        traj.path_t = times
        traj.path_q = Q
        traj.min_measures = mins
        return max(rv, math.sqrt(ra))
