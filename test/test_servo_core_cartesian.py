"""
The servo's core with Cartesian references, ROS-free (puma560_control.servo.servo_core): its
compiled Cartesian period against the numpy reference (cartesian_law.CartesianLaw), the
task-terms input and its checks, and the policies (stale task terms, non-finite torques,
lost states, the IK baseline) for Cartesian references.

CartesianLaw and the compiled period share the law's kernel (operational._osc_into), so
their agreement checks the period's assembly (friction feedforward, saturation, D/A, the
joint image), not the law: test_osc_oracle holds both to the formula.

Tolerances: the compiled period and the numpy law evaluate the same sums in another order
(loops against BLAS), so tau agrees to 1e-12 relative to its size and the command to the
D/A step where a rounding boundary lies between them (it does for none of the states here).
"""

import math

import numpy as np
import pytest

from puma560_control.servo import kernels
from puma560_control.servo.cartesian_law import CartesianLaw, cartesian_gains
from puma560_control.servo.cartesian_trajectory import joint_to_cartesian, validate_pose
from puma560_control.servo.dac import DAC
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import PUMA560_LIMITS, Trajectory
from puma560_control.wire import task_terms as task_msg
from puma560_control.wire.terms_msg import TASK_LAYOUT, DynamicsTerms, pack_terms
from puma560_dynamics import ExplicitModel
from puma560_dynamics.friction import STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.operational import DAMPING_ONSET, MAX_DAMPING, task_terms
from puma560_dynamics.parameters import BREAKAWAY_TORQUE
from puma560_dynamics.rotations import exp_so3, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

NAMES = [f'joint_{i}' for i in range(1, 7)]
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
MODEL = ExplicitModel('full', 'table_a3')
FRICTION = (BREAKAWAY_TORQUE, VISCOUS_FRICTION, STICTION_VELOCITY)


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def make_core(**config):
    logs = []
    log = Log(*(lambda m, lv=lv: logs.append((lv, m)) for lv in ('info', 'warn', 'error')))
    clock = Clock()
    core = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, friction=FRICTION,
                                 **config), log, clock=clock)  # fmt: skip
    return core, logs, clock


def state(core, t, q=Q0, qd=(0.0,) * 6):
    assert core.accept_state_values(np.array(q, dtype=float), np.array(qd, dtype=float),
                                    round(t * 1e9))  # fmt: skip


def terms_at(q, t, kin=None, **kw):
    """Terms with task terms at q, stamped t, carrying the source they were computed for
    (the tool of ``kin``, the damping schedule of ``kw``)."""
    kin = kin or ToolKinematics()
    A, B, C, g = MODEL.terms(q)
    source = task_msg.TaskSource.of(kin.tool, kw.get('onset', DAMPING_ONSET),
                                    kw.get('max_damping', MAX_DAMPING))  # fmt: skip
    return DynamicsTerms(t, np.array(q), A, B, C, g, task_terms(kin, A, q, **kw),
                         source.values())  # fmt: skip


ROT = (0.0, 0.0, math.radians(30.0))


def target(dp=(0.0, 0.32, -0.24), rot=ROT, q=Q0):
    T = ToolKinematics().fk(q)
    return validate_pose(T[:3, 3] + dp, quat_from_matrix(exp_so3(rot) @ T[:3, :3]))


def test_compiled_period_is_the_numpy_law():
    """kernels.cartesian_command = CartesianLaw.torque (law, friction feedforward on
    Jbar xd_d, saturation, D/A), and its joint image is q + Jbar e, Jbar xd_d,
    Jbar (xdd_d - Jd qd)."""
    kin = ToolKinematics()
    kp, kv = cartesian_gains()
    law = CartesianLaw(kin, kp, kv)
    dac = DAC()
    rng = np.random.default_rng(12)
    for _ in range(20):
        q = Q0 + rng.uniform(-0.2, 0.2, 6)
        qd = rng.uniform(-1.0, 1.0, 6)
        A, B, C, g = MODEL.terms(q)
        tt = task_terms(kin, A, q)
        ref = joint_to_cartesian(kin, q + rng.uniform(-1e-3, 1e-3, 6), rng.uniform(-1, 1, 6),
                                 rng.uniform(-2, 2, 6))  # fmt: skip
        want = law.torque(q, qd, ref, tt, B, C, g)
        tau, err, command = np.empty(6), np.empty(12), np.empty(6)
        image = (np.empty(6), np.empty(6), np.empty(6))
        status = kernels.cartesian_command(
            kin.geometry, kin.tool, q, qd, *ref, kp, kv, tt.J, tt.Lambda, tt.D, tt.E, tt.Jbar,
            B, C, g, True, np.asarray(BREAKAWAY_TORQUE), np.asarray(VISCOUS_FRICTION),
            STICTION_VELOCITY, dac.max_torque, dac.lsb, float(dac.code_min),
            float(dac.code_max), True, tau, err, *image, command)  # fmt: skip
        assert status == int(want.saturated.any())
        np.testing.assert_allclose(tau, want.tau, rtol=0, atol=1e-12 * np.abs(want.tau).max())
        np.testing.assert_array_equal(command, want.command)
        np.testing.assert_allclose(err, np.concatenate([want.e, want.edot]), rtol=0,
                                   atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(image[0], q + tt.Jbar @ want.e, rtol=0, atol=1e-15)
        np.testing.assert_allclose(image[1], tt.Jbar @ ref.velocity, rtol=0, atol=1e-13)
        jdqd = kin.jdot_qd(q, qd)
        np.testing.assert_allclose(image[2], tt.Jbar @ (ref.acceleration - jdqd), rtol=0,
                                   atol=1e-12)  # fmt: skip


def test_core_period_with_a_cartesian_reference():
    """One period of the core on received terms = the numpy law on the same terms."""
    core, logs, _ = make_core()
    state(core, 0.0)
    core.take_terms(terms_at(Q0, 0.0))
    traj = core.send_pose(target())
    q, qd = Q0 + 1e-3, np.full(6, 0.05)
    state(core, 0.5, q, qd)
    core.take_terms(terms_at(q, 0.5))
    command = core.step().copy()
    kp, kv = cartesian_gains()
    want = CartesianLaw(ToolKinematics(), kp, kv).torque(q, qd, traj.sample(0.5), core.task,
                                                         core.terms.B, core.terms.C,
                                                         core.terms.g)  # fmt: skip
    np.testing.assert_array_equal(command, want.command)
    np.testing.assert_allclose(core.cartesian_error[:6], want.e, rtol=0, atol=1e-15)
    assert core.task_used is core.task
    assert core.stats['cartesian_periods'] == 1 and core.stats['task_local_evaluations'] == 0


def msg_of(terms, dims=None, kin=None, **kw):
    """The dynamics_terms message of ``terms`` with its task blocks, computed for the tool of
    ``kin`` and the damping schedule of ``kw`` (another ``dims``: a relabelled layout)."""
    kin = kin or ToolKinematics()
    source = task_msg.TaskSource.of(kin.tool, kw.get('onset', DAMPING_ONSET),
                                    kw.get('max_damping', MAX_DAMPING))  # fmt: skip
    msg = pack_terms(terms.A, terms.B, terms.C, terms.g, terms.q, terms.stamp, terms.task,
                     source)  # fmt: skip
    if dims is not None:
        for d, (lb, sz, st) in zip(msg.layout.dim, dims, strict=True):
            d.label, d.size, d.stride = lb, sz, st
    return msg


TOOL = ToolKinematics(tool=np.diag([1.0, 1, 1, 1]) + np.eye(4, k=3) * 0.1)


@pytest.mark.parametrize('make, words, counter, what', [
    (lambda: msg_of(terms_at(Q0, 1.0), [('s', 1, 0)] + TASK_LAYOUT[1:]), 'unexpected layout',
     'rejected_terms', 'dynamics_terms'),
    (lambda: msg_of(terms_at(Q0, 1.0, kin=TOOL), kin=TOOL), 'different tool_offset',
     'rejected_task_terms', 'task_terms'),
    (lambda: msg_of(terms_at(np.deg2rad([0, -30, 60, 0, 8, 0]), 1.0, max_damping=0.2),
                    max_damping=0.2), 'different damping_onset or max_damping',
     'rejected_task_terms', 'task_terms'),
])  # fmt: skip
def test_task_terms_rejected_with_their_reason(make, words, counter, what):
    """Task blocks are trusted by what they carry (stamp, tool offset, damping schedule),
    checked against the servo's own: a mismatch or a bad layout is refused with its
    reason and replaces nothing."""
    core, logs, _ = make_core()
    good = terms_at(Q0, 0.5)
    assert core.accept_terms(msg_of(good))
    kept = core.task  # the good terms, as unpacked from their message
    for field in ('q', 'J', 'Jbar', 'Lambda', 'D', 'E', 'measures'):
        np.testing.assert_array_equal(getattr(kept, field), getattr(good.task, field),
                                      err_msg=field)  # fmt: skip
    assert kept.damping == good.task.damping
    assert not core.accept_terms(make())
    assert core.task is kept  # the rejected message replaced nothing
    assert core.task_stamp == 0.5
    assert core.stats[counter] == 1
    assert words in core.rejections.last_reason[what]
    assert any(lv == 'warn' and f'{what} rejected' in m for lv, m in logs)


def test_stale_task_terms_are_evaluated_locally_and_logged_once():
    core, logs, _ = make_core()
    state(core, 0.0)
    core.take_terms(terms_at(Q0, 0.0))
    core.send_pose(target())
    for k in range(1, 101):  # 0.1 s with dynamics terms but no new task terms
        t = 1e-3 * k
        state(core, t)
        core.take_terms(DynamicsTerms(t, Q0, *MODEL.terms(Q0)))  # no .task
        assert np.isfinite(core.step()).all()
    stale = [m for _, m in logs if m.startswith('task_terms stale')]
    assert len(stale) == 1 and '0.021 s old' in stale[0]
    assert core.stats['task_local_evaluations'] == 100 - 20
    core.take_terms(terms_at(Q0, 0.101))
    state(core, 0.101)
    core.step()
    assert core.stats['task_local_evaluations'] == 80
    assert any(m == 'fresh task_terms again: using them' for _, m in logs)


def test_absurd_task_terms_never_give_a_nonfinite_command():
    """Finite but absurd task terms (Lambda = 1e308 I passes the message checks) overflow
    the law: the command is then the local model's, logged, never NaN."""
    core, logs, _ = make_core()
    state(core, 0.0)
    good = terms_at(Q0, 0.0)
    core.take_terms(good)
    core.send_pose(target())
    bad = good.task.__class__(**{**good.task.__dict__, 'Lambda': 1e308 * np.eye(6)})
    assert core.take_terms(DynamicsTerms(0.001, Q0, good.A, good.B, good.C, good.g, bad,
                                         good.source))
    state(core, 0.001, Q0, np.full(6, 0.1))
    command = core.step()
    assert np.isfinite(command).all()
    assert core.stats['nonfinite_torques'] == 1
    assert any('non-finite torque' in m and 'the local model' in m for _, m in logs)


def test_lost_states_during_a_cartesian_motion():
    """States lost mid-motion: gravity hold, goals refused ('state'); on return the
    Cartesian goal is dropped and the reference restarts in joint space at the measured
    state (e = 0)."""
    core, logs, clock = make_core(state_timeout_s=0.5, hold_gravity_s=0.2)
    state(core, 0.0)
    core.take_terms(terms_at(Q0, 0.0))
    core.send_pose(target())
    state(core, 0.5)
    core.step()
    clock.t = 0.6
    assert np.allclose(core.watch(), core.dac.quantize(MODEL.g(Q0)).command)
    assert not core.accept_pose(*target().position.reshape(1, 3), target().orientation)
    assert core.rejections.last_reason['target_pose'].startswith('state: joint_states lost')
    clock.t = 1.0
    q = Q0 + 0.01
    state(core, 0.6, q, np.zeros(6))
    assert isinstance(core.traj, Trajectory) and not core.cartesian
    assert core.stats['aborted_goals'] == 1
    np.testing.assert_array_equal(core.traj.sample(0.7)[0], q)


def test_joint_tracking_baseline_follows_the_path_by_ik():
    """cartesian_tracking 'joint': the period's joint reference is the IK of the Cartesian
    reference on its branch (q_d, J^-1 xd_d), followed by joint computed torque."""
    core, _, _ = make_core(cartesian_tracking='joint')
    kin = ToolKinematics()
    state(core, 0.0)
    core.take_terms(terms_at(Q0, 0.0))
    traj = core.send_pose(target())
    state(core, 1.0)
    core.step()
    s = traj.sample(1.0)
    T = kin.fk(core.ref[0])
    np.testing.assert_allclose(T[:3, 3], s.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.jacobian(core.ref[0]) @ core.ref[1], s.velocity, rtol=0,
                               atol=1e-12)  # fmt: skip
    assert core.stats['cartesian_periods'] == 1 and core.stats['task_local_evaluations'] == 0


def test_send_goal_pose_arguments():
    from puma560_control.tools.send_goal import parse_args

    args, ros = parse_args(['--pose', '0.5', '0.1', '0.4', '0', '0', '0', '1', '--frame',
                            'base_link', '--wait', '--ros-args', '-r', 'x:=y'])  # fmt: skip
    assert args.pose == [0.5, 0.1, 0.4, 0.0, 0.0, 0.0, 1.0] and args.wait
    assert args.frame == 'base_link' and ros == ['--ros-args', '-r', 'x:=y']
    for bad in (['--pose', '0.5', '0.1', '0.4', '0', '0', '0', '1', '--deg', *['0'] * 6],
                ['--pose', '0.5', '0.1', '0.4', '0', '0', '0'],
                ['--pose', 'nan', '0.1', '0.4', '0', '0', '0', '1'], []):  # fmt: skip
        with pytest.raises(SystemExit):
            parse_args(bad)


def test_send_goal_pose_wait_judges_settling_against_the_plan():
    """send_goal --pose --wait: the target's plan is the first Cartesian ~/plan newer than
    the one latched before sending; the arm counts as settled only once the states' stamp
    has passed that plan's end, not when the pose is met on the way (a long path passing
    through it, or the start already there)."""
    from puma560_control.tools.send_goal import plan_of_target, settled_on_plan

    plans = [(3.0, 1.0, 1.0, 2.0), (4.0, 0.0, 5.0, 6.0), (5.0, 1.0, 7.0, 9.5)]
    assert plan_of_target(plans, 3.0) == plans[2]  # not the joint one, not the old one
    assert plan_of_target(plans, 5.0) is None
    still = np.zeros(6)
    tol = (1e-3, 1e-3, 0.01)
    assert not settled_on_plan(None, 10.0, 0.0, 0.0, still, *tol)  # no plan seen yet
    assert not settled_on_plan(plans[2], 9.0, 0.0, 0.0, still, *tol)  # on the way
    assert settled_on_plan(plans[2], 9.5, 0.0, 0.0, still, *tol)
    assert not settled_on_plan(plans[2], 9.6, 2e-3, 0.0, still, *tol)  # off the pose
    assert not settled_on_plan(plans[2], 9.6, 0.0, 0.0, np.full(6, 0.02), *tol)  # moving


def test_run_time_gains_keep_the_task_terms_source_check():
    """A run-time parameter change (servo_node adopts a core built from the new values)
    during a Cartesian motion: the next period runs the new Cartesian gains on the received
    task terms (their source is still this servo's: tool offset and damping schedule are
    read-only), and terms of another tool are still refused."""
    core, _, _ = make_core()
    state(core, 0.0)
    core.take_terms(terms_at(Q0, 0.0))
    traj = core.send_pose(target())
    wn = (10.0, 12.0, 14.0, 20.0, 22.0, 24.0)
    core.adopt(ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, friction=FRICTION,
                                     cartesian_natural_frequency=wn, stale_terms_s=0.03),
                         core.log, core.clock))  # fmt: skip
    assert core.traj is traj  # the motion goes on
    q, qd = Q0 + 1e-3, np.full(6, 0.05)
    state(core, 0.5, q, qd)
    assert core.accept_terms(msg_of(terms_at(q, 0.5)))
    command = core.step().copy()
    kp, kv = cartesian_gains(wn)
    want = CartesianLaw(ToolKinematics(), kp, kv).torque(q, qd, traj.sample(0.5), core.task,
                                                         core.terms.B, core.terms.C,
                                                         core.terms.g)  # fmt: skip
    np.testing.assert_array_equal(command, want.command)
    assert core.task_used is core.task and core.stats['task_local_evaluations'] == 0
    assert not core.accept_terms(msg_of(terms_at(q, 0.6, kin=TOOL), kin=TOOL))
    assert 'different tool_offset' in core.rejections.last_reason['task_terms']
