"""
Cartesian targets through the three nodes in lockstep (harness.LockstepLoop: arm_sim,
dynamics_node with its task_terms, servo_node; every message over DDS), issue 12.

The plant: measured parameters, friction, RK4 at 1 kHz; the controller: ExplicitModel('full',
'table_a3'), dynamics_terms and task_terms at 250 Hz, the operational-space law every
period, 12-bit D/A (the shipped defaults). The motion: the tool frame (= frame 6 at the wrist
centre) 0.4 m along (0, 0.32, -0.24) m and 30 deg about z0 from q = (0, -30, 60, 0, 45, 0)
deg, which the arm first reaches with a joint goal from the zero pose (the zero pose is
wrist-singular: a target from there is refused).

The motion runs on both arm_sim plants (``explicit`` and ``mujoco``: MuJoCo's RK4 on the MJCF
of the same parameters made consistent); the tolerances are the same for both: the plants'
torques differ by 0.3 % RMS at most (docs/ENGINES.md), far less than Table A3 against the
measured plant, which the bounds already absorb.

Tolerances (the issue's): the target within 0.1 mm and 0.01 deg after 1 s of settling; the
wrist centre within 0.5 mm of the straight line during the motion. The ROS-free loop on the
same core reaches 0.018 mm and 0.04 mm (test_cartesian_loop.py): the bounds leave room
for the terms' timing through DDS. Replacements: the command changes at a switch by no more
than its largest change per period during the 100 ms before, plus 2 D/A steps (a jump of
the reference would show as a step of Kp times it: 625 s^-2 x 1 mm x 10 kg ~ 6 N m, far
above that).
"""

import math

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

from puma560_control.composition.harness import LockstepLoop
from puma560_control.servo.cartesian_trajectory import REASONS
from puma560_control.servo.trajectory import PUMA560_LIMITS
from puma560_control.wire import contract
from puma560_dynamics.parameters import MAX_TORQUE
from puma560_dynamics.rotations import exp_so3, quat_angle, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

pytestmark = pytest.mark.closed_loop

KIN = ToolKinematics()
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
DP = np.array([0.0, 0.32, -0.24])  # 0.4 m
ROT = np.deg2rad(30.0) * np.array([0.0, 0.0, 1.0])
LSB = 2 * MAX_TORQUE / 2048
AT_Q0 = {'initial_position': Q0.tolist()}  # arm parameters: start at Q0 (not singular)
SETTLE = 1.0  # [s]


ZERO3 = (0.0, 0.0, 0.0)


def pose_of(q, dp=ZERO3, rot=ZERO3, kin=KIN):
    """(position, quaternion) of the tool frame at q, moved by dp [m] and turned by rot
    (a rotation vector in base_link) [rad]."""
    T = kin.fk(q)
    return T[:3, 3] + dp, quat_from_matrix(exp_so3(rot) @ T[:3, :3])


def tool_pose(q, kin=KIN):
    T = kin.fk(q)
    return T[:3, 3], quat_from_matrix(T[:3, :3])


def line_distance(points, p0, p1) -> np.ndarray:
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = points - p0
    return np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)


def during(rec, traj):
    return (rec['t'] >= traj.start_time) & (rec['t'] <= traj.end_time)


def assert_reached(q, target, kin=KIN):
    p, o = tool_pose(q, kin)
    assert np.linalg.norm(p - target[0]) < 1e-4  # 0.1 mm
    assert math.degrees(quat_angle(o, target[1])) < 0.01


def track(loop, target):
    """From t = 0.05 s, the target tracked until SETTLE after its path ends: (the servo's
    trajectory, the record, the servo's stats)."""
    loop.run_until(0.05)
    assert loop.send_pose(*target) == 'accepted'
    traj = loop.servo.core.traj
    loop.run_until(traj.end_time + SETTLE)
    return traj, loop.record(), loop.servo.core.stats


def assert_no_jump(rec, t_switch):
    """The command at t_switch changes no more than its largest change per period during
    the 100 ms before, plus 2 D/A steps."""
    step = np.abs(np.diff(rec['command'], axis=0))
    k = int(np.searchsorted(rec['t'], t_switch - 1e-9))
    before = step[k - 100:k - 1].max(axis=0)
    np.testing.assert_array_less(step[k - 1:k + 2].max(axis=0), before + 2 * LSB + 1e-12)


@pytest.fixture(scope='module', params=['explicit', 'mujoco'])
def motion(request):
    """From the zero pose: a target refused (reason 'start'), the joint goal to Q0, then the
    0.4 m / 30 deg target, on the plant ``request.param``. Returns (loop facts, record,
    trajectory, target, observed ~/cartesian_error messages)."""
    with LockstepLoop(plant=request.param) as loop:
        cerr = loop.messages('/servo_node/cartesian_error', Float64MultiArray)
        target = pose_of(Q0, DP, ROT)
        loop.run_until(0.05)
        before = loop.servo.core.traj
        start_verdict = loop.send_pose(*target)
        start_reason = loop.servo.core.rejections.last_reason['target_pose']
        assert loop.servo.core.traj is before
        assert loop.send_goal([np.rad2deg(Q0)], [1.2], degrees=True) == 'accepted'
        loop.run_until(1.5)
        assert loop.send_pose(*target) == 'accepted'
        traj = loop.servo.core.traj
        loop.run_until(traj.end_time + SETTLE)
        # every ~/cartesian_error message sent has arrived (reliable, depth 1000)
        loop.spin_until(lambda: len(cerr) == loop.servo.cartesian_error_published, 10.0)
        facts = {'stats': dict(loop.servo.core.stats), 'start_verdict': start_verdict,
                 'cerr_published': loop.servo.cartesian_error_published,
                 'start_reason': start_reason, 'logs': loop.log_lines('servo_node'),
                 'dyn_task_published': loop.dynamics.task_published}  # fmt: skip
        return facts, loop.record(), traj, target, list(cerr)


def test_target_reached_through_the_nodes(motion):
    facts, rec, traj, target, _ = motion
    assert_reached(rec['q'][-1], target)
    assert np.isfinite(rec['command']).all()
    assert facts['stats']['saturated'] == 0
    # the law ran on the task terms received from dynamics_node, never on local ones
    # (the target starts at the stamp it was received at, the next period is Cartesian)
    assert facts['stats']['cartesian_periods'] == len(rec['t']) - np.searchsorted(
        rec['t'], traj.start_time, side='right')
    assert facts['stats']['task_local_evaluations'] == 0
    assert facts['stats']['rejected_task_terms'] == 0
    assert facts['dyn_task_published'] > 0


def test_wrist_centre_on_the_straight_line(motion):
    _, rec, traj, target, _ = motion
    m = during(rec, traj)
    w = KIN.wrist_centre(rec['q'][m])
    assert line_distance(w, traj.start.position, target[0]).max() < 5e-4  # 0.5 mm
    # it did travel the 0.4 m
    assert np.linalg.norm(w[-1] - w[0]) == pytest.approx(0.4, abs=1e-3)


def test_a_target_from_the_singular_zero_pose_is_refused(motion):
    facts, *_ = motion
    assert facts['start_verdict'] == 'rejected'
    assert facts['start_reason'].startswith('start: the start configuration is wrist-singular')
    assert any('target_pose rejected: start' in line for line in facts['logs'])


def test_cartesian_error_observation(motion):
    """~/cartesian_error: labelled blocks e, edot, measures, damping at the observation
    rate (250 Hz) during the Cartesian periods; e is the tool's error in base_link."""
    facts, rec, traj, target, msgs = motion
    assert msgs, 'no ~/cartesian_error message'
    labels = [(d.label, d.size, d.stride) for d in msgs[0][1].layout.dim]
    assert labels == contract.blocks_layout(contract.CARTESIAN_ERROR_BLOCKS)
    # one message every 4th period (250 Hz of 1 kHz) of the Cartesian periods, all received
    n = facts['stats']['cartesian_periods']
    assert len(msgs) == facts['cerr_published'] in (n // 4, -(-n // 4))
    data = np.array([m.data for _, m in msgs])
    assert np.linalg.norm(data[:, 0:3], axis=1).max() < 1e-4  # tracking within 0.1 mm
    assert np.linalg.norm(data[:, 3:6], axis=1).max() < math.radians(0.01)
    np.testing.assert_allclose(data[-1, 12:15], KIN.singularity(rec['q'][-1]), atol=1e-3)
    assert np.all(data[:, 15] == 0.0)  # far from every singularity: the exact Lambda


# -- every validation reason through target_pose ---------------------------------------------


def test_every_validation_reason_through_the_topic():
    """From Q0, each bad target is rejected with its reason, logged, and changes nothing.
    ('start' is the zero-pose case above; 'joint_rate' and 'planning' need other limits,
    below.)"""
    nan = float('nan')
    q3 = Q0.copy()
    q3[4] = math.radians(3.0)  # the path passes q5 < 5 deg
    q110 = Q0.copy()
    q110[4] = math.radians(110.0)  # joint 5's limit is 100 deg
    p0, o0 = tool_pose(Q0)
    cases = [
        ('frame', (p0, o0, 'world')),
        ('frame', (p0, o0, '')),
        ('quaternion', (p0, 2.0 * o0, 'base_link')),
        ('quaternion', (p0, [nan, 0.0, 0.0, 1.0], 'base_link')),
        ('position', ([nan, 0.0, 0.5], o0, 'base_link')),
        ('unreachable', ([1.5, 0.0, 0.5], o0, 'base_link')),
        ('unreachable', ((p0 * [-1.0, -1.0, 1.0]), o0, 'base_link')),  # through the column
        ('singularity', (*pose_of(q3), 'base_link')),
        ('joint_limit', (*pose_of(q110), 'base_link')),
    ]
    with LockstepLoop(arm=AT_Q0, servo={'state_timeout_s': 0.3}) as loop:
        loop.run_until(0.02)
        core = loop.servo.core
        active = core.traj
        for reason, (p, o, frame) in cases:
            assert loop.send_pose(p, o, frame) == 'rejected', reason
            assert core.rejections.last_reason['target_pose'].startswith(f'{reason}:'), reason
            assert core.traj is active, reason
            loop.spin_until(lambda r=reason: loop.log_lines('servo_node', 'target_pose '
                                                            f'rejected: {r}:'), 10.0)
        # 'state': joint states lost (the arm frozen beyond state_timeout_s)
        loop.pause_arm()
        loop.spin_until(lambda: core.lost_since is not None, 10.0)
        assert loop.send_pose(p0 + [0.0, 0.0, -0.05], o0) == 'rejected'
        assert core.rejections.last_reason['target_pose'].startswith('state: joint_states lost')
        loop.resume_arm()
        assert core.stats['rejected_poses'] == len(cases) + 1
        assert core.stats['poses'] == 0


@pytest.mark.parametrize('reason, servo', [
    ('joint_rate', {'max_replans': 0, 'cartesian_max_velocity': 3.0,
                    'cartesian_max_acceleration': 60.0, 'cartesian_max_jerk': 3000.0,
                    'cartesian_max_angular_velocity': 10.0,
                    'cartesian_max_angular_acceleration': 250.0,
                    'cartesian_max_angular_jerk': 12000.0}),
    ('planning', {'cartesian_max_velocity': 1e-5, 'cartesian_max_acceleration': 1e-5,
                  'cartesian_max_jerk': 1e-5, 'cartesian_max_angular_velocity': 1e-5,
                  'cartesian_max_angular_acceleration': 1e-5,
                  'cartesian_max_angular_jerk': 1e-5}),
])  # fmt: skip
def test_limit_reasons_through_the_topic(reason, servo):
    """Joint rates over their limits with no slow-down allowed; a motion ruckig cannot plan
    (0.4 m at 1e-5 m/s is 11 h, beyond its 7600 s)."""
    with LockstepLoop(arm=AT_Q0, servo=servo) as loop:
        loop.run_until(0.02)
        active = loop.servo.core.traj
        assert loop.send_pose(*pose_of(Q0, DP, ROT)) == 'rejected'
        assert loop.servo.core.rejections.last_reason['target_pose'].startswith(f'{reason}:')
        assert loop.servo.core.traj is active


def test_reasons_covered():
    """Every reason of cartesian.REASONS is exercised through the topic in this file."""
    here = {'frame', 'quaternion', 'position', 'unreachable', 'singularity', 'joint_limit',
            'state', 'start', 'joint_rate', 'planning'}  # fmt: skip
    assert here == set(REASONS)


# -- switching goal types --------------------------------------------------------------------


def test_switch_between_goal_types_without_a_jump():
    """A Cartesian motion replaced mid-way by a joint goal, that one mid-way by a second
    target: no jump of the command or of the reference at either switch; the last target
    is reached."""
    q_mid = Q0 + np.deg2rad([10.0, 5.0, -5.0, 10.0, 5.0, 10.0])
    second = pose_of(Q0, np.array([-0.1, 0.15, 0.05]), np.deg2rad([0.0, 10.0, -15.0]))
    with LockstepLoop(arm=AT_Q0) as loop:
        loop.run_until(0.05)
        assert loop.send_pose(*pose_of(Q0, DP, ROT)) == 'accepted'
        loop.run_until(1.0)
        t1 = loop.time
        assert loop.send_goal([np.rad2deg(q_mid)], [1.5], degrees=True) == 'accepted'
        assert not loop.servo.core.cartesian
        joint = loop.servo.core.traj
        assert not joint.start_clamped  # the path kept the joint rates within the limits
        loop.run_until(1.7)
        t2 = loop.time
        assert not joint.done(t2)  # the target replaces a joint motion under way
        assert loop.send_pose(*second) == 'accepted'
        last = loop.servo.core.traj
        loop.run_until(last.end_time + SETTLE)
        rec = loop.record()
        stats = loop.servo.core.stats
    dt, acc = 1e-3, PUMA560_LIMITS.acceleration
    for t_switch in (t1, t2):
        assert_no_jump(rec, t_switch)
        k = int(np.searchsorted(rec['t'], t_switch - 1e-9))
        # The joint reference (or the joint image of the Cartesian one): its position steps
        # across the switch no more than before it plus what the acceleration limit allows
        # in 3 periods, plus 1e-6 rad (the image's first-order term Jbar e, e < 0.1 mm);
        # its velocity changes by at most 2 periods of the acceleration limit.
        dq = np.abs(np.diff(rec['q_ref'], axis=0))
        np.testing.assert_array_less(dq[k - 1:k + 2].max(axis=0),
                                     dq[k - 100:k - 1].max(axis=0) + 3 * acc * dt**2 + 1e-6)
        dqd = np.abs(np.diff(rec['qd_ref'], axis=0))
        np.testing.assert_array_less(dqd[k - 1:k + 2].max(axis=0), 2 * acc * dt)
    assert_reached(rec['q'][-1], second)
    assert stats['saturated'] == 0 and stats['goals'] == 3


# -- near the wrist singularity --------------------------------------------------------------


def test_near_the_wrist_singularity():
    """q5 from 45 to 3 deg: refused ('singularity'); to 7 deg (inside the damping onset of
    10 deg, above the rejection at 5): tracked with a damped Lambda (delta^2 > 0 in the
    task terms used), every command finite, below Table 7's maximum, unsaturated, and the
    target reached."""
    q = Q0.copy()
    q[4] = math.radians(3.0)
    with LockstepLoop(arm=AT_Q0) as loop:
        cerr = loop.messages('/servo_node/cartesian_error', Float64MultiArray)
        loop.run_until(0.05)
        assert loop.send_pose(*pose_of(q)) == 'rejected'
        reason = loop.servo.core.rejections.last_reason['target_pose']
        assert reason.startswith('singularity: the path passes the wrist singularity')
        q[4] = math.radians(7.0)
        target = pose_of(q)
        assert loop.send_pose(*target) == 'accepted'
        traj = loop.servo.core.traj
        loop.run_until(traj.end_time + 0.5)
        loop.spin_until(lambda: len(cerr) == loop.servo.cartesian_error_published, 10.0)
        rec = loop.record()
        stats = loop.servo.core.stats
    damping = np.array([m.data[15] for _, m in cerr])
    assert damping.max() > 0.0
    assert np.isfinite(rec['command']).all()
    assert np.all(np.abs(rec['command']) < MAX_TORQUE) and stats['saturated'] == 0
    assert stats['nonfinite_torques'] == 0
    assert_reached(rec['q'][-1], target)


# -- stale, missing or mismatched task terms -------------------------------------------------


@pytest.mark.parametrize('case, dynamics, words', [
    ('task terms off', {'task_terms': False}, 'task_terms stale (none received)'),
    ('another tool', {'tool_offset': [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]},
     'task_terms rejected: computed for another tool frame'),
])  # fmt: skip
def test_task_terms_missing_or_mismatched(case, dynamics, words):
    """No task_terms, or task terms for another tool offset (rejected): the servo evaluates
    the task terms itself every Cartesian period, says so, and still meets the tolerances.
    (The harness's start-up check of the shared parameters is off: it would refuse the
    second case, as the container does; separate processes have no such check.)"""
    target = pose_of(Q0, DP, ROT)
    with LockstepLoop(arm=AT_Q0, dynamics=dynamics, check_shared=False) as loop:
        traj, rec, stats = track(loop, target)
        assert loop.log_lines('servo_node', words), case
    assert stats['task_local_evaluations'] == stats['cartesian_periods'] > 0
    m = during(rec, traj)
    assert line_distance(KIN.wrist_centre(rec['q'][m]), traj.start.position,
                         target[0]).max() < 5e-4  # fmt: skip
    assert_reached(rec['q'][-1], target)


def test_dynamics_node_lost_mid_motion():
    """dynamics_node destroyed mid-motion and re-created: both kinds of terms go stale
    (each logged once), the servo evaluates them itself, then uses the received ones again;
    the tolerances hold."""
    target = pose_of(Q0, DP, ROT)
    with LockstepLoop(arm=AT_Q0) as loop:
        loop.run_until(0.05)
        assert loop.send_pose(*target) == 'accepted'
        traj = loop.servo.core.traj
        loop.run_until(0.8)
        loop.remove_dynamics()
        loop.run_until(1.3)
        loop.add_dynamics()
        loop.run_until(traj.end_time + SETTLE)
        rec = loop.record()
        stats = dict(loop.servo.core.stats)
        logs = loop.log_lines('servo_node')
    assert stats['task_stale_events'] == 1 and stats['stale_events'] >= 1
    assert sum('task_terms stale' in line for line in logs) == 1
    assert sum('fresh task_terms again' in line for line in logs) == 1
    # the 0.5 s without the node (less the 20 ms until terms are stale) were evaluated
    # locally, not the whole motion
    assert 450 <= stats['task_local_evaluations'] < stats['cartesian_periods'] - 500
    m = during(rec, traj)
    assert line_distance(KIN.wrist_centre(rec['q'][m]), traj.start.position,
                         target[0]).max() < 5e-4  # fmt: skip
    assert_reached(rec['q'][-1], target)


def test_tool_offset_through_the_nodes():
    """A tool 0.12 m out along z6 and 2 cm aside, turned 20 deg about y6, in both nodes:
    the tool point (not the wrist centre) moves on the line and reaches the target."""
    offset = [0.0, 0.02, 0.12, 0.0, math.sin(math.radians(10.0)), 0.0,
              math.cos(math.radians(10.0))]  # fmt: skip
    T = np.eye(4)
    T[:3, :3] = exp_so3([0.0, math.radians(20.0), 0.0])
    T[:3, 3] = offset[:3]
    kin = ToolKinematics(tool=T)
    target = pose_of(Q0, DP, ROT, kin)
    with LockstepLoop(arm=AT_Q0, servo={'tool_offset': offset},
                      dynamics={'tool_offset': offset}) as loop:  # fmt: skip
        traj, rec, stats = track(loop, target)
    assert stats['rejected_task_terms'] == 0 and stats['task_local_evaluations'] == 0
    m = during(rec, traj)
    tool_points = kin.fk(rec['q'][m])[:, :3, 3]
    assert line_distance(tool_points, traj.start.position, target[0]).max() < 5e-4
    assert_reached(rec['q'][-1], target, kin)
