"""
The planning process (servo.plan_worker, servo_node's ``planning: process``), issue 17: a
target's path check runs in a child interpreter, and the caller gets the trajectory that
planning in place gives, to the bit, or the same refusal; from a reference the child
planned, the start state is computed there (the same start, the same refusal), and a
reference it no longer keeps falls back to the start computed here; a child that dies is
reported (PlanWorkerLost) and the servo plans in its own process from then on; the child
ends when closed, and when its parent's end of the socket goes away; it leaves the CPUs of
a parent pinned to a CPU of its own. No ROS.
"""

import errno
import math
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
from puma560_control.servo.idle_cgroup import GROUP, IdleGroup, prepare_idle_group
from puma560_control.servo.plan_handover import PlanHandover
from puma560_control.servo.plan_worker import (
    KEPT_PLANS,
    PlanWorker,
    PlanWorkerLost,
    cpu_list,
    leave_parent_cpus,
    machine_cpus,
)
from puma560_control.servo.reference import reference_start, target_start
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import PUMA560_LIMITS, reference_from_state
from puma560_dynamics.operational import SingularityThresholds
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


def make_core(**config):
    logs = []
    log = Log(*(lambda m, lv=lv: logs.append((lv, m)) for lv in ('info', 'warn', 'error')))
    core = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, local_model=True,
                                 planning='thread', **config), log)  # fmt: skip
    return core, logs


def plan_in_thread(core):
    """The request the core holds, planned by a planning thread: (the thread, the ready plan
    it offers), waited for up to 30 s."""
    th = threading.Thread(target=core.plan_next, args=(30.0,), daemon=True)
    th.start()
    deadline = time.monotonic() + 30.0
    while core.handover.ready is None:
        assert time.monotonic() < deadline, 'no plan within 30 s'
        time.sleep(0.001)
    return th, core.handover.ready


def run_target(core, t0: float):
    """A target handed over at t0, planned by a planning thread, swapped in; the plan."""
    for k in range(5):
        assert core.accept_state_values(Q0.copy(), np.zeros(6), round((t0 + 1e-3 * k) * 1e9))
        core.step()
    p = target((0.0, 0.0, -0.05), (0.0, 0.0, 0.0))
    assert core.accept_pose(p.position, p.orientation)
    th, ready = plan_in_thread(core)
    ns = math.ceil(ready.t_swap * 1e9) + 1  # at or after t_swap (a rounded one can be before)
    assert core.accept_state_values(Q0.copy(), np.zeros(6), ns)
    core.step()
    th.join(30.0)
    return ready


def test_the_core_plans_targets_in_its_process_and_falls_back_when_it_dies():
    core, logs = make_core()
    try:
        assert core.start_worker() and core.worker.alive()
        started = f'planning process started (pid {core.worker.pid}, on CPUs '  # where it runs
        assert any(lv == 'info' and m.startswith(started) for lv, m in logs), logs
        ready = run_target(core, 0.0)
        assert core.traj is ready.traj and core.worker.plans >= 2  # the warm-up and this
        os.kill(core.worker.pid, signal.SIGKILL)
        ready = run_target(core, 1.0)  # planned all the same, in the thread
        assert core.traj is ready.traj and core.worker is None
        assert any(lv == 'error' and 'planning thread from now on' in m for lv, m in logs)
    finally:
        core.close_worker()


def test_the_planning_thread_runs_its_python_in_the_loops_idle_time():
    """With a planning process, the planning thread's Python (the request sent, the answer
    decoded, a log line) waits for the end of a period (ServoCore.after_period): each
    target takes its windows from the periods when they run, and, when none run, waits no
    longer than the timeout for each (the plan still comes)."""
    core, _ = make_core()
    stop = threading.Event()

    def periods():  # the period's thread's ends, every millisecond
        while not stop.is_set():
            time.sleep(0.001)
            core.after_period()

    loop = threading.Thread(target=periods, daemon=True)
    try:
        assert core.start_worker()
        h = core.handover
        ready = run_target(core, 0.0)  # no periods end: every window times out
        assert core.traj is ready.traj
        assert h.windows == 0 and h.window_timeouts >= 2, (h.windows, h.window_timeouts)
        timeouts = h.window_timeouts
        loop.start()
        for k in range(3):
            ready = run_target(core, 1.0 + k)
            assert core.traj is ready.traj
        assert h.windows >= 6 and h.window_timeouts == timeouts, (h.windows,
                                                                  h.window_timeouts)
    finally:
        stop.set()
        if loop.is_alive():
            loop.join(5.0)
        core.close_worker()


def test_a_window_is_the_next_period_end():
    """await_window waits for a period that ends after it was asked for (a window opened
    before does not count), and close() ends the wait."""
    h = PlanHandover()
    h.after_period()  # none waits: nothing is kept for later
    t0 = time.perf_counter()
    assert not h.await_window(0.05)
    assert time.perf_counter() - t0 >= 0.05
    threading.Timer(0.02, h.after_period).start()
    t0 = time.perf_counter()
    assert h.await_window(5.0)
    assert 0.015 < time.perf_counter() - t0 < 4.0
    threading.Timer(0.02, h.close).start()
    assert not h.await_window(5.0)
    assert (h.windows, h.window_timeouts) == (1, 2)


# -- the start of a target computed in the planning process ------------------------------
def stream(n: int, q=Q0):
    """n targets 2 cm apart (a teleop stream) on a circle of 0.1 m in the y-z plane, the
    orientation swinging 0.1 rad about z with it."""
    T = KIN.fk(q)
    centre = T[:3, 3] + [-0.1, -0.1, -0.15]
    out = []
    for k in range(1, n + 1):
        a = 0.2 * k  # the chord 2 x 0.1 m x sin(0.1): 2 cm
        p = centre + 0.1 * np.array([0.0, math.cos(a), math.sin(a)])
        R = exp_so3([0.0, 0.0, 0.1 * math.sin(a)]) @ T[:3, :3]
        out.append(validate_pose(p, quat_from_matrix(R)))
    return out


def measured(ref, t):
    """A measured q near the reference's joint image at t (the IK's seed)."""
    return reference_start(KIN, ref, t, Q0)[1] + 1e-4


def test_a_chain_planned_from_the_process_copies_is_the_chain_planned_here(worker):
    """Each target of a stream planned from the previous one mid-motion, its start computed
    in the process on its copy: the trajectories are those of the chain planned in place,
    to the bit (start, samples before, during and after, path), and every start after the
    first was computed there."""
    planner = CartesianPlanner(KIN)
    targets = stream(8)
    here = planner.plan(targets[0], 1.0, rest(), Q0)
    there = worker.plan(planner, targets[0], 1.0, rest(), Q0)
    assert there.origin is not None and same_trajectory(there, here)
    before, speed = worker.plans_from, []
    for k, tgt in enumerate(targets[1:], start=1):
        t = 1.0 + 0.05 * k  # the previous motion under way (0.4 m/s asked of 0.3)
        q = measured(here, t)
        speed.append(float(np.linalg.norm(here.sample(t).velocity[:3])))
        here = planner.plan(tgt, t, *target_start(KIN, here, t, q))
        there = worker.plan_from(planner, tgt, t, q, there)
        assert there is not None and same_trajectory(there, here), k
    assert worker.plans_from - before == len(targets) - 1
    assert speed[-1] > 0.1  # [m/s]: replaced mid-motion, not at rest


def test_a_reference_the_process_does_not_keep_is_not_asked_for_or_answered_unknown(worker):
    """Evicted (KEPT_PLANS newer plans), of another process, planned in place, a joint
    reference, or of an older planner: None, and the caller computes the start."""
    planner = CartesianPlanner(KIN)
    tgt = stream(2)[1]
    ref = worker.plan(planner, stream(1)[0], 1.0, rest(), Q0)
    for dz in np.linspace(-0.02, -0.06, KEPT_PLANS):
        worker.plan(planner, target((0.0, 0.0, dz), (0.0, 0.0, 0.0)), 1.0, rest(), Q0)
    unknown = worker.unknown
    assert worker.plan_from(planner, tgt, 1.05, Q0, ref) is None
    assert worker.unknown == unknown + 1  # asked, and the child no longer had it
    kept = worker.plan(planner, stream(1)[0], 1.0, rest(), Q0)
    other = PlanWorker()
    try:
        foreign = other.plan(planner, stream(1)[0], 1.0, rest(), Q0)
    finally:
        other.close()
    joint = reference_from_state(Q0, np.zeros(6), 1.0, PUMA560_LIMITS)
    for ref in (foreign, planner.plan(stream(1)[0], 1.0, rest(), Q0), joint):
        assert worker.plan_from(planner, tgt, 1.05, Q0, ref) is None
    newer = CartesianPlanner(KIN)  # a parameter change: the copies go with the old planner
    assert worker.plan_from(newer, tgt, 1.05, Q0, kept) is None
    again = worker.plan(newer, stream(1)[0], 1.0, rest(), Q0)
    for p in (newer, planner):
        assert worker.plan_from(p, tgt, 1.05, Q0, kept) is None
    assert worker.unknown == unknown + 1  # none of these was asked for
    assert worker.plan_from(newer, tgt, 1.05, Q0, again) is not None  # kept again


def test_a_start_the_reference_has_no_state_at_is_refused_with_the_same_reason(worker):
    """A path checked at its ends only (check_dt 10 s, no singularity thresholds) crosses
    the cylinder about the joint-1 axis the wrist centre cannot enter: mid-path the
    reference has no joint state, and a target from there is refused 'start' by the
    process with the text the servo gives when it computes the start itself."""
    loose = CartesianPlanner(KIN, thresholds=SingularityThresholds(0.0, 0.0, 0.0),
                             check_dt=10.0)  # fmt: skip
    qa, qb = np.deg2rad([-60.0, 60.0, 160.0, 0.0, 45.0, 0.0]), np.deg2rad([60.0, 60, 160, 0, 45, 0])
    Tb = KIN.fk(qb)
    across = validate_pose(Tb[:3, 3], quat_from_matrix(Tb[:3, :3]))
    here = loose.plan(across, 0.0, rest(qa), qa)
    there = worker.plan(loose, across, 0.0, rest(qa), qa)
    tgt = validate_pose(Tb[:3, 3] + [0.0, 0.0, 0.02], quat_from_matrix(Tb[:3, :3]))
    t = 0.5 * here.duration
    with pytest.raises(PoseRejected) as in_place:
        target_start(KIN, here, t, qa)
    unknown, plans = worker.unknown, worker.plans
    with pytest.raises(PoseRejected) as in_process:
        worker.plan_from(loose, tgt, t, qa, there)
    assert in_process.value.reason == in_place.value.reason == 'start'
    assert str(in_process.value) == str(in_place.value)
    assert 'no Cartesian state here (unreachable: ' in str(in_place.value)
    assert (worker.unknown, worker.plans) == (unknown, plans)  # answered there: refused


def run_chain(core, targets, evict_at: int | None = None):
    """Targets handed over 50 ms of state time apart, each planned by a planning thread at
    t_swap = stamp + the lead (0.5 s: longer than any plan takes, so the same for two
    cores) and swapped in there; the measured q near the reference's joint image. Before
    target ``evict_at`` the process's copies are pushed out by KEPT_PLANS other plans."""
    got, t = [], 0.0
    for k, tgt in enumerate(targets):
        q = measured(core.traj, t) if core.traj is not None else Q0
        assert core.accept_state_values(q, np.zeros(6), round(t * 1e9))
        core.step()
        if k == evict_at:
            for dz in np.linspace(-0.02, -0.06, KEPT_PLANS):
                core.worker.plan(core.planner, target((0.0, 0.0, dz), (0.0, 0.0, 0.0)), 1.0,
                                 rest(), Q0)  # fmt: skip
        assert core.accept_pose(tgt.position, tgt.orientation)
        th, ready = plan_in_thread(core)
        ns = math.ceil(ready.t_swap * 1e9) + 1  # a stamp at or after t_swap, in ns
        t = ns * 1e-9
        assert core.accept_state_values(measured(core.traj, t), np.zeros(6), ns)
        core.step()
        th.join(30.0)
        assert core.traj is ready.traj
        got.append(core.traj)
        t += 0.05
    return got


def test_the_core_plans_a_stream_through_the_process_as_in_its_thread():
    """The servo core with a planning process: each target after the first (from the
    restart's joint reference) gets its start computed in the process, one after an
    eviction falls back to the start computed here, and the trajectories are those of the
    core planning in its thread, to the bit."""
    targets = stream(6)
    cores = []
    try:
        for with_process in (True, False):
            core, _ = make_core(plan_lead_s=0.5)
            cores.append(core)
            if with_process:
                assert core.start_worker()
        w = cores[0].worker
        through = run_chain(cores[0], targets, evict_at=3)
        assert (w.plans_from, w.unknown) == (len(targets) - 2, 1)
        assert cores[1].worker is None
        for a, b in zip(through, run_chain(cores[1], targets), strict=True):
            assert same_trajectory(a, b)
    finally:
        for core in cores:
            core.close_worker()


# -- the planning process's CPUs -----------------------------------------------------------
def test_cpu_lists_and_the_decision_to_move():
    assert cpu_list('0-1,4\n') == {0, 1, 4} and cpu_list('3') == {3}
    for bad in ('', '1-0', 'a'):
        with pytest.raises(ValueError):
            cpu_list(bad)
    assert machine_cpus() >= os.sched_getaffinity(0)
    calls = []

    def put(pid, cpus):
        calls.append(set(cpus))

    assert leave_parent_cpus({0, 1}, lambda pid: {0, 1}, put) == 'on CPUs [0, 1], as its parent'
    assert calls == []  # not pinned: left alone
    where = {'now': {3}}
    moved = leave_parent_cpus({0, 1, 2, 3}, lambda pid: where['now'],
                              lambda pid, cpus: where.update(now=set(cpus)))  # fmt: skip
    assert where['now'] == {0, 1, 2}
    assert moved == 'on CPUs [0, 1, 2], moved off the CPUs [3] it inherited'
    for exc in (PermissionError(errno.EPERM, 'not permitted'),
                OSError(errno.EINVAL, 'Invalid argument')):  # fmt: skip

        def refuse(pid, cpus, exc=exc):
            raise exc

        said = leave_parent_cpus({0, 1}, lambda pid: {1}, refuse)
        assert said.startswith('on CPUs [1], as its parent: not moved to [0] (')
        assert type(exc).__name__ in said
    with pytest.raises(OSError):  # anything else is not a refusal to hide

        def broken(pid, cpus):
            raise OSError(errno.EIO, 'I/O error')

        leave_parent_cpus({0, 1}, lambda pid: {1}, broken)


def test_a_refused_idle_policy_falls_back_to_the_nicest_niceness():
    """Where SCHED_IDLE is refused the child still steps aside (in a child process here:
    niceness cannot be raised back)."""
    code = ('import errno, os\n'
            'from puma560_control.servo.plan_worker import run_in_background\n'
            'def refuse():\n'
            '    raise PermissionError(errno.EPERM, "not here")\n'
            'print(run_in_background(refuse)); print(os.nice(0))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.splitlines()  # fmt: skip
    assert out == ['at nice 19 (SCHED_IDLE refused: PermissionError: [Errno 1] not here)',
                   '19']


def _in_idle_group(pid: int) -> bool:
    with open(f'/proc/{pid}/cgroup') as fh:
        return any(line.endswith('/' + GROUP) for line in fh.read().splitlines())


def test_the_process_leaves_the_cpu_its_parent_is_pinned_to():
    """A parent pinned to one CPU (as make demo pins the servo's process): the child runs
    on the others, and says so; an unpinned parent's child stays where it is."""
    cpus = machine_cpus()
    if len(cpus) < 2:
        pytest.skip(f'a single CPU ({sorted(cpus)}): no other CPU to move the process to')
    mine = os.sched_getaffinity(0)
    loop_cpu = max(mine)
    workers = []
    try:
        os.sched_setaffinity(0, {loop_cpu})
        workers.append(PlanWorker())  # inherits {loop_cpu}
        os.sched_setaffinity(0, cpus)
        workers.append(PlanWorker())  # inherits all
        for w in workers:
            w.plan(CartesianPlanner(KIN), target(), 0.0, rest(), Q0)  # reads where it runs
        pinned, free = workers
        assert os.sched_getaffinity(pinned.pid) == cpus - {loop_cpu}
        assert pinned.where == (f'on CPUs {sorted(cpus - {loop_cpu})}, moved off the CPUs '
                                f'[{loop_cpu}] it inherited, at the normal priority (no loop '
                                'on its CPUs)')  # fmt: skip
        assert os.sched_getaffinity(free.pid) == cpus
        group = prepare_idle_group()  # what the child found: the same system, the same answer
        if isinstance(group, IdleGroup):
            assert free.where == (f"on CPUs {sorted(cpus)}, as its parent, at SCHED_IDLE in the "
                                  f"idle cpu cgroup {group} from its first plan on (it shares "
                                  "the loop's CPUs: the loop preempts it)")  # fmt: skip
        else:
            assert free.where == (f"on CPUs {sorted(cpus)}, as its parent, at SCHED_IDLE from "
                                  "its first plan on (it shares the loop's CPUs: the loop "
                                  f"preempts it; no idle cpu cgroup: {group})")  # fmt: skip
        # sharing the loop's CPUs it steps aside once its first plan is answered (the
        # policy is set right after that answer is sent); off them it keeps the normal one
        deadline = time.monotonic() + 10.0
        while os.sched_getscheduler(free.pid) != os.SCHED_IDLE and time.monotonic() < deadline:
            time.sleep(0.01)
        assert os.sched_getscheduler(free.pid) == os.SCHED_IDLE
        assert os.sched_getscheduler(pinned.pid) == os.SCHED_OTHER
        # ... and into the idle cgroup where there is one (moved right after the policy);
        # the pinned one stays in its parent's
        while (isinstance(group, IdleGroup) and not _in_idle_group(free.pid)
               and time.monotonic() < deadline):  # fmt: skip
            time.sleep(0.01)
        in_group = {w: _in_idle_group(w.pid) for w in workers}
        assert in_group == {free: isinstance(group, IdleGroup), pinned: False}
        # the policy is a thread's: the child has no other thread that would keep the normal
        # one (numpy's and scipy's OpenBLAS start a worker per further CPU unless told not to)
        for w in workers:
            threads = os.listdir(f'/proc/{w.pid}/task')
            assert threads == [str(w.pid)], f'the planning process runs {len(threads)} threads'
    finally:
        os.sched_setaffinity(0, mine)
        for w in workers:
            w.close()
