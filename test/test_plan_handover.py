"""
Planning off the period's thread (servo.plan_handover, ServoCore with ``planning: thread``),
issue 17: a target is planned by another thread from the active reference's state at a
future period (t_swap) and swapped in at the first period at or after it, without a jump;
the active reference runs on until then; the newest of several requests wins and none is
planned twice; a late plan is planned again; a plan whose reference was replaced is dropped.
No ROS. The planning thread here is a real thread; the test waits for its hand-over (up to
10 s of wall time), and what is asserted does not depend on how long it took.
"""

import math
import threading
import time

import numpy as np
import pytest

from puma560_control.servo.cartesian_trajectory import (
    CartesianTrajectory,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.servo.plan_handover import PlanHandover, ReadyPlan
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import PUMA560_LIMITS
from puma560_dynamics.rotations import exp_so3, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

NAMES = [f'joint_{i}' for i in range(1, 7)]
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
KIN = ToolKinematics()
LEAD = 0.02  # [s]


def make_core(**config):
    logs = []
    log = Log(*(lambda m, lv=lv: logs.append((lv, m)) for lv in ('info', 'warn', 'error')))
    config = {'planning': 'thread', 'plan_lead_s': LEAD, **config}
    core = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, local_model=True,
                                 **config), log)  # fmt: skip
    return core, logs


def period(core, t, q=Q0):
    assert core.accept_state_values(np.array(q, dtype=float), np.zeros(6), round(t * 1e9))
    return core.step()


def target(dz=-0.1, rot=0.0, q=Q0):
    T = KIN.fk(q)
    return validate_pose(T[:3, 3] + [0.0, 0.0, dz],
                         quat_from_matrix(exp_so3([0.0, 0.0, rot]) @ T[:3, :3]))


def planner_thread(core):
    th = threading.Thread(target=core.plan_next, args=(10.0,), daemon=True)
    th.start()
    return th


def wait_ready(core):
    deadline = time.monotonic() + 10.0
    while core.handover.ready is None:
        assert time.monotonic() < deadline, 'no plan within 10 s'
        time.sleep(0.001)
    return core.handover.ready


def test_a_target_swaps_in_at_its_period_without_a_jump():
    core, logs = make_core()
    for k in range(10):
        period(core, 0.001 * k)
    joint = core.traj
    p = target()
    assert core.accept_pose(p.position, p.orientation)
    assert core.traj is joint and core.wants_task_terms()  # planned elsewhere meanwhile
    th = planner_thread(core)
    ready = wait_ready(core)
    assert ready.t_swap == pytest.approx(0.009 + LEAD, abs=1e-12)
    t, k = 0.0, 10
    while True:
        t = 0.001 * k
        period(core, t)
        if t < ready.t_swap:  # the active reference runs on until the swap period
            assert core.traj is joint
        else:
            break
        k += 1
    th.join(10.0)
    assert not th.is_alive()
    traj = core.traj
    assert isinstance(traj, CartesianTrajectory) and traj is ready.traj
    # it starts where the joint reference is at t_swap: pose, twist and its rate
    s_old = joint_to_cartesian(KIN, *joint.sample(ready.t_swap))
    s_new = traj.sample(ready.t_swap)
    np.testing.assert_allclose(s_new.position, s_old.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s_new.velocity, s_old.velocity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s_new.acceleration, s_old.acceleration, rtol=0, atol=1e-12)
    assert core.plan_info == (core.plan_seq, 1, ready.t_swap, traj.end_time)
    assert core.stats['poses'] == 1
    assert any('target_pose accepted' in m for _, m in logs)  # logged by the planner


def test_the_newest_of_many_targets_wins_and_none_is_planned_twice():
    core, _ = make_core()
    period(core, 0.0)
    targets = [target(dz) for dz in (-0.05, -0.1, -0.15)]
    for p in targets:
        assert core.accept_pose(p.position, p.orientation)
    assert core.handover.superseded == 2
    th = planner_thread(core)
    ready = wait_ready(core)
    assert ready.request.seq == 3
    np.testing.assert_array_equal(ready.request.item.position, targets[-1].position)
    k = 1
    while not isinstance(core.traj, CartesianTrajectory):
        period(core, 0.001 * k)
        k += 1
    th.join(10.0)
    assert core.stats['poses'] == 1 and core.handover.pending is None
    np.testing.assert_array_equal(core.traj.target.position, targets[-1].position)


def test_a_late_plan_is_planned_again_and_a_replaced_reference_drops_it():
    core, _ = make_core()
    for k in range(5):
        period(core, 0.001 * k)
    joint = core.traj
    p = target()
    h = core.handover
    h.submit('pose', p)
    req = h.take(0.0)
    plan = core.reference.plan_pose(p, 0.002, Q0)
    # offered for t_swap = 2 ms, but the periods at 2, 3 and 4 ms passed without it: late
    h.offer(ReadyPlan(req, plan, 0.002, joint))
    period(core, 0.005)
    assert core.traj is joint and h.ready is None and h.late == 1
    assert h.pending.item is p and h.pending.replans == 1  # planned again
    h.finish()
    # a plan of a reference that is no longer active is dropped
    req = h.take(0.0)
    h.offer(ReadyPlan(req, plan, 0.010, object()))
    period(core, 0.010)
    assert core.traj is joint and core.stats['dropped_plans'] == 1 and h.pending is None


def test_a_refused_target_is_logged_by_the_planner_and_changes_nothing():
    core, logs = make_core()
    period(core, 0.0)
    before = core.traj
    far = validate_pose([1.5, 0.0, 0.5], target().orientation)  # beyond the reach
    assert core.accept_pose(far.position, far.orientation)
    assert core.plan_next(10.0)
    assert core.traj is before and core.stats['rejected_poses'] == 1
    assert core.rejections.last_reason['target_pose'].startswith('unreachable')
    assert not core.wants_task_terms() and core.handover.in_flight is None


def test_long_joint_goals_go_to_the_planner_short_ones_stay_inline():
    from puma560_control.servo.trajectory import TrajectoryPoint

    core, _ = make_core(plan_inline_points=2)
    period(core, 0.0)
    pts = [TrajectoryPoint(list(Q0 + 0.01 * (i + 1)), [], [], 0.5 * (i + 1)) for i in range(3)]
    assert core.accept_goal(NAMES, pts[:2]) and core.stats['goals'] == 1  # inline
    assert core.accept_goal(NAMES, pts) and core.stats['goals'] == 1  # deferred
    assert core.handover.pending is not None and core.handover.pending.kind == 'goal'
    th = planner_thread(core)
    ready = wait_ready(core)
    k = 1
    while core.traj is not ready.traj:
        period(core, 0.001 * k)
        k += 1
    th.join(10.0)
    assert core.stats['goals'] == 2 and math.isclose(core.traj.end_time, ready.t_swap + 1.5)


def test_planning_is_validated():
    with pytest.raises(ValueError, match='planning must be one of'):
        make_core(planning='later')


def test_handover_close_wakes_the_planner():
    h = PlanHandover()
    out = []
    th = threading.Thread(target=lambda: out.append(h.take(10.0)), daemon=True)
    th.start()
    h.close()
    th.join(10.0)
    assert out == [None]


def test_a_late_request_is_planned_with_a_doubled_lead():
    """On a machine slower than the lead, a plan must not be late forever: each time a
    request came late, its next plan looks twice as far ahead."""
    core, _ = make_core()
    for k in range(3):
        period(core, 0.001 * k)
    h = core.handover
    p = target()
    h.submit('pose', p)
    late = h.take(0.0)
    h.offer(ReadyPlan(late, None, 0.0, core.traj))
    h.settle(replan=late)  # what a late plan's period does
    h.finish()
    assert h.pending.replans == 1
    th = planner_thread(core)
    ready = wait_ready(core)
    assert ready.t_swap == pytest.approx(0.002 + 2 * LEAD, abs=1e-12)
    k = 3
    while not isinstance(core.traj, CartesianTrajectory):
        period(core, 0.001 * k)
        k += 1
    th.join(10.0)
    assert core.traj.start_time == ready.t_swap


def test_a_hold_wins_over_a_target_still_waiting_to_be_planned():
    """~/hold while a target waits for the planning thread: it is dropped, never planned,
    and the stop runs on; a target sent after the hold is planned and swapped in."""
    core, _ = make_core()
    for k in range(5):
        period(core, 0.001 * k)
    p = target()
    assert core.accept_pose(p.position, p.orientation) and core.wants_task_terms()
    core.hold()
    stop = core.traj
    assert core.handover.pending is None and core.stats['dropped_plans'] == 1
    assert not core.wants_task_terms()
    assert not core.plan_next(0.0)  # nothing left to plan
    for k in range(5, 60):
        period(core, 0.001 * k)
        assert core.traj is stop
    p2 = target(dz=-0.05)
    assert core.accept_pose(p2.position, p2.orientation)
    th = planner_thread(core)
    ready = wait_ready(core)
    k = 60
    while core.traj is stop:
        period(core, 0.001 * k)
        k += 1
    th.join(10.0)
    assert core.traj is ready.traj and isinstance(core.traj, CartesianTrajectory)
    np.testing.assert_array_equal(core.traj.target.position, p2.position)


@pytest.mark.parametrize('when', ['in flight', 'ready'])
def test_a_hold_wins_over_a_target_being_planned_or_waiting_for_its_period(when):
    """The plan made (or offered) before a hold never swaps in after it, even when it was
    planned from the reference active at its period (the epoch drops it, not the base)."""
    core, _ = make_core()
    for k in range(5):
        period(core, 0.001 * k)
    h = core.handover
    p = target()
    assert core.accept_pose(p.position, p.orientation)
    req = h.take(0.0)  # the planning thread took it
    if when == 'ready':
        h.offer(ReadyPlan(req, core.reference.plan_pose(p, 0.010, Q0), 0.010, core.traj))
    core.hold()
    stop = core.traj
    assert h.ready is None and not core.wants_task_terms()
    if when == 'in flight':  # its plan arrives after the hold, from the stop's state
        plan = core.reference.plan_pose(p, 0.010, Q0)
        h.offer(ReadyPlan(req, plan, 0.010, stop))
    for k in range(5, 40):
        period(core, 0.001 * k)
        assert core.traj is stop
    h.finish()
    assert h.ready is None and h.pending is None and core.stats['dropped_plans'] == 1
    assert core.stats['holds'] == 1 and core.stats['poses'] == 0


def test_a_joint_goal_taken_at_once_drops_an_older_request():
    """Newest wins across kinds: a short joint goal (planned inline) after a target that
    waits for the planning thread replaces it; the target never swaps in."""
    from puma560_control.servo.trajectory import TrajectoryPoint

    core, _ = make_core(plan_inline_points=2)
    period(core, 0.0)
    p = target()
    assert core.accept_pose(p.position, p.orientation)
    pt = TrajectoryPoint(list(Q0 + 0.01), [], [], 0.5)
    assert core.accept_goal(NAMES, [pt])
    goal = core.traj
    assert core.handover.pending is None and core.stats['dropped_plans'] == 1
    assert not core.plan_next(0.0)
    for k in range(1, 30):
        period(core, 0.001 * k)
        assert core.traj is goal
