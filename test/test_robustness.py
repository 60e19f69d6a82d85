"""
Robustness (issue 5): bad input, dead nodes and stale data never crash the loop or move the
arm unexpectedly. Everything runs in lockstep simulated time (harness.LockstepLoop), every
bad message reaches its node through the topic, from the harness's client node.

The motion: from the zero pose to STANDARD_TARGET_DEG in 2 s (goal sent at t = 0.05 s),
recorded to t = 2.5 s; "undisturbed" is the same motion without the fault. Lockstep is
deterministic, so with only rejected input the disturbed run must be the undisturbed run:
the reference bit for bit, the state to 1e-12 rad. Wall time enters only where the
documented behaviour is in steady time (the servo's joint-state timeout, the arm's lockstep
timeout), and then only as lower bounds or counts that do not depend on the machine.

Numbers for the table of docs/ROBUSTNESS.md are printed with -s (``ROBUSTNESS`` lines).
"""

import math
import re
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from builtin_interfaces.msg import Time as TimeMsg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from puma560_control.composition.harness import (
    STANDARD_TARGET_DEG,
    LockstepLoop,
    trajectory_msg,
)
from puma560_control.servo.control_law import friction_feedforward
from puma560_control.servo.state_input import JointStateInput
from puma560_control.servo.trajectory import reference_from_state
from puma560_control.servo.validation import RejectionLog, check_effort_command
from puma560_control.wire.terms_msg import BLOCKS, pack_terms, unpack_terms
from puma560_dynamics import ExplicitModel

pytestmark = pytest.mark.closed_loop

NAMES = [f'joint_{i}' for i in range(1, 7)]
GOAL_AT, GOAL_DURATION, T_END = 0.05, 2.0, 2.5  # [s] simulated
# Exact comparisons: timeouts long enough that a loaded machine never trips them.
CALM = {'arm': {'lockstep_timeout_s': 10.0}, 'servo': {'state_timeout_s': 10.0}}
MODEL = ExplicitModel('full', 'table_a3')  # the servo's model (its default constants)


def report(what: str, **numbers) -> None:
    text = ', '.join(f'{k} {v:.4g}' if isinstance(v, float) else f'{k} {v}'
                     for k, v in numbers.items())  # fmt: skip
    print(f'\nROBUSTNESS {what}: {text}')


def start_motion(loop: LockstepLoop) -> None:
    loop.run_until(GOAL_AT)
    assert loop.send_goal([STANDARD_TARGET_DEG], [GOAL_DURATION], degrees=True) == 'accepted'


def stamp_msg(seconds: float) -> TimeMsg:
    ns = round(seconds * 1e9)
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def joint_state(names, position, velocity, stamp_s: float) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp_msg(stamp_s)
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    return msg


def max_error(rec, window=None) -> float:
    """max |q_ref - q| [rad] over joints and the periods with t in window (all if None)."""
    e = np.abs(rec['q_ref'] - rec['q'])
    if window is not None:
        e = e[(rec['t'] >= window[0]) & (rec['t'] <= window[1])]
    return float(e.max())


@pytest.fixture(scope='module')
def undisturbed():
    with LockstepLoop(**CALM) as loop:
        start_motion(loop)
        loop.run_until(T_END)
        return loop.record()


# -- 1. bad input ---------------------------------------------------------------------------


def bad_joint_states(q, qd, stamp):
    """(case, message, reason the node gives) for every bad joint state, built on the
    arm's current state (q, qd, stamp) so that only the named defect is wrong."""
    def js(names=NAMES, position=q, velocity=qd, t=stamp):
        return joint_state(names, position, velocity, t)

    nan_q, inf_qd, ninf_q = q.copy(), qd.copy(), q.copy()
    nan_q[1], inf_qd[3], ninf_q[5] = math.nan, math.inf, -math.inf
    return [
        ('NaN position', js(position=nan_q), 'position contains NaN or infinite'),
        ('inf velocity', js(velocity=inf_qd), 'velocity contains NaN or infinite'),
        ('-inf position', js(position=ninf_q), 'position contains NaN or infinite'),
        ('5 positions', js(position=q[:5]), 'position must have 6 values, got 5'),
        ('7 velocities', js(velocity=[*qd, 0.0]), 'velocity must have 6 values, got 7'),
        ('no velocities', js(velocity=[]), 'velocity is empty but required'),
        ('no positions', js(position=[]), 'position is empty'),
        ('missing name', js(NAMES[:5], q[:5], qd[:5]), "missing joint names ['joint_6']"),
        ('duplicate name', js([*NAMES[:5], 'joint_2'], q, qd), "duplicate joint names ['joint_2']"),
        ('unknown name', js([*NAMES[:5], 'elbow'], q, qd), "unknown joint names ['elbow']"),
        ('10 000 names', js([f'j{i}' for i in range(10_000)], np.zeros(10_000), np.zeros(10_000)),
         'unknown joint names'),
        ('stamp backwards', js(t=stamp - 0.5), 'is older than the last accepted'),
    ]  # fmt: skip


def bad_terms(q, stamp):
    """(case, message, reason) for every bad dynamics_terms message (fresh stamp)."""
    A, B, C, g = MODEL.terms(q)

    def msg(A=A, B=B, C=C, g=g, q=q, stamp=stamp):
        return pack_terms(A, B, C, g, q, stamp)

    def edit(change):
        m = msg()
        change(m)
        return m

    def data(values):
        m = msg()
        m.data = [float(x) for x in values]
        return m

    asym, not_pd, nan_g, inf_b, nan_q = A.copy(), A.copy(), g.copy(), B.copy(), q.copy()
    asym[0, 1] += 0.1
    not_pd[2, 2] = -1.0
    nan_g[3], inf_b[1, 4], nan_q[0] = math.nan, math.inf, math.nan
    full = list(msg().data)
    return [
        ('label', edit(lambda m: setattr(m.layout.dim[2], 'label', 'M')), 'unexpected layout'),
        ('block size', edit(lambda m: setattr(m.layout.dim[1], 'size', 5)), 'unexpected layout'),
        ('stride', edit(lambda m: setattr(m.layout.dim[3], 'stride', 0)), 'unexpected layout'),
        ('block missing', edit(lambda m: m.layout.dim.pop()), 'unexpected layout'),
        ('data_offset', edit(lambda m: setattr(m.layout, 'data_offset', 1)), 'unexpected layout'),
        ('174 values', data(full[:-1]), 'expected 175 or 429 values, got 174'),
        ('10 000 values', data(np.zeros(10_000)), 'expected 175 or 429 values, got 10000'),
        ('A not symmetric', msg(A=asym), 'A is not symmetric'),
        ('A not positive definite', msg(A=not_pd), 'A is not positive definite'),
        ('NaN in g', msg(g=nan_g), 'g contains NaN'),
        ('inf in B', msg(B=inf_b), 'B contains NaN or infinite'),
        ('NaN in q', msg(q=nan_q), 'q contains NaN'),
        ('NaN stamp', msg(stamp=math.nan), 'stamp must be finite'),
    ]  # fmt: skip


def duration(t: float) -> Duration:
    sec = math.floor(t)
    return Duration(sec=sec, nanosec=round((t - sec) * 1e9))


def bad_goals():
    """(case, message, reason) for every goal validate_goal or the planner rejects."""
    ok = np.deg2rad([10.0, -10.0, 10.0, 10.0, 10.0, 10.0])

    def goal(points=(ok,), times=(1.0,), names=NAMES, vel=None, acc=None):
        m = trajectory_msg(points, times, names=names)
        for k, pt in enumerate(m.points):
            if vel is not None and vel[k] is not None:
                pt.velocities = [float(x) for x in vel[k]]
            if acc is not None and acc[k] is not None:
                pt.accelerations = [float(x) for x in acc[k]]
        return m

    def timed(*secs):
        m = goal(points=[ok] * len(secs), times=[1.0] * len(secs))
        for pt, t in zip(m.points, secs, strict=True):
            pt.time_from_start = duration(t) if t >= 0 else Duration(sec=-1)
        return m

    z = np.zeros(6)
    low3 = np.deg2rad(-45.0) + 0.05  # 0.05 rad inside joint 3's lower limit
    many = list(np.arange(1, 10_001) * 0.01)
    return [
        ('unknown joint', goal(names=[*NAMES[:5], 'elbow']), 'unknown joint names'),
        ('missing joint', goal(points=[ok[:5]], names=NAMES[:5]), 'missing joint names'),
        ('duplicate joint', goal(names=[*NAMES[:5], 'joint_1']), 'duplicate joint names'),
        ('no points', goal(points=[], times=[]), 'no points'),
        ('1001 points', goal(points=[ok] * 1001, times=many[:1001]), '1001 points, more than'),
        ('10 000 points', goal(points=[ok] * 10_000, times=many), '10000 points, more than'),
        ('5 positions', goal(points=[ok[:5]]), 'positions must have 6 values'),
        ('no positions', goal(points=[[]]), 'positions is empty'),
        ('4 velocities', goal(vel=[z[:4]]), 'velocities must have 6 values'),
        ('12 accelerations', goal(acc=[np.zeros(12)]), 'accelerations must have 6 values'),
        ('velocities on some points', goal(points=[ok, ok], times=[1, 2], vel=[z, None]),
         'velocities are given on some points'),
        ('accelerations on some points', goal(points=[ok, ok], times=[1, 2], acc=[None, z]),
         'accelerations are given on some points'),
        ('NaN position', goal(points=[[0.1, math.nan, 0, 0, 0, 0]]), 'positions contains NaN'),
        ('inf velocity', goal(vel=[[0, 0, math.inf, 0, 0, 0]]), 'velocities contains NaN'),
        ('NaN acceleration', goal(acc=[[math.nan] * 6]), 'accelerations contains NaN'),
        ('position above limit', goal(points=[np.deg2rad([0, 0, 0, 0, 120, 0])]),
         'position of joint_5 is 2.0944 rad (120 deg), outside [-100, 100] deg'),
        ('position below limit', goal(points=[ok, np.deg2rad([0, 0, -50, 0, 0, 0])],
                                      times=[1, 2]), 'point 1 position of joint_3'),
        ('velocity above limit', goal(vel=[[0, 0, 0, 4.5, 0, 0]]), 'velocity of joint_4'),
        ('acceleration above limit', goal(acc=[[-5.5, 0, 0, 0, 0, 0]]),
         'acceleration of joint_1'),
        ('first time zero', timed(0.0), 'point 0 time_from_start must be > 0'),
        ('first time negative', timed(-1.0), 'point 0 time_from_start must be > 0'),
        ('time not increasing', timed(1.0, 1.0), 'must increase strictly'),
        ('time decreasing', timed(2.0, 3.0, 2.5), 'point 2 has 2.5 after 3.0'),
        ('overshoots a joint limit', goal(points=[[0, 0, low3, 0, 0, 0], z], times=[2, 4],
                                          vel=[[0, 0, -2.0, 0, 0, 0], z]),
         'would take joint 3'),
    ]  # fmt: skip


def test_bad_input_is_rejected_and_changes_nothing(undisturbed):
    """Every bad joint state, dynamics_terms message and goal, sent during the motion, is
    rejected with a log naming its reason; the nodes keep running and the motion is the
    undisturbed one: reference bit for bit, state to 1e-12 rad."""
    with LockstepLoop(**CALM) as loop:
        servo, dyn = loop.servo, loop.dynamics
        start_motion(loop)
        loop.run_until(0.3)
        states = bad_joint_states(servo.core.state.q, servo.core.state.qd, servo.core.state.stamp)
        given = []  # (node, what, the full reason it gave)
        t_first = time.monotonic()  # the first 'position contains NaN' line is logged now
        for case, msg, reason in states:
            n_servo, n_dyn = servo.core.stats['rejected_states'], dyn.state.rejected
            loop.publish('joint_states', msg)  # the servo's input
            loop.publish('joint_states/decimated', msg)  # the dynamics node's
            loop.spin_until(lambda n=n_servo, m=n_dyn: servo.core.stats['rejected_states'] > n
                            and dyn.state.rejected > m, 10.0)  # fmt: skip
            assert servo.core.stats['rejected_states'] == n_servo + 1, case
            assert reason in servo.core.rejections.last_reason['joint_states'], case
            assert reason in dyn.rejections.last_reason['joint_states'], case
            for node, log in ((servo, servo.core.rejections), (dyn, dyn.rejections)):
                given.append((node.get_name(), 'joint_states',
                              log.last_reason['joint_states']))
        # a flood of one bad message: every one counted, the log throttled to one line
        flood = states[0][1]
        n0 = servo.core.stats['rejected_states']
        for k in range(50):
            loop.publish('joint_states', flood)
            loop.spin_until(lambda k=k: servo.core.stats['rejected_states'] > n0 + k, 10.0)
        # the flood's lines are all logged by now (a line is logged in a rejection)
        flood_s = time.monotonic() - t_first
        loop.run_until(0.6)
        terms = bad_terms(servo.core.state.q, servo.core.state.stamp)
        for case, msg, reason in terms:
            n = servo.core.stats['rejected_terms']
            loop.publish('dynamics_terms', msg)
            loop.spin_until(lambda n=n: servo.core.stats['rejected_terms'] > n, 10.0)
            assert reason in servo.core.rejections.last_reason['dynamics_terms'], case
            given.append(('servo_node', 'dynamics_terms',
                          servo.core.rejections.last_reason['dynamics_terms']))
        loop.run_until(0.9)
        active = servo.core.traj
        goals = bad_goals()
        for case, msg, reason in goals:
            assert loop.send(msg) == 'rejected', case
            assert reason in servo.core.rejections.last_reason['goal'], case
            assert servo.core.traj is active, case
            given.append(('servo_node', 'goal', servo.core.rejections.last_reason['goal']))
        loop.run_until(T_END)
        rec = loop.record()
        key = RejectionLog.reason_key

        def logged(node, what, reason):
            """Logged, or throttled behind a line of the same reason (numbers aside)."""
            return any(key(reason) in key(line)
                       for line in loop.log_lines(node, f'{what} rejected: '))  # fmt: skip

        loop.pause_arm()  # the log lines are on their way: no need to simulate further
        try:
            loop.spin_until(lambda: all(logged(*e) for e in given), 10.0)
        except TimeoutError:
            pytest.fail(f'not logged: {[e for e in given if not logged(*e)]}')
        lines = {n: len(loop.log_lines(n, 'rejected: ')) for n in ('servo_node', 'dynamics_node')}
        flood_lines = loop.log_lines('servo_node', 'joint_states rejected: position contains')
        stats, timeouts = dict(servo.core.stats), loop.arm.timeouts

    assert stats['rejected_states'] == len(states) + 50
    assert stats['rejected_terms'] == len(terms)
    assert stats['rejected_goals'] == len(goals)
    assert timeouts == 0  # the arm never waited for a command: no period was lost
    # 52 rejections of one reason (NaN, -inf, the flood), throttled to one line per second
    # of steady time: one line if they took < 1 s, never more than 1 + flood_s / 1 s on a
    # slow machine, and every rejection is logged or counted in a later line's "N more"
    period_s = servo.core.rejections.period_s
    assert 1 <= len(flood_lines) <= 1 + int(flood_s / period_s), (flood_lines, flood_s)
    more = sum(int(m) for m in re.findall(r'\((\d+) more like it', ' '.join(flood_lines)))
    assert len(flood_lines) + more <= 52
    n = len(rec['t'])
    assert n == len(undisturbed['t'])
    np.testing.assert_array_equal(rec['t'], undisturbed['t'])
    np.testing.assert_array_equal(rec['q_ref'], undisturbed['q_ref'])
    np.testing.assert_allclose(rec['q'], undisturbed['q'], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rec['command'], undisturbed['command'], rtol=0, atol=1e-12)
    report('bad input', joint_states=len(states) + 50, dynamics_terms=len(terms),
           goals=len(goals), servo_log_lines=lines['servo_node'],
           dynamics_log_lines=lines['dynamics_node'], max_error_deg=np.rad2deg(max_error(rec)),
           undisturbed_max_error_deg=np.rad2deg(max_error(undisturbed)))  # fmt: skip


def test_permuted_joint_states_are_mapped_and_absurd_values_never_reach_the_dac():
    """Names in another order are mapped, not rejected: the servo and the dynamics node use
    the values joint by joint. Finite but absurd terms or velocities make the torque
    overflow: the servo sends the local model's (or the gravity) torque instead of crashing.
    The arm is paused, so the test's states are the only ones."""
    with LockstepLoop(servo={'state_timeout_s': 10.0}) as loop:
        servo, dyn = loop.servo, loop.dynamics
        loop.pause_arm()
        # the servo has the arm's last state, the dynamics node its last decimated one (0 s)
        loop.spin_until(lambda: servo.core.state.stamp == loop.time
                        and dyn.state.stamp == 0.0, 10.0)  # fmt: skip
        rng = np.random.default_rng(5)
        orders = ([3, 0, 5, 1, 4, 2], [5, 4, 3, 2, 1, 0], [1, 3, 5, 0, 2, 4])
        # dynamics_node evaluates every 4 ms: at 4 and 8 ms both nodes act on the state, at
        # 9 ms only the servo, with the terms of 8 ms (so the test knows which it used)
        for k, (order, t) in enumerate(zip(orders, (0.004, 0.008, 0.009), strict=True)):
            q = rng.uniform(-0.5, 0.5, 6)
            qd = rng.uniform(-0.5, 0.5, 6)
            n = servo.core.stats['periods']
            msg = joint_state([NAMES[i] for i in order], q[order], qd[order], t)
            loop.publish('joint_states', msg)
            loop.publish('joint_states/decimated', msg)
            loop.spin_until(lambda n=n: servo.core.stats['periods'] > n, 10.0)
            row = servo.core.record[-1]
            np.testing.assert_array_equal(row[1], q)
            np.testing.assert_array_equal(row[2], qd)
            loop.spin_until(lambda q=q: np.array_equal(dyn.state.q, q), 10.0)
            if k < 2:
                loop.spin_until(lambda q=q: servo.core.terms is not None
                                and np.array_equal(servo.core.terms.q, q), 10.0)  # fmt: skip
        assert servo.core.stats['rejected_states'] == 0, servo.core.rejections.last_reason
        assert dyn.state.rejected == 0
        assert servo.core.terms.stamp == pytest.approx(0.008)

        # the command for the last state, recomputed from the mapped values
        t, q, qd, ref = row[0], row[1], row[2], (row[3], row[4], row[5])
        tr = servo.core.terms
        tau = servo.core.law.torque((tr.A, tr.B, tr.C, tr.g), q, qd, ref)
        tau = tau + friction_feedforward(ref[1], *servo.core.friction)
        np.testing.assert_array_equal(row[6], servo.core.dac.quantize(tau).command)

        # finite, symmetric, positive definite, absurd: A = 1e308 I overflows the torque
        loop.publish('dynamics_terms', pack_terms(1e308 * np.eye(6), *MODEL.terms(q)[1:], q,
                                                  0.010))  # fmt: skip
        loop.spin_until(lambda: servo.core.terms.stamp == 0.010, 10.0)
        q2 = q + 0.01  # off the reference: e != 0
        n = servo.core.stats['periods']
        loop.publish('joint_states', joint_state(NAMES, q2, qd, 0.010))
        loop.spin_until(lambda: servo.core.stats['periods'] > n, 10.0)
        assert servo.core.stats['nonfinite_torques'] == 1
        row = servo.core.record[-1]
        ref = (row[3], row[4], row[5])
        local = servo.core.law.torque(MODEL.terms(q2), q2, qd, ref)
        local = local + friction_feedforward(ref[1], *servo.core.friction)
        np.testing.assert_array_equal(row[6], servo.core.dac.quantize(local).command)
        # an absurd velocity overflows even the local model: the gravity torque at q
        loop.publish('joint_states', joint_state(NAMES, q2, np.full(6, 1e200), 0.011))
        loop.spin_until(lambda: servo.core.stats['periods'] > n + 1, 10.0)
        assert servo.core.stats['nonfinite_torques'] == 2
        np.testing.assert_array_equal(servo.core.record[-1][6],
                                      servo.core.dac.quantize(MODEL.g(q2)).command)  # fmt: skip
        loop.spin_until(lambda: loop.log_lines('servo_node', 'non-finite torque'), 10.0)


def test_rogue_future_stamp_does_not_lock_the_stream_out():
    """One valid-looking state stamped far in the future makes the real stamps 'go
    backwards'. They are rejected, the servo declares the states lost after
    state_timeout_s (gravity hold), and then takes the stream as restarted: it resumes from
    the measured state. The arm is paused; the test's states are the only ones."""
    with LockstepLoop(servo={'state_timeout_s': 0.5, 'hold_gravity_s': 5.0}) as loop:
        servo = loop.servo
        loop.pause_arm()
        loop.spin_until(lambda: servo.core.state.stamp == loop.time, 10.0)
        q = np.full(6, 0.01)
        loop.publish('joint_states', joint_state(NAMES, q, np.zeros(6), 1e6))  # rogue
        loop.spin_until(lambda: servo.core.state.stamp == pytest.approx(1e6), 10.0)
        t_rogue = servo.core.state.accepted_at
        loop.publish('joint_states', joint_state(NAMES, q, np.zeros(6), 0.002))
        loop.spin_until(lambda: servo.core.stats['rejected_states'] == 1, 10.0)
        assert 'older than' in servo.core.rejections.last_reason['joint_states']
        loop.spin_until(lambda: servo.core.stats['state_lost_events'] == 1, 10.0)
        n = servo.core.stats['periods']
        loop.publish('joint_states', joint_state(NAMES, q, np.zeros(6), 0.003))
        loop.spin_until(lambda: servo.core.stats['periods'] > n, 10.0)
        assert servo.core.state.accepted_at - t_rogue > 0.5
        assert servo.core.state.restarts == 1 and servo.core.state.stamp == pytest.approx(0.003)
        assert servo.core.lost_since is None
        np.testing.assert_array_equal(servo.core.record[-1][3], q)  # holds the measured q
        loop.spin_until(lambda: loop.log_lines('servo_node', 'joint_states restarted'), 10.0)


def test_goal_faster_than_the_limits_is_stretched():
    """A goal whose times need more than the velocity limits is accepted with its timing
    stretched (the documented choice), logged, and the reference stays inside the
    velocity, acceleration limits; joint names in another order are mapped."""
    target = np.deg2rad([90.0, -20.0, 30.0, 0.0, 0.0, 90.0])
    order = [4, 2, 0, 5, 1, 3]
    with LockstepLoop(**CALM) as loop:
        loop.run_until(GOAL_AT)
        msg = trajectory_msg([target[order]], [0.2], names=[NAMES[i] for i in order])
        assert loop.send(msg) == 'accepted'
        traj, limits = loop.servo.core.traj, loop.servo.core.limits
        end = traj.end_time
        loop.run_until(end + 0.3)
        rec = loop.record()
        lines = loop.log_lines('servo_node', 'goal timing stretched')
        assert loop.servo.core.stats['stretched_goals'] == 1
    assert len(lines) == 1 and 'segment 0: 0.200 s ->' in lines[0]
    (k, gap, actual), = traj.stretched
    assert k == 0 and gap == pytest.approx(0.2)
    assert actual == pytest.approx(end - traj.start_time, abs=1e-9)
    # joint 1: 90 deg at 2 rad/s, 5 rad/s^2, 30 rad/s^3 takes pi/4 + 2/5 + 5/30 s
    assert actual == pytest.approx(np.pi / 4 + 2 / 5 + 5 / 30, abs=1e-6)
    assert np.all(np.abs(rec['qd_ref']) <= limits.velocity * (1 + 1e-9))
    assert np.all(np.abs(rec['qdd_ref']) <= limits.acceleration * (1 + 1e-9))
    assert np.abs(rec['qd_ref'][:, 0]).max() > 0.99 * limits.velocity[0]  # used the limit
    np.testing.assert_allclose(rec['q_ref'][-1], target, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec['q'][-1], target, rtol=0, atol=np.deg2rad(0.05))
    report('stretched goal', requested_s=gap, planned_s=actual,
           max_error_deg=np.rad2deg(max_error(rec)))  # fmt: skip


def test_bad_effort_commands_are_rejected_the_last_one_held_then_brakes():
    """arm_sim alone, commanded by the test: a valid command, then wrong lengths and
    non-finite values (rejected, logged, the valid one stays applied and they do not count
    for the brake timeout), then silence: brake_timeout_s of simulated time after the last
    valid command the brakes engage, the velocity is zero and the position holds."""
    brake_s = 0.2
    with LockstepLoop(arm={'lockstep_timeout_s': 0.002, 'brake_timeout_s': brake_s},
                      servo=False, dynamics=False) as loop:  # fmt: skip
        arm = loop.arm
        states = loop.messages('joint_states', JointState)
        # the plant's own gravity torque, plus 12 N m on joint 1: it turns (friction 6.3 N m)
        u = arm.plant.model.g(arm.plant.q) + np.array([12.0, 0, 0, 0, 0, 0])
        loop.publish('effort_commands', Float64MultiArray(data=u.tolist()))
        loop.spin_until(lambda: not arm.braking and arm.steps >= 1, 10.0)
        t_valid = arm.last_command_time
        cases = [
            ('5 values', [1.0] * 5, 'must have 6 values, got 5'),
            ('7 values', [1.0] * 7, 'must have 6 values, got 7'),
            ('no values', [], 'effort command is empty'),
            ('10 000 values', [0.0] * 10_000, 'must have 6 values, got 10000'),
            ('NaN', [0.0, math.nan, 0, 0, 0, 0], 'NaN or infinite'),
            ('inf', [math.inf, 0, 0, 0, 0, 0], 'NaN or infinite'),
            ('-inf', [0, 0, 0, 0, 0, -math.inf], 'NaN or infinite'),
        ]
        given = []
        for case, data, reason in cases:
            n = arm.rejected
            loop.publish('effort_commands', Float64MultiArray(data=data))
            loop.spin_until(lambda n=n: arm.rejected > n, 10.0)
            assert reason in arm.rejections.last_reason['effort_commands'], case
            given.append(arm.rejections.last_reason['effort_commands'])
            steps = arm.steps
            loop.spin_until(lambda s=steps: arm.steps > s, 10.0)  # the timeout advances it
            np.testing.assert_array_equal(arm.plant.applied, arm.plant.saturate(u))
            assert not arm.braking
        loop.spin_until(lambda: arm.braking, 30.0)
        t_brake, q_brake = arm.plant.time, arm.plant.q.copy()
        loop.run_until(t_brake + 0.05)
        assert arm.last_command_time == t_valid  # the rejected ones did not count
        loop.pause_arm()
        key = RejectionLog.reason_key  # a reason is logged, or throttled behind its like
        loop.spin_until(lambda: loop.log_lines('arm_sim', 'brakes engaged') and all(
            any(key(r) in key(line) for line in loop.log_lines('arm_sim', 'rejected: '))
            for r in given), 10.0)  # fmt: skip
        brake_line = loop.log_lines('arm_sim', 'brakes engaged')[0]
    t = np.array([s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for _, s in states])
    qd = np.array([s.velocity for _, s in states])
    q = np.array([s.position for _, s in states])
    effort = np.array([s.effort for _, s in states])
    moving = (t > t_valid) & (t < t_brake - 1e-9)
    held = t > t_brake - 1e-9  # from the first period with the brakes on
    assert t_brake == pytest.approx(t_valid + brake_s + 1e-3, abs=1.5e-3)
    speed = float(np.abs(qd[moving][-1, 0]))
    assert speed > 0.05  # joint 1 was turning under the held command [rad/s]
    np.testing.assert_allclose(effort[moving], np.tile(arm.plant.saturate(u),
                               (moving.sum(), 1)), rtol=0, atol=0)  # fmt: skip
    assert held.sum() >= 40
    np.testing.assert_array_equal(qd[held], 0.0)
    np.testing.assert_array_equal(q[held], np.tile(q_brake, (held.sum(), 1)))
    np.testing.assert_array_equal(effort[held], 0.0)
    assert f'no valid effort command for {brake_s:g} s' in brake_line
    report('effort_commands', cases=len(cases), speed_at_brake_rad_s=speed,
           brake_after_s=t_brake - t_valid)  # fmt: skip


# -- 2. faults ------------------------------------------------------------------------------


def test_dynamics_node_dies_and_returns(undisturbed):
    """dynamics_node destroyed at 0.6 s, re-created at 1.2 s: the servo notices stale terms
    once (stale_terms_s = 0.02 s after the last), evaluates the model itself meanwhile,
    goes back to the received terms, and tracks within 2x the undisturbed error."""
    with LockstepLoop(**CALM) as loop:
        servo = loop.servo
        start_motion(loop)
        loop.run_until(0.6)
        before = dict(servo.core.stats)
        loop.remove_dynamics()
        loop.run_until(1.2)
        during = dict(servo.core.stats)
        loop.add_dynamics()
        loop.run_until(T_END)
        after = dict(servo.core.stats)
        rec = loop.record()
        stale = loop.log_lines('servo_node', 'dynamics_terms stale')
        fresh = loop.log_lines('servo_node', 'fresh dynamics_terms again')
    assert during['stale_events'] - before['stale_events'] == 1
    assert after['stale_events'] == during['stale_events']  # back for good
    assert len(stale) == 2 and len(fresh) == 2  # start-up (none yet) and this fault
    local = during['local_evaluations'] - before['local_evaluations']
    assert abs(local - (1.2 - 0.6 - 0.02) * 1000) <= 5, local
    assert after['local_evaluations'] - during['local_evaluations'] < 50  # until rematched
    np.testing.assert_array_equal(rec['q_ref'], undisturbed['q_ref'])
    window = (0.6, T_END)
    fault, normal = max_error(rec, window), max_error(undisturbed, window)
    assert fault <= 2.0 * normal, (fault, normal)
    report('dynamics_node dies', local_evaluations=local,
           max_error_deg=np.rad2deg(fault), undisturbed_deg=np.rad2deg(normal))  # fmt: skip


def test_joint_states_stop_hold_gravity_then_zero_then_resume(undisturbed):
    """The arm freezes at 1.0 s (mid-motion; off the executor, so its states stop and
    simulated time stands still). After state_timeout_s of steady time the servo logs it
    once and commands the gravity torque at the last measured q for hold_gravity_s, then
    zero once, then nothing. Goals are refused meanwhile. When states return it resumes
    from the measured state (no jump: e = 0, e' = 0), drops the goal, stops and holds."""
    timeout, hold = 0.5, 0.5  # [s] steady; long enough that a loaded machine never trips it
    with LockstepLoop(servo={'state_timeout_s': timeout, 'hold_gravity_s': hold}) as loop:
        servo = loop.servo
        commands = loop.messages('effort_commands', Float64MultiArray)
        start_motion(loop)
        loop.run_until(1.0)
        loop.pause_arm()
        loop.spin_until(lambda: servo.core.stats['state_lost_events'] == 1, 10.0)
        core = servo.core
        lost_at, last_state_at, q_last = core.lost_since, core.state.accepted_at, core.state.q
        assert loop.send_goal([np.zeros(6)], [1.0]) == 'rejected'
        assert 'joint_states lost' in servo.core.rejections.last_reason['goal']
        loop.spin_until(lambda: servo.core.released, 10.0)
        loop.spin_for(0.2)  # silence after the zero
        quiet_until = time.monotonic()
        n_before = len(servo.core.record)
        loop.resume_arm()
        t_resume = loop.time
        loop.run_until(t_resume + 1.0)
        rec = loop.record()
        stats = dict(servo.core.stats)
        lost_lines = loop.log_lines('servo_node', 'no valid joint_states')
        zero_lines = loop.log_lines('servo_node', 'zero torque commanded')
        back_lines = loop.log_lines('servo_node', 'joint_states back')
    assert lost_at - last_state_at >= timeout
    assert stats['state_lost_events'] == 1 and len(lost_lines) == 1 and len(zero_lines) == 1
    assert stats['aborted_goals'] == 1 and 'the active goal is dropped' in back_lines[0]
    after_loss = [(w, np.array(m.data)) for w, m in commands if lost_at <= w <= quiet_until]
    g_hold = servo.core.dac.quantize(MODEL.g(q_last)).command
    *holding, (t_zero, zero) = after_loss
    assert len(holding) >= 5
    for _, c in holding:
        np.testing.assert_array_equal(c, g_hold)
    np.testing.assert_array_equal(zero, 0.0)
    assert t_zero - holding[0][0] >= hold - 0.02  # the first check may be one tick late
    assert t_zero - lost_at >= hold
    # resumed: the first period starts at the measured state, then a stop and a hold
    first = {k: v[n_before] for k, v in rec.items()}
    assert first['t'] == pytest.approx(t_resume)
    np.testing.assert_array_equal(first['q_ref'], first['q'])
    np.testing.assert_array_equal(first['qd_ref'], first['qd'])
    np.testing.assert_array_equal(first['qdd_ref'], 0.0)
    speed = float(np.abs(first['qd']).max())
    assert speed > 0.3  # it was moving when it froze [rad/s]
    resumed = {k: v[n_before:] for k, v in rec.items()}
    assert np.abs(resumed['qd'][-1]).max() < 1e-3  # stopped [rad/s]
    stop = reference_from_state(first['q'], first['qd'], first['t'], servo.core.limits)
    np.testing.assert_allclose(resumed['q'][-1], stop.final_position, rtol=0,
                               atol=np.deg2rad(0.1))  # fmt: skip
    worst = max_error(resumed)
    assert worst < 2.0 * max_error(undisturbed)
    report('joint_states stop', hold_commands=len(holding), speed_at_freeze_rad_s=speed,
           stop_distance_deg=float(np.rad2deg(np.abs(stop.final_position - first['q']).max())),
           max_error_after_resume_deg=np.rad2deg(worst))  # fmt: skip


def test_servo_restarted_mid_motion_takes_over_without_a_jump(undisturbed):
    """servo_node destroyed at 1.0 s, mid-motion, and created again: the arm holds the
    last command until its lockstep timeout advances it; the new servo starts from the
    measured state (e = 0, e' = 0), its first command is the model torque for that state
    (close to the gravity torque and to the old servo's last command, no step), and it
    brings the arm to rest and holds it there."""
    with LockstepLoop() as loop:
        start_motion(loop)
        loop.run_until(1.0)
        loop.stop_servo()
        loop.start_servo()
        t_restart = loop.time
        loop.run_until(t_restart + 1.0)
        old, new = loop.record(loop.servo_records[0]), loop.record()
        limits, kv = loop.servo.core.limits, loop.servo.core.law.kv
    first = {k: v[0] for k, v in new.items()}
    assert first['t'] >= t_restart and first['t'] - old['t'][-1] <= 0.003
    np.testing.assert_array_equal(first['q_ref'], first['q'])
    np.testing.assert_array_equal(first['qd_ref'], first['qd'])
    np.testing.assert_array_equal(first['qdd_ref'], 0.0)
    speed = float(np.abs(first['qd']).max())
    assert speed > 0.3  # it was moving [rad/s]
    g = MODEL.g(first['q'])
    jump = np.abs(first['command'] - old['command'][-1])
    off_g = np.abs(first['command'] - g)
    # what holding the measured q would have commanded: the velocity error alone, A kv qd
    A = MODEL.A(first['q'])
    assert np.abs(A @ (kv * first['qd'])).max() > 3 * off_g.max()
    assert jump.max() < 15.0 and off_g.max() < 15.0, (jump, off_g)  # [N m]
    assert np.abs(new['qd'][-1]).max() < 1e-3
    stop = reference_from_state(first['q'], first['qd'], first['t'], limits)
    np.testing.assert_allclose(new['q'][-1], stop.final_position, rtol=0, atol=np.deg2rad(0.1))
    worst = max_error(new)
    assert worst < 2.0 * max_error(undisturbed)
    report('servo restart', speed_rad_s=speed, command_jump_nm=float(jump.max()),
           command_minus_gravity_nm=float(off_g.max()), max_error_deg=np.rad2deg(worst))


def test_reference_from_state():
    """The start/resume reference: a hold at rest; moving, a stop within the limits that
    starts exactly at the measured state and never reverses."""
    from puma560_control.servo.trajectory import JointLimits

    limits = JointLimits(np.full(6, -3.0), np.full(6, 3.0), [2.0] * 6, [5.0] * 6, [30.0] * 6)
    q = np.array([0.3, -0.2, 0.5, 0.2, 0.3, 0.4])
    hold = reference_from_state(q, np.zeros(6), 1.0, limits)
    assert hold.end_time == 1.0 and np.array_equal(hold.sample(5.0)[0], q)
    qd = np.array([0.8, -0.5, 1.9, 0.0, 0.05, -1.2])
    traj = reference_from_state(q, qd, 1.0, limits)
    t = np.arange(1.0, traj.end_time + 0.01, 1e-3)
    s = [traj.sample(x) for x in t]
    Q, QD, QDD = (np.array(x) for x in zip(*s, strict=True))
    np.testing.assert_array_equal(Q[0], q)
    np.testing.assert_array_equal(QD[0], qd)
    assert np.all(np.sign(qd) * QD >= -1e-12)  # never reverses
    assert np.all(np.abs(QD) <= 2.0 * (1 + 1e-9)) and np.all(np.abs(QDD) <= 5.0 * (1 + 1e-9))
    np.testing.assert_allclose(QD[-1], 0.0, atol=1e-12)
    # joint 3 from 1.9 rad/s: 1.9 / 5 + 5 / 30 s at 1.9 / 2 rad/s on average
    assert traj.final_position[2] - q[2] == pytest.approx(1.9 / 2 * (1.9 / 5 + 5 / 30))
    # a stop that leaves a position limit: the same time-optimal stop, planned past it and
    # flagged (the arm cannot stop sooner), still starting exactly at the measured state
    near = q.copy()
    near[2] = 2.95
    beyond = reference_from_state(near, qd, 1.0, limits)
    assert beyond.beyond_limits and not traj.beyond_limits
    np.testing.assert_array_equal(beyond.sample(1.0)[1], qd)
    assert beyond.final_position[2] - near[2] == pytest.approx(1.9 / 2 * (1.9 / 5 + 5 / 30))
    assert beyond.final_position[2] > limits.position_max[2]


# -- 3. property: random messages at the nodes' checks ---------------------------------------

finite_or_not = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                          st.sampled_from([0.0, 1e308, -1e308, 5e-324, math.nan, math.inf]))
vectors = st.lists(finite_or_not, max_size=9)
names = st.one_of(st.permutations(NAMES).map(list),
                  st.lists(st.sampled_from([*NAMES, 'gripper', '']), max_size=8))
stamps = st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1))


@st.composite
def joint_states(draw):
    # half the time the right length, so that well-formed states are drawn often enough for
    # the accept path to be exercised (with 0..8 alone, ~1 in 30 examples)
    n = draw(st.one_of(st.just(6), st.integers(0, 8)))
    good = st.lists(st.floats(-3, 3), min_size=n, max_size=n)
    msg = JointState()
    msg.name = draw(names)
    msg.position = draw(st.one_of(good, vectors))
    msg.velocity = draw(st.one_of(good, vectors))
    sec, nanosec = draw(stamps)
    msg.header.stamp = TimeMsg(sec=sec, nanosec=nanosec)
    return msg


@st.composite
def terms_messages(draw):
    """Valid dynamics_terms, perturbed: a value, the layout, or everything random."""
    q = np.array(draw(st.lists(st.floats(-3, 3), min_size=6, max_size=6)))
    msg = pack_terms(*MODEL.terms(q), q, draw(st.floats(0, 100)))
    data = list(msg.data)
    kind = draw(st.sampled_from(['value', 'values', 'layout', 'random', 'none']))
    if kind == 'value':
        data[draw(st.integers(0, len(data) - 1))] = draw(finite_or_not)
    elif kind == 'values':
        for _ in range(draw(st.integers(1, 20))):
            data[draw(st.integers(0, len(data) - 1))] = draw(finite_or_not)
    elif kind == 'layout':
        dim = msg.layout.dim[draw(st.integers(0, len(BLOCKS) - 1))]
        field = draw(st.sampled_from(['label', 'size', 'stride']))
        if field == 'label':
            dim.label = draw(st.text(max_size=3))
        else:
            setattr(dim, field, draw(st.integers(0, 2**32 - 1)))
    elif kind == 'random':
        msg.layout.dim = [MultiArrayDimension(label=draw(st.sampled_from(['stamp', 'q', 'A', 'x'])),
                                              size=draw(st.integers(0, 200)),
                                              stride=draw(st.integers(0, 200)))
                          for _ in range(draw(st.integers(0, 7)))]  # fmt: skip
        data = draw(st.lists(finite_or_not, max_size=200))
    msg.data = data
    return msg


ACCEPTED = {'joint_states': 0, 'dynamics_terms': 0, 'effort_commands': 0}


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
@given(states=st.lists(joint_states(), min_size=1, max_size=3), terms=terms_messages(),
       effort=st.one_of(vectors, st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6)))
def test_random_messages_at_the_node_checks(states, terms, effort):
    """What the nodes call on every message (JointStateInput.accept, unpack_terms, the
    arm's check_effort_command) never raises anything but ValueError (accept returns a
    reason instead) and never lets a non-finite value through."""
    clock = iter(np.arange(0.0, 100.0, 0.6))  # steady time passes: restarts get exercised
    inp = JointStateInput(NAMES, restart_after_s=1.0, clock=lambda: next(clock))
    for msg in states:
        reason = inp.accept(msg)
        assert reason is None or (isinstance(reason, str) and reason)
        if reason is None:
            ACCEPTED['joint_states'] += 1
            assert inp.q.shape == inp.qd.shape == (6,)
            assert np.isfinite(inp.q).all() and np.isfinite(inp.qd).all()
            assert math.isfinite(inp.stamp)
    try:
        t = unpack_terms(terms)
    except ValueError:
        pass
    else:
        ACCEPTED['dynamics_terms'] += 1
        for a in (t.A, t.B, t.C, t.g, t.q):
            assert np.isfinite(a).all()
        assert math.isfinite(t.stamp)
        np.linalg.cholesky(t.A)
    try:
        tau = check_effort_command(Float64MultiArray(data=effort).data)
    except ValueError:
        pass
    else:
        ACCEPTED['effort_commands'] += 1
        assert tau.shape == (6,) and np.isfinite(tau).all()


def test_random_messages_sometimes_pass():
    """The property test means something only if some random messages were accepted."""
    if not all(ACCEPTED.values()):  # run alone: run the property test first
        test_random_messages_at_the_node_checks()
    assert all(v > 0 for v in ACCEPTED.values()), ACCEPTED


def test_rejection_log_throttles_per_reason():
    lines = []
    now = [0.0]
    log = RejectionLog(lines.append, period_s=1.0, clock=lambda: now[0], max_reasons=3)
    for k in range(10):
        log.reject('joint_states', f'stamp {k} is older than the last accepted {k + 1}')
    log.reject('joint_states', 'position contains NaN or infinite values')
    assert len(lines) == 2 and log.total('joint_states') == 11  # one line per reason
    now[0] = 1.5
    log.reject('joint_states', 'stamp 20 is older than the last accepted 21')
    assert lines[-1].endswith('(9 more like it in the last 1.5 s)')
    for k in range(5):  # beyond max_reasons the rest share one throttle
        log.reject('joint_states', f"unknown joint names ['{chr(97 + k)}']")
    assert len(log.by_reason) == 4 and len(lines) == 5
