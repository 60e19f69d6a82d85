"""
Operational-space control in closed loop, ROS-free (puma560_control.sim.cartesian_loop: the
servo's real core, servo_core.ServoCore, on the plant): the plant on the measured parameters
with friction, RK4 at 1 kHz; the controller's model ExplicitModel('full', 'table_a3'), terms
at 250 Hz, the law every period, 12-bit D/A.

The issue's tolerances: the target is reached within 0.1 mm and 0.01 deg, and the wrist
centre stays within 0.5 mm of the straight line during the motion (the tool frame is frame 6
at the wrist centre), and so does the tool point of a tool offset. The same for the
baseline, joint-space computed torque following the path through IK.

With a perfect model and no friction or D/A, each task axis follows e'' + kv e' + kp e = 0:
the response to a 1 mm / 0.5 deg error is (1 + wn t) exp(-wn t) within 3 % of the initial
error (the zero-order hold of a 1 ms period at wn = 40 rad/s changes it by ~wn dt / 2 = 2 %),
and the other axes stay within 0.1 % of it (decoupling).
"""

import math

import numpy as np
import pytest

from puma560_control.servo.cartesian_trajectory import (
    CartesianTrajectory,
    PoseRejected,
    validate_pose,
)
from puma560_control.servo.trajectory import PUMA560_LIMITS, TrajectoryPoint, validate_goal
from puma560_control.sim.cartesian_loop import CartesianLoop
from puma560_control.sim.plant import PlantConfig
from puma560_dynamics.parameters import MAX_TORQUE
from puma560_dynamics.rotations import exp_so3, orientation_error, quat_angle, quat_from_matrix

Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
DP = np.array([0.0, 0.32, -0.24])  # 0.4 m
ROT = np.deg2rad(30.0) * np.array([0.0, 0.0, 1.0])
NAMES = [f'joint_{i}' for i in range(1, 7)]
T_GOAL = 0.1  # [s] the goal is sent here
SETTLE = 1.0  # [s] after the motion's end


def goal_pose(kin, q=Q0, dp=DP, rot=ROT):
    T = kin.fk(q)
    return validate_pose(T[:3, 3] + dp, quat_from_matrix(exp_so3(rot) @ T[:3, :3]))


def tool_offset():
    """A tool 0.12 m out along z6 and 2 cm aside, turned 20 deg about y6."""
    T = np.eye(4)
    T[:3, :3] = exp_so3([0.0, math.radians(20.0), 0.0])
    T[:3, 3] = (0.0, 0.02, 0.12)
    return T


def run(tracking, tool=None):
    loop = CartesianLoop(Q0, tracking=tracking, tool=tool)
    tgt = goal_pose(loop.kin)
    loop.run_until(T_GOAL)
    traj = loop.send_pose(tgt)
    loop.run_until(traj.end_time + SETTLE)
    return loop, traj, tgt, loop.record()


def line_deviation(rec, traj):
    p0, p1 = traj.start.position, traj.target.position
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    moving = (rec['t'] >= traj.start_time) & (rec['t'] <= traj.end_time)
    rel = rec['position'][moving] - p0
    return np.linalg.norm(rel - np.outer(rel @ u, u), axis=1).max()


@pytest.fixture(scope='module', params=['operational', 'joint', 'operational, tool'])
def motion(request):
    """The motion with each law; with the tool offset the tool point (not the wrist
    centre) is the one moving on the line."""
    if request.param == 'operational, tool':
        return run('operational', tool_offset())
    return run(request.param)


def test_reaches_the_target(motion):
    loop, traj, tgt, rec = motion
    assert np.linalg.norm(rec['position'][-1] - tgt.position) < 1e-4  # 0.1 mm
    assert math.degrees(quat_angle(rec['orientation'][-1], tgt.orientation)) < 0.01
    assert np.isfinite(rec['command']).all()
    assert not rec['saturated'].any()
    # on the configuration node's task terms, never local ones (none refused)
    assert loop.core.stats['task_local_evaluations'] == 0
    assert loop.core.stats['rejected_task_terms'] == 0


def test_stays_on_the_straight_line(motion):
    loop, traj, tgt, rec = motion
    assert line_deviation(rec, traj) < 5e-4  # 0.5 mm
    # and it did move 0.4 m along it, rotating 30 deg
    assert np.linalg.norm(rec['position'][-1] - rec['position'][0]) == pytest.approx(0.4, abs=1e-3)


def test_linear_decoupled_error_dynamics_with_a_perfect_model():
    loop = CartesianLoop(Q0, divider=1, constants='measured',
                         plant_config=PlantConfig(friction=False), dac_enabled=False,
                         friction_compensation=False)  # fmt: skip
    T = loop.kin.fk(Q0)
    e0, a0 = 1e-3, math.radians(0.5)
    hold = CartesianTrajectory.hold(T[:3, 3] + [e0, 0.0, 0.0],
                                    quat_from_matrix(exp_so3([0.0, 0.0, a0]) @ T[:3, :3]))
    loop.core.traj = hold  # a step of the reference: 1 mm along x, 0.5 deg about z
    loop.run_until(0.3)
    rec = loop.record()
    t = rec['t']
    e = hold.target.position - rec['position']
    eo = np.array([orientation_error(hold.target.orientation, o) for o in rec['orientation']])
    wn_lin, wn_rot = 25.0, 40.0
    eo0 = 2 * math.sin(a0 / 2)
    np.testing.assert_allclose(e[:, 0], e0 * (1 + wn_lin * t) * np.exp(-wn_lin * t), rtol=0,
                               atol=0.03 * e0)  # fmt: skip
    np.testing.assert_allclose(eo[:, 2], eo0 * (1 + wn_rot * t) * np.exp(-wn_rot * t), rtol=0,
                               atol=0.03 * eo0)  # fmt: skip
    assert np.abs(e[:, 1:]).max() < 1e-3 * e0
    assert np.abs(eo[:, :2]).max() < 1e-3 * eo0


def test_near_the_wrist_singularity_tracked_with_bounded_torque():
    """q5 from 45 to 7 deg (inside the damping onset of 10 deg, above the rejection at 5):
    accepted, tracked with damped Lambda, torques finite and unsaturated; to 3 deg: refused
    with its reason, nothing changes."""
    loop = CartesianLoop(Q0)
    q = Q0.copy()
    q[4] = math.radians(3.0)
    with pytest.raises(PoseRejected, match='wrist singularity') as exc:
        loop.send_pose(goal_pose(loop.kin, q, np.zeros(3), np.zeros(3)))
    assert exc.value.reason == 'singularity'
    assert not loop.core.cartesian  # still the initial hold
    q[4] = math.radians(7.0)
    tgt = goal_pose(loop.kin, q, np.zeros(3), np.zeros(3))
    traj = loop.send_pose(tgt)
    loop.run_until(traj.end_time + 0.5)
    rec = loop.record()
    assert rec['damping'][-1] > 0.0
    assert np.isfinite(rec['command']).all()
    assert np.all(np.abs(rec['command']) < MAX_TORQUE) and not rec['saturated'].any()
    assert np.linalg.norm(rec['position'][-1] - tgt.position) < 1e-4
    assert math.degrees(quat_angle(rec['orientation'][-1], tgt.orientation)) < 0.01


def test_replacements_in_closed_loop_do_not_jump():
    """A Cartesian motion replaced mid-way by another, then by a joint goal: the command
    changes at each replacement by no more than its largest change per period during the
    100 ms before (plus 2 D/A steps), and tracking continues."""
    loop = CartesianLoop(Q0)
    loop.run_until(T_GOAL)
    loop.send_pose(goal_pose(loop.kin))
    loop.run_until(1.0)
    second = loop.send_pose(goal_pose(loop.kin, dp=np.array([-0.15, 0.1, -0.1]),
                                      rot=np.deg2rad([10.0, 0.0, -10.0])))  # fmt: skip
    loop.run_until(2.0)
    assert second.end_time > 2.0  # the joint goal below replaces it while it moves
    q_end = Q0 + np.deg2rad([5.0, 5.0, -5.0, 10.0, 5.0, 10.0])
    goal = validate_goal(NAMES, [TrajectoryPoint(list(q_end), [], [], 1.5)], NAMES,
                         PUMA560_LIMITS)  # fmt: skip
    joint = loop.send_joint_goal(goal)
    assert not joint.start_clamped
    loop.run_until(joint.end_time + 0.5)
    rec = loop.record()
    step = np.abs(np.diff(rec['command'], axis=0))
    lsb = 2 * MAX_TORQUE / 2048
    for t_r in (1.0, 2.0):
        k = int(round(t_r / loop.dt))
        before = step[k - 100:k - 1].max(axis=0)
        assert np.all(step[k - 1:k + 2].max(axis=0) <= before + 2 * lsb), t_r
    np.testing.assert_allclose(rec['q'][-1], q_end, atol=math.radians(0.01))
