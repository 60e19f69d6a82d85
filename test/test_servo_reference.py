"""
The active reference alone (puma560_control.servo.reference.ActiveReference): restarts from
the measured state, joint goals and target poses replacing each other from the active
reference's state (continuous across the switch), and the IK baseline's per-period joint
reference, which must be cartesian_to_joint's to the bit (it skips the input checks, not the
arithmetic). No ROS.
"""

import numpy as np
import pytest

from puma560_control.servo.cartesian_trajectory import (
    CartesianPlanner,
    CartesianTrajectory,
    PoseRejected,
    cartesian_to_joint,
    joint_to_cartesian,
    path_to_joint,
    validate_pose,
)
from puma560_control.servo.reference import NO_THRESHOLDS, ActiveReference
from puma560_control.servo.servo_stats import ServoStats
from puma560_control.servo.trajectory import (
    PUMA560_LIMITS,
    Trajectory,
    TrajectoryPoint,
    validate_goal,
)
from puma560_dynamics.rotations import exp_so3, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

KIN = ToolKinematics()
NAMES = [f'joint_{i}' for i in range(1, 7)]
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])


class Log:
    def __init__(self):
        self.lines = []
        self.info = lambda m: self.lines.append(('info', m))
        self.warn = lambda m: self.lines.append(('warn', m))
        self.error = lambda m: self.lines.append(('error', m))


def reference(q=Q0):
    log, stats = Log(), ServoStats()
    r = ActiveReference(KIN, PUMA560_LIMITS, CartesianPlanner(KIN), log, stats)
    r.restart(q, np.zeros(6), 0.0)
    return r, log, stats


def target(q=Q0, dp=(0.0, 0.32, -0.24), deg=30.0):
    T = KIN.fk(q)
    R = exp_so3(np.deg2rad(deg) * np.array([0.0, 0.0, 1.0])) @ T[:3, :3]
    return validate_pose(T[:3, 3] + dp, quat_from_matrix(R))


def joint_goal(q, t=1.0):
    return validate_goal(NAMES, [TrajectoryPoint(list(q), [0.0] * 6, [0.0] * 6, t)], NAMES,
                         PUMA560_LIMITS)  # fmt: skip


def test_a_restart_holds_the_measured_state():
    r, _, _ = reference()
    assert isinstance(r.traj, Trajectory) and not r.cartesian
    q, qd, qdd = r.traj.sample(0.5)
    np.testing.assert_array_equal(q, Q0)
    np.testing.assert_array_equal(qd, np.zeros(6))


def test_a_pose_starts_from_the_joint_reference_and_a_joint_goal_from_the_pose():
    r, log, stats = reference()
    traj = r.pose(target(), 0.0, Q0)
    assert r.cartesian and isinstance(traj, CartesianTrajectory)
    assert stats['goals'] == 1 and stats['poses'] == 1
    assert log.lines[-1][1].startswith('target_pose accepted')
    s0 = joint_to_cartesian(KIN, Q0, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(traj.sample(0.0).position, s0.position, atol=1e-12)
    t = 0.5 * traj.duration  # mid-motion: moving
    q_meas = r.joint_start(t, Q0)[0] + 1e-3  # the arm a little off its reference
    start = r.joint_start(t, q_meas)
    want = cartesian_to_joint(KIN, traj.sample(t), q_meas, traj.branch,
                              thresholds=NO_THRESHOLDS)  # fmt: skip
    for a, b in zip(start, want, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.abs(start[1]).max() > 0.01  # the switch is taken while moving
    jt = r.joint_goal(joint_goal(Q0, 3.0), t, q_meas)
    r.take_joint_goal(joint_goal(Q0, 3.0), jt, t)
    assert not r.cartesian and stats['goals'] == 2
    for a, b in zip(jt.sample(t), start, strict=True):  # continuous: q, qd, qdd
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_a_stretched_goal_is_logged_and_counted():
    r, log, stats = reference()
    goal = joint_goal(Q0 + 0.5, 0.05)  # 0.5 rad in 50 ms: beyond the limits
    traj = r.joint_goal(goal, 0.0, Q0)
    r.take_joint_goal(goal, traj, 0.0)
    assert stats['stretched_goals'] == 1
    assert 'goal timing stretched' in log.lines[-1][1]


def test_the_ik_baseline_is_cartesian_to_joint_to_the_bit():
    r, _, stats = reference()
    traj = r.pose(target(), 0.0, Q0)
    r.ref = None
    for t in np.linspace(0.0, traj.duration, 23):
        s = traj.sample(t)
        near = r.ref[0] if r.ref is not None else Q0
        got = r.ik(Q0, s, traj)
        want = cartesian_to_joint(KIN, s, near, traj.branch, thresholds=NO_THRESHOLDS)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(path_to_joint(KIN, s, near, traj.branch), cartesian_to_joint(
                KIN, s, near, traj.branch), strict=True):  # fmt: skip
            np.testing.assert_array_equal(a, b)
        r.ref = got
    assert stats['ik_failures'] == 0


def test_an_unsolvable_sample_holds_the_last_reference_and_is_counted():
    r, _, stats = reference()
    traj = r.pose(target(), 0.0, Q0)
    s = traj.sample(0.0)
    far = s._replace(position=np.array([5.0, 0.0, 0.0]))  # 5 m away: out of reach
    with pytest.raises(PoseRejected, match='unreachable'):
        path_to_joint(KIN, far, Q0, traj.branch)
    r.ref = (Q0 + 0.1, np.ones(6), np.ones(6))
    q, qd, qdd = r.ik(Q0, far, traj)
    np.testing.assert_array_equal(q, Q0 + 0.1)
    assert not qd.any() and not qdd.any() and stats['ik_failures'] == 1


def test_the_compiled_ik_of_the_baseline_is_ik_branchs_to_the_bit():
    """ik_branch_checked (compiled) against ik_branch (the same kernel run as Python) on
    random poses, every branch, with and without a tool offset."""
    T6 = np.eye(4)
    T6[:3, :3] = exp_so3([0.1, 0.3, -0.2])
    T6[:3, 3] = (0.01, 0.02, 0.12)
    rng = np.random.default_rng(560)
    solved = 0
    for kin in (KIN, ToolKinematics(tool=T6)):
        for _ in range(100):
            q = rng.uniform(-2.5, 2.5, 6)
            T, near = kin.fk(q), q + rng.normal(0.0, 0.3, 6)
            for branch in ((1, 1, 1), (1, -1, 1), (-1, 1, -1), (-1, -1, -1)):
                try:
                    want = kin.ik_branch(T, branch, near)
                except ValueError as exc:
                    with pytest.raises(ValueError, match=str(exc)[:20]):
                        kin.ik_branch_checked(T, tuple(map(float, branch)), near)
                    continue
                got = kin.ik_branch_checked(T, tuple(map(float, branch)), near)
                np.testing.assert_array_equal(got, want)
                solved += 1
    assert solved > 400


def test_streamed_targets_share_one_line_a_second():
    """Targets taken less than POSE_LINE_INTERVAL_S (state time) after the last logged one
    are counted, not logged one by one; the next line says how many."""
    r, log, stats = reference()
    for k in range(12):  # 10 Hz
        t = 0.1 * k
        r.pose(target(), t, r.joint_start(t, Q0)[0])
    accepted = [m for _, m in log.lines if m.startswith('target_pose accepted')]
    assert stats['poses'] == 12 and len(accepted) == 2
    assert 'more accepted' not in accepted[0]
    assert accepted[1].endswith('(9 more accepted since the last such line)')
