"""
The planning process (servo.plan_worker, servo_node's ``planning: process``), issue 17: a
target's path check runs in a child interpreter, and the caller gets the trajectory that
planning in place gives, to the bit, or the same refusal; a child that dies is reported
(PlanWorkerLost) and the servo plans in its own process from then on; the child ends when
closed, and when its parent's end of the socket goes away. No ROS.
"""

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from puma560_control.servo.cartesian_trajectory import (
    CARTESIAN_LIMITS,
    CartesianPlanner,
    PathPlan,
    PoseRejected,
    joint_to_cartesian,
    validate_pose,
)
from puma560_control.servo.plan_worker import PlanWorker, PlanWorkerLost
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import PUMA560_LIMITS
from puma560_dynamics.rotations import exp_so3, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

KIN = ToolKinematics()
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
NAMES = [f'joint_{i}' for i in range(1, 7)]
FIELDS = ('position', 'orientation', 'velocity', 'acceleration')


def rest(q=Q0):
    return joint_to_cartesian(KIN, q, np.zeros(6), np.zeros(6))


def target(dp=(0.0, 0.32, -0.24), rot=(0.0, 0.0, 0.5), q=Q0):
    T = KIN.fk(q)
    return validate_pose(T[:3, 3] + dp, quat_from_matrix(exp_so3(rot) @ T[:3, :3]))


def same_trajectory(a, b) -> bool:
    if (a.start_time, a.end_time, a.slowdown, a.branch) != (b.start_time, b.end_time,
                                                            b.slowdown, b.branch):
        return False
    t = np.linspace(a.start_time - 0.1, a.end_time + 0.1, 301)
    sa, sb = a.sample_many(t), b.sample_many(t)
    return all(np.array_equal(getattr(sa, f), getattr(sb, f)) for f in FIELDS) and all(
        np.array_equal(getattr(a, f), getattr(b, f)) for f in ('path_t', 'path_q',
                                                               'min_measures'))


@pytest.fixture(scope='module')
def worker():
    w = PlanWorker()
    try:
        yield w
    finally:
        w.close()


def test_rebuild_of_plan_path_is_plan():
    """In one process: the PathPlan's rebuild is the planned trajectory, to the bit,
    slowed-down plans included."""
    slow = CartesianPlanner(KIN, CARTESIAN_LIMITS.scaled(0.2))  # rates beyond the joints'
    for planner in (CartesianPlanner(KIN), slow):
        for dp in ((0.0, 0.32, -0.24), (0.05, 0.1, -0.1)):
            tgt = target(dp)
            traj = planner.plan(tgt, 0.5, rest(), Q0)
            path = planner.plan_path(tgt, 0.5, rest(), Q0)
            assert isinstance(path, PathPlan) and path.slowdown == traj.slowdown
            assert same_trajectory(planner.rebuild(tgt, 0.5, rest(), path), traj)
    assert slow.plan(target(), 0.5, rest(), Q0).slowdown > 1.0
    with pytest.raises(ValueError, match='PathPlan'):
        slow.rebuild(target(), 0.5, rest(), None)


def test_the_process_plans_what_planning_in_place_plans(worker):
    """The same trajectory to the bit; a refusal with the same reason and message; a new
    planner (a parameter change) is sent and used."""
    planner = CartesianPlanner(KIN)
    for dp in ((0.0, 0.32, -0.24), (0.0, -0.1, -0.1), (-0.05, 0.05, -0.1)):
        tgt = target(dp)
        assert same_trajectory(worker.plan(planner, tgt, 1.0, rest(), Q0),
                               planner.plan(tgt, 1.0, rest(), Q0))  # fmt: skip
    far = target((3.0, 0.0, 0.0))
    with pytest.raises(PoseRejected) as here:
        planner.plan(far, 1.0, rest(), Q0)
    with pytest.raises(PoseRejected) as there:
        worker.plan(planner, far, 1.0, rest(), Q0)
    assert (there.value.reason, str(there.value)) == (here.value.reason, str(here.value))
    slow = CartesianPlanner(KIN, CARTESIAN_LIMITS.scaled(0.2))
    got = worker.plan(slow, target(), 1.0, rest(), Q0)
    assert got.slowdown > 1.0 and same_trajectory(got, slow.plan(target(), 1.0, rest(), Q0))
    with pytest.raises(ValueError, match='start configuration'):  # bad arguments: ValueError
        worker.plan(slow, target(), 1.0, rest(), Q0 + 0.1)
    assert worker.alive() and worker.plans >= 4


def test_a_lost_process_is_reported_and_closing_ends_it():
    w = PlanWorker()
    try:
        planner = CartesianPlanner(KIN)
        w.plan(planner, target(), 0.0, rest(), Q0)
        os.kill(w.pid, signal.SIGKILL)
        with pytest.raises(PlanWorkerLost, match='is gone'):
            w.plan(planner, target(), 0.0, rest(), Q0)
    finally:
        w.close()
    assert not w.alive()
    with pytest.raises(PlanWorkerLost, match='closed'):
        w.plan(planner, target(), 0.0, rest(), Q0)
    w2 = PlanWorker()
    pid = w2.pid
    w2.close()
    w2.close()  # idempotent
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_the_child_ends_when_its_parent_dies(tmp_path):
    """A parent killed (no close) leaves no planning process behind."""
    code = ('import sys, time\n'
            'from puma560_control.servo.plan_worker import PlanWorker\n'
            'w = PlanWorker()\n'
            'print(w.pid, flush=True)\n'
            'time.sleep(60)\n')  # fmt: skip
    parent = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                              start_new_session=True)  # fmt: skip
    try:
        child = int(parent.stdout.readline())
        parent.kill()
        parent.wait(10)
        deadline = time.monotonic() + 30.0
        while _running(child):
            assert time.monotonic() < deadline, 'the planning process outlived its parent'
            time.sleep(0.05)
    finally:
        if parent.poll() is None:
            os.killpg(parent.pid, signal.SIGKILL)
            parent.wait()


def _running(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split(')')[-1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def test_started_by_hand_it_says_how_it_is_used():
    r = subprocess.run([sys.executable, '-m', 'puma560_control.servo.plan_worker'],
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 2 and 'started by PlanWorker' in r.stderr


def make_core():
    logs = []
    log = Log(*(lambda m, lv=lv: logs.append((lv, m)) for lv in ('info', 'warn', 'error')))
    core = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, local_model=True,
                                 planning='thread'), log)  # fmt: skip
    return core, logs


def run_target(core, t0: float):
    """A target handed over at t0, planned by a planning thread, swapped in; the plan."""
    for k in range(5):
        assert core.accept_state_values(Q0.copy(), np.zeros(6), round((t0 + 1e-3 * k) * 1e9))
        core.step()
    p = target((0.0, 0.0, -0.05), (0.0, 0.0, 0.0))
    assert core.accept_pose(p.position, p.orientation)
    th = threading.Thread(target=core.plan_next, args=(30.0,), daemon=True)
    th.start()
    deadline = time.monotonic() + 30.0
    while core.handover.ready is None:
        assert time.monotonic() < deadline, 'no plan within 30 s'
        time.sleep(0.001)
    ready = core.handover.ready
    assert core.accept_state_values(Q0.copy(), np.zeros(6), round(ready.t_swap * 1e9))
    core.step()
    th.join(30.0)
    return ready


def test_the_core_plans_targets_in_its_process_and_falls_back_when_it_dies():
    core, logs = make_core()
    try:
        assert core.start_worker() and core.worker.alive()
        assert any('planning process started' in m for _, m in logs)
        ready = run_target(core, 0.0)
        assert core.traj is ready.traj and core.worker.plans >= 2  # the warm-up and this
        os.kill(core.worker.pid, signal.SIGKILL)
        ready = run_target(core, 1.0)  # planned all the same, in the thread
        assert core.traj is ready.traj and core.worker is None
        assert any(lv == 'error' and 'planning thread from now on' in m for lv, m in logs)
    finally:
        core.close_worker()
