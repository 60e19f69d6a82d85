"""
Cartesian goals (puma560_control.servo.cartesian_trajectory):
validation reasons, the planned straight line
and slerp, the limits, replacement without a jump (Cartesian by Cartesian, streamed,
Cartesian by joint and back), and the task_terms layout.

Tolerances: ruckig's profiles are exact polynomials, so the straight line and the slerp hold
to rounding (1e-12 m, 1e-9 rad on a 0.4 m / 30 deg motion) and the limits to 1e-9 relative.
Jerk is the finite difference of the acceleration over dt = 1 ms, a mean over the
interval and so within the limit. Continuity across a replacement at t: the states at t
agree to 1e-12 (the new profile starts from the old one's sample), and samples at t -+ dt
differ by at most 2 dt times the bound on the derivative (velocity, acceleration, jerk limit
of the axes, sqrt(3) x for the vector norm), plus 1e-9.
"""

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from puma560_control.servo.cartesian_trajectory import (
    CARTESIAN_LIMITS,
    REASONS,
    CartesianLimits,
    CartesianPlanner,
    PoseRejected,
    cartesian_to_joint,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import (
    PUMA560_LIMITS,
    GoalRejected,
    TrajectoryPoint,
    validate_goal,
)
from puma560_control.wire.task_terms import SIZE, TaskSource, source_mismatch
from puma560_control.wire.terms_msg import (
    TASK_LAYOUT,
    pack_terms,
    parse,
    terms_data,
    unpack_terms,
)
from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import DAMPING_ONSET, MAX_DAMPING, task_terms
from puma560_dynamics.rotations import exp_so3, log_so3, matrix_from_quat, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

KIN = ToolKinematics()
PLANNER = CartesianPlanner(KIN)
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
T0 = KIN.fk(Q0)
DP = np.array([0.0, 0.32, -0.24])  # 0.4 m
ROT = np.deg2rad(30.0) * np.array([0.0, 0.0, 1.0])
NAMES = [f'joint_{i}' for i in range(1, 7)]
DT = 1e-3


def rest(q):
    return joint_to_cartesian(KIN, q, np.zeros(6), np.zeros(6))


def target(dp=DP, rot=ROT, T=T0):
    return validate_pose(T[:3, 3] + dp, quat_from_matrix(exp_so3(rot) @ T[:3, :3]))


def plan(tgt, q=Q0, planner=PLANNER, t0=0.0):
    return planner.plan(tgt, t0, rest(q), q)


def dense(traj, t0=None, t1=None, dt=DT):
    t = np.arange(traj.start_time if t0 is None else t0,
                  (traj.end_time if t1 is None else t1) + dt / 2, dt)  # fmt: skip
    return t, traj.sample_many(t)


# -- validation ----------------------------------------------------------------------------



def test_sample_many_is_sample_at_each_time():
    """The batch sampling of the planner's path check gives, row by row, exactly what
    sample(t) gives: before the start, along the path, after the end."""
    traj = plan(target(), t0=0.25)
    t = np.concatenate([[0.0, 0.25], np.linspace(0.25, traj.end_time, 37)[1:-1],
                        [traj.end_time, traj.end_time + 1.0]])  # fmt: skip
    many = traj.sample_many(t)
    for k, tk in enumerate(t):
        one = traj.sample(float(tk))
        for name in ('position', 'orientation', 'velocity', 'acceleration'):
            assert np.array_equal(getattr(many, name)[k], getattr(one, name)), (name, tk)
    with pytest.raises(ValueError, match='finite'):
        traj.sample_many([0.3, math.nan])

def test_validate_pose_accepts_and_normalises():
    p = validate_pose([0.5, 0.1, 0.4], [0.0, 0.0, -0.7071, -0.7071])
    assert p.frame_id == 'base_link'
    np.testing.assert_allclose(p.orientation, [0.0, 0.0, 1 / math.sqrt(2), 1 / math.sqrt(2)],
                               atol=1e-15)  # fmt: skip
    msg = SimpleNamespace(position=SimpleNamespace(x=0.5, y=0.1, z=0.4),
                          orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))  # fmt: skip
    p = validate_pose(msg.position, msg.orientation, 'base_link')
    np.testing.assert_array_equal(p.position, [0.5, 0.1, 0.4])
    np.testing.assert_allclose(p.matrix, np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.1],
                                                   [0, 0, 1, 0.4], [0, 0, 0, 1.0]]))  # fmt: skip


@pytest.mark.parametrize('position, orientation, frame, reason', [
    ([0.5, 0.1, 0.4], [0.0, 0.0, 0.0, 0.9], 'base_link', 'quaternion'),
    ([0.5, 0.1, 0.4], [0.0, 0.0, 0.0, 0.0], 'base_link', 'quaternion'),
    ([0.5, 0.1, 0.4], [np.nan, 0.0, 0.0, 1.0], 'base_link', 'quaternion'),
    ([0.5, 0.1, 0.4], [0.0, 0.0, 1.0], 'base_link', 'quaternion'),
    ([0.5, 0.1, 0.4], ['a', 0.0, 0.0, 1.0], 'base_link', 'quaternion'),
    ([0.5, 0.1, 0.4], [0.0, 0.0, 0.0, 1.0], 'world', 'frame'),
    ([0.5, 0.1, 0.4], [0.0, 0.0, 0.0, 1.0], '', 'frame'),
    ([0.5, 0.1, 0.4], [0.0, 0.0, 0.0, 1.0], None, 'frame'),
    ([0.5, np.inf, 0.4], [0.0, 0.0, 0.0, 1.0], 'base_link', 'position'),
    ([0.5, 0.1], [0.0, 0.0, 0.0, 1.0], 'base_link', 'position'),
])  # fmt: skip
def test_validate_pose_rejections(position, orientation, frame, reason):
    with pytest.raises(PoseRejected) as exc:
        validate_pose(position, orientation, frame)
    assert exc.value.reason == reason
    assert isinstance(exc.value, GoalRejected) and isinstance(exc.value, ValueError)
    assert str(exc.value).startswith(reason)


def far_target():
    return validate_pose([1.5, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0])


def through_column():
    """The mirror image of the start across the base: the straight line passes the z1
    axis closer than |d2 + d3| = 0.15 m."""
    p = T0[:3, 3] * [-1.0, -1.0, 1.0]
    return validate_pose(p, quat_from_matrix(T0[:3, :3]))


def wrist_flip():
    """q5 from 45 to -20 deg (a pure wrist rotation through q5 = 0)."""
    q = Q0.copy()
    q[4] = math.radians(-20.0)
    T = KIN.fk(q)
    return validate_pose(T[:3, 3], quat_from_matrix(T[:3, :3]))


def near_stretch():
    """Outward along the upper arm until the elbow is 3 deg from full stretch."""
    a3, d4 = KIN.geometry[1], KIN.geometry[4]
    q = Q0.copy()
    q[2] = math.pi / 2 - math.atan2(a3, d4) - math.radians(3.0)
    T = KIN.fk(q)
    return validate_pose(T[:3, 3], quat_from_matrix(T[:3, :3]))


def past_joint5_limit():
    q = Q0.copy()
    q[4] = math.radians(110.0)  # limit 100 deg
    T = KIN.fk(q)
    return validate_pose(T[:3, 3], quat_from_matrix(T[:3, :3]))


@pytest.mark.parametrize('make, reason, words', [
    (far_target, 'unreachable', 'target'),
    (through_column, 'unreachable', 'leaves the workspace'),
    (wrist_flip, 'singularity', 'wrist'),
    (near_stretch, 'singularity', 'elbow'),
    (past_joint5_limit, 'joint_limit', 'joint 5'),
])  # fmt: skip
def test_planner_rejections(make, reason, words):
    with pytest.raises(PoseRejected, match=words) as exc:
        plan(make())
    assert exc.value.reason == reason


def test_rejected_at_a_singular_start():
    q = np.zeros(6)  # the zero pose: wrist singular
    with pytest.raises(PoseRejected, match='wrist-singular') as exc:
        plan(target(T=KIN.fk(q)), q=q)
    assert exc.value.reason == 'start'


def test_joint_rates_slow_the_path_down_or_reject_it():
    fast = CartesianLimits(3.0, 60.0, 3000.0, 10.0, 250.0, 12000.0)
    traj = plan(target(), planner=CartesianPlanner(KIN, fast))
    assert traj.slowdown > 1.0
    for t, q_near in zip(traj.path_t, traj.path_q, strict=True):
        _, qd, qdd = cartesian_to_joint(KIN, traj.sample(t), q_near)
        assert np.all(np.abs(qd) <= PUMA560_LIMITS.velocity * (1 + 1e-6))
        assert np.all(np.abs(qdd) <= PUMA560_LIMITS.acceleration * (1 + 1e-6))
    with pytest.raises(PoseRejected, match='joint rates') as exc:
        plan(target(), planner=CartesianPlanner(KIN, fast, max_replans=0))
    assert exc.value.reason == 'joint_rate'


def test_rejected_when_ruckig_cannot_plan():
    """1e-5 m/s for 0.4 m is 11 h, beyond ruckig's longest trajectory (7600 s)."""
    slow = CartesianLimits(1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5)
    with pytest.raises(PoseRejected, match='ruckig') as exc:
        plan(target(), planner=CartesianPlanner(KIN, slow))
    assert exc.value.reason == 'planning'


def test_reasons_are_documented():
    assert set(REASONS) == {'quaternion', 'frame', 'position', 'state', 'start', 'unreachable',
                            'singularity', 'joint_limit', 'joint_rate', 'planning'}  # fmt: skip


# -- the path ------------------------------------------------------------------------------


def test_straight_line_and_slerp_with_one_path_parameter():
    tgt = target()
    traj = plan(tgt)
    assert 1.9 < traj.duration < 2.1  # defaults: 0.4 m in about 2 s
    t, st = dense(traj)
    s = (st.position - T0[:3, 3]) @ DP / (DP @ DP)  # position's path parameter
    np.testing.assert_allclose(st.position, T0[:3, 3] + np.outer(s, DP), rtol=0, atol=1e-12)
    for k in range(0, len(t), 20):
        phi = log_so3(matrix_from_quat(st.orientation[k]) @ T0[:3, :3].T)
        np.testing.assert_allclose(phi, s[k] * ROT, rtol=0, atol=1e-9)
    assert np.all(np.diff(s) >= -1e-15)
    assert s[0] == 0.0
    end = (traj.sample(traj.end_time - 1e-9).position - T0[:3, 3]) @ DP / (DP @ DP)
    assert end == pytest.approx(1.0, abs=1e-12)
    # velocity along the line, angular velocity about the fixed axis
    u = DP / np.linalg.norm(DP)
    v = st.velocity[:, :3]
    np.testing.assert_allclose(v - np.outer(v @ u, u), 0.0, atol=1e-12)
    w = st.velocity[:, 3:]
    np.testing.assert_allclose(w[:, :2], 0.0, atol=1e-12)


@pytest.mark.parametrize('field, value, shown', [
    ('velocity', 0.0, '0.0'), ('acceleration', -1.0, '-1.0'), ('jerk', math.inf, 'inf'),
    ('angular_velocity', math.nan, 'nan'), ('angular_acceleration', True, 'True'),
    ('angular_jerk', '12', "'12'"),
])  # fmt: skip
def test_cartesian_limits_validation(field, value, shown):
    """Each limit must be a finite number > 0; the error names the field and the value."""
    with pytest.raises(ValueError, match=rf'CartesianLimits\.{field} must be a number > 0, '
                                         rf'got {re.escape(shown)}$'):  # fmt: skip
        CartesianLimits(**{field: value})
    ok = CartesianLimits(**{field: 2})  # an int is taken, as a float
    assert getattr(ok, field) == 2.0 and isinstance(getattr(ok, field), float)
    slow = CARTESIAN_LIMITS.scaled(2.0)
    assert (slow.velocity, slow.acceleration, slow.jerk) == pytest.approx(
        (0.15, 0.15, 0.375))  # c, c^2, c^3


def test_limits_respected():
    lim = CARTESIAN_LIMITS
    traj = plan(target())
    t, st = dense(traj)
    assert np.linalg.norm(st.velocity[:, :3], axis=1).max() <= lim.velocity * (1 + 1e-9)
    assert np.linalg.norm(st.acceleration[:, :3], axis=1).max() <= lim.acceleration * (1 + 1e-9)
    assert np.linalg.norm(st.velocity[:, 3:], axis=1).max() <= lim.angular_velocity * (1 + 1e-9)
    jerk = np.diff(st.acceleration, axis=0) / DT
    assert np.linalg.norm(jerk[:, :3], axis=1).max() <= lim.jerk * (1 + 1e-9)
    assert np.linalg.norm(jerk[:, 3:], axis=1).max() <= lim.angular_jerk * (1 + 1e-9)
    # at least one of them is reached: time-optimal
    assert np.linalg.norm(st.velocity[:, :3], axis=1).max() > 0.999 * lim.velocity


def test_holds_the_target_at_rest():
    tgt = target()
    traj = plan(tgt)
    for t in (traj.end_time, traj.end_time + 1.0):
        s = traj.sample(t)
        np.testing.assert_allclose(s.position, tgt.position, atol=1e-12)
        assert abs(abs(s.orientation @ tgt.orientation) - 1.0) < 1e-12
        assert np.all(s.velocity == 0.0) and np.all(s.acceleration == 0.0)
    np.testing.assert_allclose(traj.sample(-1.0).position, T0[:3, 3])


def _continuity(old_sample, new, t):
    """new starts at t from old's state; t -+ dt stays within the derivative bounds."""
    a, b = old_sample(t), new.sample(t)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    lim = CARTESIAN_LIMITS
    before, after = old_sample(t - DT), new.sample(t + DT)
    k = 2 * DT * math.sqrt(3) * (1 + 1e-9)
    assert np.linalg.norm(after.position - before.position) <= k * lim.velocity + 1e-9
    assert np.linalg.norm(after.velocity[:3] - before.velocity[:3]) <= k * lim.acceleration + 1e-9
    assert np.linalg.norm(after.acceleration[:3] - before.acceleration[:3]) <= k * lim.jerk + 1e-9
    assert np.linalg.norm(after.velocity[3:] - before.velocity[3:]) <= \
        k * lim.angular_acceleration + 1e-9
    assert np.linalg.norm(after.acceleration[3:] - before.acceleration[3:]) <= \
        k * lim.angular_jerk + 1e-9


def test_replacing_a_motion_mid_way():
    first = plan(target())
    t_r = 0.9  # cruising along the first line
    s_r = first.sample(t_r)
    q_r = cartesian_to_joint(KIN, s_r, Q0)[0]
    second_target = target(dp=np.array([-0.15, 0.1, -0.1]), rot=np.deg2rad([10.0, 0.0, -10.0]))
    second = PLANNER.plan(second_target, t_r, s_r, q_r)
    _continuity(first.sample, second, t_r)
    # it ends on the new target, at rest, after a curve (not the straight line from s_r)
    end = second.sample(second.end_time)
    np.testing.assert_allclose(end.position, second_target.position, atol=1e-12)
    t, st = dense(second)
    d = second_target.position - s_r.position
    rel = st.position - s_r.position
    lateral = np.linalg.norm(rel - np.outer(rel @ d / (d @ d), d), axis=1)
    assert lateral.max() > 1e-3
    assert np.linalg.norm(st.velocity[:, :3], axis=1).max() <= \
        math.sqrt(3) * CARTESIAN_LIMITS.velocity * (1 + 1e-9)


def test_streamed_targets():
    """A target every 50 ms along a circle: each replaces the motion from its current
    reference state; the whole reference is C2 (jumps bounded as in _continuity)."""
    traj = plan(target(dp=np.array([0.0, 0.05, 0.0]), rot=np.zeros(3)))
    times, states = [], []
    t = 0.0
    q = Q0
    for k in range(1, 21):
        t_next = 0.05 * k
        tt = np.arange(t, t_next - DT / 2, DT)
        st = traj.sample_many(tt)
        times.append(tt)
        states.append(st)
        s_r = traj.sample(t_next)
        q = cartesian_to_joint(KIN, s_r, q)[0]
        ang = 0.4 * k
        tgt = target(dp=0.1 * np.array([0.0, math.sin(ang), math.cos(ang) - 1.0]), rot=np.zeros(3))
        new = PLANNER.plan(tgt, t_next, s_r, q)
        _continuity(traj.sample, new, t_next)
        traj, t = new, t_next
    pos = np.concatenate([s.position for s in states])
    vel = np.concatenate([s.velocity for s in states])
    k = DT * math.sqrt(3) * (1 + 1e-9)
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= k * math.sqrt(3) * 0.3 + 1e-9
    assert np.linalg.norm(np.diff(vel[:, :3], axis=0), axis=1).max() <= k * 0.6 * math.sqrt(3)


def test_joint_cartesian_conversions_round_trip():
    rng = np.random.default_rng(20)
    for _ in range(20):
        q = Q0 + rng.uniform(-0.3, 0.3, 6)
        qd, qdd = rng.uniform(-1, 1, 6), rng.uniform(-2, 2, 6)
        s = joint_to_cartesian(KIN, q, qd, qdd)
        q2, qd2, qdd2 = cartesian_to_joint(KIN, s, q)
        np.testing.assert_allclose(q2, q, atol=1e-10)
        np.testing.assert_allclose(qd2, qd, atol=1e-9)
        np.testing.assert_allclose(qdd2, qdd, atol=1e-8)
    with pytest.raises(PoseRejected) as exc:
        cartesian_to_joint(KIN, rest(np.zeros(6)), np.zeros(6))
    assert exc.value.reason == 'singularity'


def core(q0=Q0):
    """The servo's real core, holding q0 from t = 0."""
    c = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS),
                  Log(lambda m: None, lambda m: None, lambda m: None), clock=lambda: 0.0)
    at(c, 0.0, q0)
    return c


def at(c, t, q=Q0):
    """Give the core a measured state stamped t [s] (the time a goal then starts at)."""
    assert c.accept_state_values(np.array(q, dtype=float), np.zeros(6), round(t * 1e9))


def test_joint_goal_replaces_cartesian_motion_without_jump():
    c = core()
    c.send_pose(target())
    t_r = 1.0
    at(c, t_r - DT)
    before = c.joint_start(t_r - DT)
    at(c, t_r)
    at_r = c.joint_start(t_r)
    goal = validate_goal(NAMES, [TrajectoryPoint(list(Q0), [], [], 1.5)], NAMES, PUMA560_LIMITS)
    traj = c.send_joint_goal(goal)
    assert not c.cartesian
    assert not traj.start_clamped  # the Cartesian path kept the joint rates within limits
    for x, y in zip(at_r, traj.sample(t_r), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    after = traj.sample(t_r + DT)
    lim = PUMA560_LIMITS
    np.testing.assert_array_less(np.abs(after[0] - before[0]), 2 * DT * lim.velocity + 1e-9)
    np.testing.assert_array_less(np.abs(after[1] - before[1]), 2 * DT * lim.acceleration + 1e-9)
    # the Cartesian state of the joint motion at t_r is the old Cartesian state
    s_old = plan(target()).sample(t_r)
    s_new = joint_to_cartesian(KIN, *traj.sample(t_r))
    for name in ('position', 'velocity', 'acceleration'):
        np.testing.assert_allclose(getattr(s_new, name), getattr(s_old, name), rtol=0,
                                   atol=1e-9)  # fmt: skip
    assert abs(s_new.orientation @ s_old.orientation) == pytest.approx(1.0, abs=1e-12)


def test_cartesian_goal_replaces_joint_motion_without_jump():
    c = core()
    q1 = Q0 + np.deg2rad([10.0, 5.0, -5.0, 10.0, -10.0, 20.0])
    goal = validate_goal(NAMES, [TrajectoryPoint(list(q1), [], [], 1.5)], NAMES, PUMA560_LIMITS)
    jt = c.send_joint_goal(goal)
    t_r = 0.7
    at(c, t_r, jt.sample(t_r)[0])
    ct = c.send_pose(target())
    assert c.cartesian and c.traj is ct
    s_joint = joint_to_cartesian(KIN, *jt.sample(t_r))
    for x, y in zip(s_joint, ct.sample(t_r), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    for x, y in zip(c.joint_start(t_r), jt.sample(t_r), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)


def test_rejected_goals_change_nothing():
    c = core()
    active = c.send_pose(target())
    at(c, 0.5)
    for make in (far_target, through_column, wrist_flip, near_stretch, past_joint5_limit):
        with pytest.raises(PoseRejected):
            c.send_pose(make())
        assert c.traj is active
        assert not c.accept_pose(make().position, make().orientation)
        assert c.traj is active
    # a joint goal whose waypoint velocity carries joint 5 past its limit
    q_end = Q0.copy()
    q_end[4] = math.radians(99.0)
    bad = validate_goal(NAMES, [TrajectoryPoint(list(q_end), [0.0] * 4 + [-3.9, 0.0], [], 1.0)],
                        NAMES, PUMA560_LIMITS)  # fmt: skip
    with pytest.raises(GoalRejected, match='joint 5'):
        c.send_joint_goal(bad)
    assert c.traj is active
    assert c.stats['poses'] == 1 and c.stats['rejected_poses'] == 5


# -- the task blocks of dynamics_terms -------------------------------------------------------

SOURCE = TaskSource.of(None, DAMPING_ONSET, MAX_DAMPING)


def full_data(tt, stamp):
    A, B, C, g = ExplicitModel('full', 'table_a3').terms(tt.q)
    return terms_data(A, B, C, g, tt.q, stamp, tt, SOURCE)


def test_task_blocks_pack_parse():
    """The task blocks follow the joint-space ones (TASK_LAYOUT: labelled, strides the
    running offsets) and come back bit for bit, with the source they were computed for."""
    model = ExplicitModel('full', 'table_a3')
    for q in (Q0, np.zeros(6)):
        tt = task_terms(KIN, model.A(q), q)
        data = full_data(tt, 12.5)
        assert data.shape == (175 + SIZE,) == (429,)
        back = parse(data.copy())
        assert back.stamp == 12.5
        for name in ('q', 'J', 'Jbar', 'Lambda', 'D', 'E', 'measures'):
            np.testing.assert_array_equal(getattr(back.task, name), getattr(tt, name))
        assert back.task.damping == tt.damping
        np.testing.assert_array_equal(back.source, SOURCE.values())
        assert source_mismatch(back.source, SOURCE.values()) is None
    offsets = [st for _, _, st in TASK_LAYOUT]
    sizes = [sz for _, sz, _ in TASK_LAYOUT]
    assert offsets == list(np.cumsum([0] + sizes[:-1]))


_J, _JBAR, _LAMBDA, _DAMPING = 175, 175 + 36, 175 + 72, 175 + 36 * 3 + 90 + 36 + 3


@pytest.mark.parametrize('mutate, words', [
    (lambda d: d[:-1], 'expected 175 or 429'),
    (lambda d: np.where(np.arange(429) == _J + 10, np.nan, d), 'J contains NaN'),
    (lambda d: np.where(np.arange(429) == _LAMBDA + 1, d + 1.0, d), 'Lambda is not symmetric'),
    (lambda d: np.where(np.arange(429) == _DAMPING, -1.0, d), 'damping'),
    (lambda d: np.where(np.arange(429) == _JBAR + 2, d + 0.1, d), 'J Jbar'),
    (lambda d: np.where(np.arange(429) == 428, np.nan, d), 'source'),
])  # fmt: skip
def test_task_blocks_rejected(mutate, words):
    tt = task_terms(KIN, ExplicitModel('full', 'table_a3').A(Q0), Q0)
    with pytest.raises(ValueError, match=words):
        parse(mutate(full_data(tt, 1.0)))


def test_task_blocks_layout_and_source_checked():
    tt = task_terms(KIN, ExplicitModel('full', 'table_a3').A(Q0), Q0)
    A, B, C, g = ExplicitModel('full', 'table_a3').terms(Q0)
    msg = pack_terms(A, B, C, g, Q0, 1.0, tt, SOURCE)
    msg.layout.dim[8].stride = 2
    with pytest.raises(ValueError, match='unexpected layout'):
        unpack_terms(msg)
    other = TaskSource.of(None, DAMPING_ONSET, 0.5 * MAX_DAMPING).values()
    assert 'damping schedule' in source_mismatch(other, SOURCE.values())


def test_planner_names_a_start_off_its_pose_in_words():
    with pytest.raises(ValueError, match=r'^the start configuration \(joint angles\) is not at '
                       r'the start pose \(position off by'):
        PLANNER.plan(target(), 0.0, rest(Q0), Q0 + 0.1)
    with pytest.raises(ValueError, match=r'^start configuration must have 6 values'):
        PLANNER.plan(target(), 0.0, rest(Q0), Q0[:5])


def test_terms_reader_skips_only_the_padding():
    """TermsReader compares a serialized dynamics_terms' head with the expected layouts'
    except for the CDR alignment padding (cdr_layout.multiarray_head), which the middleware
    leaves undefined: garbage there is read, any other changed byte of the head is not."""
    from rclpy.serialization import serialize_message

    from puma560_control.wire.cdr_layout import multiarray_head
    from puma560_control.wire.terms_msg import TermsReader

    tt = task_terms(KIN, ExplicitModel('full', 'table_a3').A(Q0), Q0)
    A, B, C, g = ExplicitModel('full', 'table_a3').terms(Q0)
    reader = TermsReader()
    for task in (None, tt):
        raw = bytearray(serialize_message(pack_terms(A, B, C, g, Q0, 1.0, task, SOURCE)))
        want = reader.read(bytes(raw))
        assert want is not None and want.shape == ((175,) if task is None else (429,))
        pads, _, start = multiarray_head(bytes(raw))
        assert pads and start == len(raw) - 8 * want.size
        padded = bytearray(raw)
        for a, b in pads:
            padded[a:b] = b'\xab' * (b - a)
        np.testing.assert_array_equal(reader.read(bytes(padded)), want)
        in_pad = {i for a, b in pads for i in range(a, b)} | {2, 3}
        for i in (k for k in range(start) if k not in in_pad):
            changed = bytearray(raw)
            changed[i] ^= 0x01
            assert reader.read(bytes(changed)) is None, i
