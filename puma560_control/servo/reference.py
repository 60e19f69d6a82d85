"""
The servo's one active reference (:class:`ActiveReference`): a joint
:class:`~.trajectory.Trajectory` or a :class:`~.cartesian_trajectory.CartesianTrajectory`
of the tool frame, and the switching between the two kinds. No ROS.

A new goal replaces the active reference from its state at the goal's time (q, qd, qdd
continuous): a joint goal from the joint state of the active reference (a Cartesian one's by
IK on its path's branch, :func:`~.cartesian_trajectory.cartesian_to_joint`), a target pose
from the pose, twist and rate of the active reference (a joint one's by FK,
:func:`~.cartesian_trajectory.joint_to_cartesian`), planned by the
:class:`~.cartesian_trajectory.CartesianPlanner`. A restart (the first state, states back
after an outage) starts over from the measured state, at rest: a jerk-limited stop, then a
hold (:func:`~.trajectory.reference_from_state`).

With ``cartesian_tracking: joint`` (the IK baseline) each period's joint reference is the
Cartesian sample by IK on the path's branch (:meth:`ActiveReference.ik`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from puma560_control.servo.cartesian_trajectory import (
    CartesianPlanner,
    CartesianTrajectory,
    PoseRejected,
    PoseTarget,
    cartesian_to_joint,
    joint_to_cartesian,
    path_to_joint,
)
from puma560_control.servo.trajectory import (
    Goal,
    GoalRejected,
    JointLimits,
    Trajectory,
    TrajectoryPoint,
    reference_from_state,
    stop_trajectory,
)
from puma560_dynamics.operational import SingularityThresholds
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['ActiveReference', 'points_of', 'reference_start', 'target_start', 'NO_THRESHOLDS']

NO_THRESHOLDS = SingularityThresholds(0.0, 0.0, 0.0)  # a checked path's IK: no refusal
# [s] of state time: targets taken closer than this to the last one logged (a stream) get no
# line of their own (a line costs the loop ~0.5 ms of the interpreter lock: rclpy's logger);
# they are counted in the next line and in the status line's target poses
POSE_LINE_INTERVAL_S = 1.0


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


def reference_start(kin: ToolKinematics, traj: Trajectory | CartesianTrajectory, t: float,
                    q: np.ndarray):  # fmt: skip
    """(CartesianState, q (6,) [rad]) of the reference ``traj`` at t [s]: a Cartesian
    reference's sample and its joint angles by IK on its branch, nearest the measured ``q``
    (PoseRejected where J is singular or the sample is out of reach); a joint reference's
    sample and its FK. One function for the servo and its planning process
    (:mod:`~.plan_worker`), so that both compute the same start to the bit."""
    if isinstance(traj, CartesianTrajectory):
        s = traj.sample(t)
        return s, cartesian_to_joint(kin, s, q, traj.branch, thresholds=NO_THRESHOLDS)[0]
    qr, qdr, qddr = traj.sample(t)
    return joint_to_cartesian(kin, qr, qdr, qddr), qr


def target_start(kin: ToolKinematics, traj: Trajectory | CartesianTrajectory, t: float,
                 q: np.ndarray):  # fmt: skip
    """:func:`reference_start`, its PoseRejected given the reason 'start' (what a target
    planned from there is refused with, the same text wherever it is computed)."""
    try:
        return reference_start(kin, traj, t, q)
    except PoseRejected as exc:
        raise PoseRejected('start', f'the active reference has no Cartesian state here '
                                    f'({exc})') from None  # fmt: skip


class ActiveReference:
    """
    The active reference ``traj`` and the last period's joint reference ``ref`` ((q_d,
    qd_d, qdd_d) (6,) each, or None before the first period).

    kin: the tool kinematics; limits: the joint limits; planner: the Cartesian planner;
    log: (info, warn, error); stats: the servo's counters (``goals``, ``poses``,
    ``stretched_goals``, ``stops_beyond_limits``, ``ik_failures``, ``holds``).
    """

    def __init__(self, kin: ToolKinematics, limits: JointLimits, planner: CartesianPlanner,
                 log, stats: dict):  # fmt: skip
        self.kin = kin
        self.limits = limits
        self.planner = planner
        self.log = log
        self.stats = stats
        self.traj: Trajectory | CartesianTrajectory | None = None
        self.ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pose_line_t = -math.inf  # the state time of the last 'target_pose accepted'
        self._poses_unlogged = 0  # targets taken since, without their own line

    @property
    def cartesian(self) -> bool:
        """Whether the active reference is Cartesian."""
        return isinstance(self.traj, CartesianTrajectory)

    def set(self, traj: Trajectory) -> None:
        """Make a joint trajectory the active reference (a stop that cannot end inside the
        position limits is logged and counted)."""
        self.traj = traj
        if traj.beyond_limits:
            self.stats['stops_beyond_limits'] += 1
            self.log.warn('the measured velocity cannot be stopped within the position limits '
                          f'(acceleration and jerk limits): the stop ends at '
                          f'{np.round(traj.final_position, 4).tolist()} rad')  # fmt: skip

    def restart(self, q: np.ndarray, qd: np.ndarray, stamp: float) -> None:
        """Start over from the measured state q [rad], qd [rad/s] at ``stamp`` [s]."""
        self.set(reference_from_state(q, qd, stamp, self.limits))

    # -- the state of the active reference, in either kind --------------------------------
    def joint_start(self, t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q [rad], qd [rad/s], qdd [rad/s^2]) of the active reference at t [s]: a
        Cartesian reference's by IK on its branch, angles nearest the measured ``q``
        (PoseRejected where J is singular)."""
        traj = self.traj
        if isinstance(traj, CartesianTrajectory):
            return cartesian_to_joint(self.kin, traj.sample(t), q, traj.branch,
                                      thresholds=NO_THRESHOLDS)  # fmt: skip
        return traj.sample(t)

    def cartesian_start(self, t: float, q: np.ndarray):
        """(CartesianState, q (6,) [rad]) of the active reference at t [s] (a Cartesian
        reference's joint angles by IK nearest the measured ``q``)."""
        return reference_start(self.kin, self.traj, t, q)

    # -- goals ---------------------------------------------------------------------------
    def joint_goal(self, goal: Goal, t: float, q: np.ndarray) -> Trajectory:
        """The trajectory of a validated joint goal from the active reference's state at
        t [s] (GoalRejected, or ValueError, if it has none or from_goal refuses); not yet
        taken (:meth:`take_joint_goal`)."""
        try:
            start = self.joint_start(t, q)
        except PoseRejected as exc:
            raise GoalRejected(f'the active Cartesian reference has no joint state here '
                               f'({exc})') from None  # fmt: skip
        return Trajectory.from_goal(goal, t, start, self.limits)

    def take_joint_goal(self, goal: Goal, traj: Trajectory, t: float, log: bool = True
                        ) -> list[tuple[str, str]]:  # fmt: skip
        """Make ``traj`` (of ``goal``, planned at t [s]) the active reference; its log lines
        ((level, text): 'info', 'warn') logged, or only returned with ``log=False`` (the
        period's thread: the planning thread logs them)."""
        self.traj = traj
        self.stats['goals'] += 1
        lines = [('info', f'goal accepted: {len(goal.times)} point(s), ends at '
                          f'{traj.end_time - t:.3f} s from now')]  # fmt: skip
        if traj.stretched:
            self.stats['stretched_goals'] += 1
            late = traj.end_time - t - goal.times[-1]
            shown = ', '.join(f'{k}: {gap:.3f} s -> {actual:.3f} s'
                              for k, gap, actual in traj.stretched[:5])  # fmt: skip
            more = f' (+{len(traj.stretched) - 5} more)' if len(traj.stretched) > 5 else ''
            lines.append(('warn',
                f'goal timing stretched: {len(traj.stretched)} of {len(goal.times)} '
                f'segment(s) too short for the velocity/acceleration/jerk limits (segment '
                f'{shown}{more}); the goal ends {late:.3f} s later than requested'))
        if log:
            self.emit(lines)
        return lines

    def emit(self, lines) -> None:
        """Log (level, text) lines (one call site per level: rclpy's logger refuses one
        site logging at two severities)."""
        for level, text in lines:
            if level == 'warn':
                self.log.warn(text)
            else:
                self.log.info(text)

    def plan_pose(self, target: PoseTarget, t: float, q: np.ndarray,
                  plan=None) -> CartesianTrajectory:  # fmt: skip
        """The plan of a validated target from the active reference's state at t [s]; not
        yet taken (:meth:`take_pose`). PoseRejected with its reason. ``plan``: what plans
        it (target, t, start, q_start), default the planner's ``plan`` (a planning process's
        equal one: :class:`~.plan_worker.PlanWorker`)."""
        start, q_start = target_start(self.kin, self.traj, t, q)
        return (plan or self.planner.plan)(target, t, start, q_start)

    def take_pose(self, target: PoseTarget, traj: CartesianTrajectory, t: float,
                  log: bool = True) -> list[tuple[str, str]]:  # fmt: skip
        """Make the plan ``traj`` of ``target`` (planned at t [s]) the active reference; its
        log line logged, or only returned with ``log=False``; none for a target within
        POSE_LINE_INTERVAL_S of the last one with a line (counted in the next)."""
        self.traj = traj
        self.stats['goals'] += 1
        self.stats['poses'] += 1
        if t - self._pose_line_t < POSE_LINE_INTERVAL_S:  # streamed targets: counted only
            self._poses_unlogged += 1
            return []
        p, o = np.round(target.position, 4).tolist(), np.round(target.orientation, 4).tolist()
        slow = f', slowed down {traj.slowdown:.2f} x for the joint rates' if traj.slowdown > 1 \
            else ''  # fmt: skip
        more = (f' ({self._poses_unlogged} more accepted since the last such line)'
                if self._poses_unlogged else '')  # fmt: skip
        self._pose_line_t, self._poses_unlogged = t, 0
        lines = [('info', f'target_pose accepted: {p} m, {o} in {target.frame_id}, ends at '
                          f'{traj.end_time - t:.3f} s from now{slow}{more}')]  # fmt: skip
        if log:
            self.emit(lines)
        return lines

    def pose(self, target: PoseTarget, t: float, q: np.ndarray) -> CartesianTrajectory:
        """Plan a validated target from the active reference's state at t [s] and make it
        the active reference, logged; PoseRejected with its reason (nothing changed)."""
        traj = self.plan_pose(target, t, q)
        self.take_pose(target, traj, t)
        return traj

    def stop(self, t: float, q: np.ndarray) -> tuple[np.ndarray, float]:
        """
        Stop the active joint or Cartesian motion and hold (servo_node's ``~/hold``): from
        the active reference's joint state at t [s] (a Cartesian one by IK on its branch,
        nearest the measured ``q``) a time-optimal jerk-limited stop in joint space
        (:func:`~.trajectory.stop_trajectory`), then a hold where it ends, logged and counted
        (``holds``). A new goal or target resumes from there. Returns (held q (6,) [rad],
        stop duration [s]); ValueError (no joint image of the reference) changes nothing.
        """
        try:
            start = self.joint_start(t, q)
        except PoseRejected as exc:
            raise ValueError(f'the active Cartesian reference has no joint state here '
                             f'({exc})') from None  # fmt: skip
        traj = stop_trajectory(start, t, self.limits)
        self.set(traj)
        self.stats['holds'] += 1
        duration = traj.end_time - t
        self.log.info(f'hold: stopping in {duration:.3f} s, holding at '
                      f'{np.round(np.rad2deg(traj.final_position), 3).tolist()} deg')
        return traj.final_position.copy(), duration

    # -- the IK baseline -----------------------------------------------------------------
    def ik(self, q: np.ndarray, s, traj: CartesianTrajectory):
        """The baseline's joint reference for the Cartesian sample ``s`` of ``traj``: IK on
        the path's branch, angles nearest the last reference (a checked path is solvable;
        if a sample is not, the last reference position at rest, counted). The sample and
        the path are trusted (:func:`~.cartesian_trajectory.path_to_joint`)."""
        near = self.ref[0] if self.ref is not None else q
        try:
            return path_to_joint(self.kin, s, near, traj.branch, thresholds=NO_THRESHOLDS)
        except ValueError:
            self.stats['ik_failures'] += 1
            zeros = np.zeros(6)
            return near.copy(), zeros, zeros.copy()
