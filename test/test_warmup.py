"""
No period compiles: every node loads (on a cold cache: compiles) the numba code its periods
call when it is built, and the lockstep loop starts at t = 0 however long that took.

Why: numba compiles an entry point at its first call for a new signature, seconds on a cold
cache (a fresh clone's, or a new source tree's: puma560_dynamics/_jit.py). Inside a period
that made a wait run out (the arm's lockstep timeout for a command, the servo's state
timeout), and a cold lockstep run another run (the fingerprint's baseline: 5998 periods
instead of 6000).

How: numba has no public way to forget compiled code; ``Dispatcher._reset_overloads``
(numba 0.68) drops an entry point's overloads, so that the next call loads them again from
the on-disk cache (or compiles them), as in a fresh process. Each test drops those of every
entry point of the two packages, builds the nodes (or the core), takes the set of (entry
point, signature) loaded by then, runs periods, and asserts that the set did not grow.
Without the reset a test would pass on what an earlier test had compiled.
"""

import sys

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher
from std_msgs.msg import Float64MultiArray

from puma560_control.composition.harness import STANDARD_TARGET_DEG, LockstepLoop
from puma560_control.servo.servo_core import Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import PUMA560_LIMITS
from puma560_control.wire.contract import EFFORT_COMMANDS
from puma560_control.wire.terms_msg import terms_data
from puma560_dynamics import ExplicitModel, lumped_constants
from puma560_dynamics.identification import save_constants
from puma560_dynamics.parameters import CONSISTENT
from puma560_dynamics.rotations import quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

NAMES = [f'joint_{i}' for i in range(1, 7)]
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])  # far from the singularities
# identify's output, as bench_control_quality gives it to the servo (floats from a list)
IDENTIFIED_FRICTION = {'coulomb_friction': [5.2, 4.9, 2.4, 1.1, 0.9, 1.0],
                       'viscous_friction': [1.7, 2.1, 0.9, 0.3, 0.2, 0.3],
                       'stiction_velocity': 0.031}  # fmt: skip


def entry_points() -> list:
    """Every numba entry point (CPUDispatcher) of the imported modules of the two packages
    (listed anew each time: a module imported lazily brings its own)."""
    found = {}
    for name, module in list(sys.modules.items()):
        if name.partition('.')[0] in ('puma560_dynamics', 'puma560_control'):
            for value in list(vars(module).values()):
                if isinstance(value, CPUDispatcher):
                    found[id(value)] = value
    return list(found.values())


def forget_compiled() -> None:
    """Drop every entry point's compiled code (module docstring): a fresh process's state."""
    for d in entry_points():
        d._reset_overloads()


def loaded() -> set:
    """(entry point, signature) of everything compiled or loaded so far."""
    return {(f'{d.py_func.__module__}.{d.py_func.__qualname__}', str(sig))
            for d in entry_points() for sig in d.signatures}  # fmt: skip


@pytest.fixture(scope='module')
def constants_file(tmp_path_factory):
    """A constants file as identify writes one (save_constants), not Table A3 or 'measured'."""
    path = tmp_path_factory.mktemp('constants') / 'identified.yaml'
    save_constants(path, lumped_constants(CONSISTENT), {'source': 'test_warmup'})
    return str(path)


# The node configurations of the control quality map (bench/bench_control_quality.py), the
# MuJoCo plant and a Cartesian target: (arm, servo, dynamics) parameters.
CONFIGURATIONS = {
    'computed torque': ({}, {}, {}),
    'pd_gravity': ({}, {'mode': 'pd_gravity'}, {}),
    'pd, no dynamics node': ({}, {'mode': 'pd'}, False),
    'friction off, not compensated': ({'friction': False}, {'friction_compensation': False}, {}),
    'identified constants and friction': ({}, {'constants': 'FILE', **IDENTIFIED_FRICTION},
                                          {'constants': 'FILE'}),  # fmt: skip
    'terms in the servo every period': ({}, {'local_model': True}, False),
    'MuJoCo plant': ({'plant': 'mujoco'}, {}, {}),
    'MuJoCo plant, friction off': ({'plant': 'mujoco', 'friction': False},
                                   {'friction_compensation': False}, {}),  # fmt: skip
    'Cartesian target': ({'initial_position': Q0.tolist()}, {}, {}),
}


def _with_file(params, path):
    if not isinstance(params, dict):
        return params
    return {k: path if v == 'FILE' else v for k, v in params.items()}


@pytest.mark.closed_loop
@pytest.mark.parametrize('name', list(CONFIGURATIONS))
def test_no_period_compiles(name, constants_file):
    """Built with a configuration, the three nodes (arm, servo, dynamics) run their first
    periods, a goal or a target and 0.25 s of motion on what they loaded at start-up: no
    entry point gains a signature after the loop was built."""
    arm, servo, dynamics = (_with_file(p, constants_file) for p in CONFIGURATIONS[name])
    forget_compiled()
    with LockstepLoop(arm=arm, servo=servo, dynamics=dynamics) as loop:
        before = loaded()
        loop.run_until(0.05)
        if name == 'Cartesian target':
            T = ToolKinematics().fk(Q0)
            assert loop.send_pose(T[:3, 3] + [0.0, 0.0, -0.01], quat_from_matrix(T[:3, :3])) \
                == 'accepted'  # fmt: skip
        else:
            assert loop.send_goal([STANDARD_TARGET_DEG], [1.0], degrees=True) == 'accepted'
        loop.run_until(0.3)
        assert loop.servo.core.stats['periods'] >= 300
        assert loop.arm.timeouts == 0
        assert loaded() - before == set()


@pytest.mark.closed_loop
def test_the_dynamics_node_compiles_nothing_in_its_periods():
    """The dynamics node alone with the arm (the servo also reads joint states with the
    same compiled reader, and would load it for both): the client commands the arm, each
    decimated state is evaluated, and nothing is compiled after the nodes were built."""
    forget_compiled()
    with LockstepLoop(servo=False) as loop:
        before = loaded()
        msg = Float64MultiArray(data=[0.0] * 6)
        for k in range(1, 13):  # 12 periods: 3 decimated states at decimation 4
            loop.publish(EFFORT_COMMANDS, msg)
            loop.spin_until(lambda k=k: loop.arm.steps >= k, 10.0)
        loop.spin_until(lambda: loop.dynamics.published >= 4, 10.0)  # t = 0, 4, 8, 12 ms
        assert loaded() - before == set()


def test_the_core_compiles_nothing_for_terms_fallbacks_or_the_gravity_hold():
    """ROS-free: a ServoCore as built compiles nothing for a period on received terms, a
    period on stale terms (the local model), the non-finite fallback's gravity D/A, or the
    gravity hold of lost states (which the node's watchdog sends between periods)."""
    forget_compiled()
    clock, lines = [0.0], []
    core = ServoCore(ServoConfig(names=NAMES, limits=PUMA560_LIMITS, stale_terms_s=0.004),
                     Log(lines.append, lines.append, lines.append), clock=lambda: clock[0])
    before = loaded()
    model = ExplicitModel('full', 'table_a3')  # the core's own
    assert core.accept_state_values(Q0.copy(), np.zeros(6), 0)
    A, B, C, g = model.terms(Q0)
    assert core.accept_terms_data(terms_data(A, B, C, g, Q0, 0.0))  # as servo_node reads it
    assert core.step() is not None and core.stats['local_evaluations'] == 0
    assert core.accept_state_values(Q0.copy(), np.zeros(6), 10_000_000)  # 10 ms: stale
    assert core.step() is not None and core.stats['local_evaluations'] == 1
    core.period.gravity(model.g(Q0))  # what a non-finite period falls back to
    clock[0] = 10.0  # no state for 10 s of steady time: lost
    hold = core.watch()
    np.testing.assert_array_equal(hold, core.dac.quantize(model.g(Q0)).command)
    assert loaded() - before == set()


@pytest.mark.closed_loop
def test_the_loop_starts_at_t0_however_long_the_nodes_took_to_build():
    """The arm joins the executor only when the loop starts: with a lockstep timeout far
    shorter than the servo and the dynamics node take to build (~0.2 s warm; a minute on
    a cold cache), it has not advanced when the loop is built, and the servo's first
    period is t = 0."""
    with LockstepLoop(arm={'lockstep_timeout_s': 0.02}) as loop:
        assert loop.arm.steps == 0 and loop.arm.timeouts == 0
        loop.run_until(0.01)
        assert loop.record()['t'][0] == 0.0
