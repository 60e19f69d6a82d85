"""
The ROS-free MuJoCo plant (puma560_control.sim.mujoco_plant) against the explicit plant
(sim.plant.Plant) on the same parameters: the same held torque from the same state gives the
same trajectory; free fall keeps its energy; brakes, payload, perturbation and joint limits.

Tolerances, from the integrators: both plants take RK4 steps of the same size on the same
ODE (MuJoCo's RK4; friction added at each stage through mjcb_passive, as the explicit
plant's RK4 does), and MuJoCo's mass matrix and bias forces equal the explicit model's to
~1e-15 relative (test_engines.py). What separates the trajectories is rounding, ~1e-16 rad
per step, grown by the dynamics: over 500 steps we allow 1e-11 rad and 1e-9 rad/s
(measured: 1.1e-16 rad, 2.2e-16 rad/s). Held friction (friction_per_stage=False) is first
order in the MuJoCo step: the error must halve when the substeps double.
"""

import mujoco
import numpy as np
import pytest

from puma560_control.sim.mujoco_plant import MujocoPlant, load_mjcf
from puma560_control.sim.plant import Plant, PlantConfig, plant_parameters
from puma560_dynamics import CONSISTENT, MEASURED, ExplicitModel, lumped_constants
from puma560_dynamics.mjcf import mjcf_xml
from puma560_dynamics.parameters import (
    BREAKAWAY_TORQUE,
    POSITION_MAX_DEG,
    POSITION_MIN_DEG,
    make_consistent,
)

DT = 1e-3
Q0 = np.array([0.3, -0.8, 0.9, 0.2, 0.5, -0.3])
QD0 = np.array([0.2, -0.3, 0.4, 0.5, -0.6, 0.7])


def torques(n, seed=0):
    """Piecewise-constant torques about the gravity load: g(q0) + a random hold every 50 ms."""
    rng = np.random.default_rng(seed)
    g = ExplicitModel('full', 'consistent').g(Q0)
    held = rng.uniform(-1.0, 1.0, (n // 50 + 1, 6)) * np.array([10, 10, 5, 1, 1, 1])
    return g + np.repeat(held, 50, axis=0)[:n]


def trajectory(plant, tau):
    out = []
    for t in tau:
        plant.step(t, DT)
        out.append(np.concatenate([plant.q, plant.qd]))
    return np.array(out)


@pytest.mark.parametrize(('friction', 'native'), [(True, True), (True, False), (False, True)])
def test_same_held_torque_same_trajectory(friction, native):
    config = PlantConfig(params=CONSISTENT, friction=friction)
    mj = MujocoPlant(config, q0=Q0, qd0=QD0, contacts=False, native_friction=native)
    assert mj.native_friction is native
    assert mj.params == CONSISTENT
    ex = Plant(config, q0=Q0, qd0=QD0)
    tau = torques(500)
    a, b = trajectory(mj, tau), trajectory(ex, tau)
    np.testing.assert_allclose(a[:, :6], b[:, :6], rtol=0, atol=1e-11)
    np.testing.assert_allclose(a[:, 6:], b[:, 6:], rtol=0, atol=1e-9)
    assert np.abs(a[-1, :6] - Q0).max() > 0.05  # it did move
    np.testing.assert_array_equal(mj.applied, ex.applied)
    assert mj.time == pytest.approx(ex.time)


def test_the_native_friction_callback_is_the_law():
    """The compiled mjcb_passive (sim.mujoco_friction) subtracts friction_torque(qvel) from
    qfrc_passive, whatever MuJoCo had there (here MuJoCo's joint damping, set for the test),
    with the coefficients given to install; it is available with the pinned MuJoCo."""
    from puma560_control.sim import mujoco_friction
    from puma560_dynamics.friction import friction_torque

    assert mujoco_friction.native_passive() is not None, mujoco_friction.UNAVAILABLE
    m = load_mjcf(mjcf_xml(CONSISTENT))
    m.dof_damping[:] = [0.5, 0.4, 0.3, 0.2, 0.1, 0.05]
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(20):
        d.qpos[:], d.qvel[:] = rng.uniform(-1, 1, 6), rng.uniform(-0.1, 0.1, 6)
        coulomb, viscous = rng.uniform(0, 10, 6), rng.uniform(0, 3, 6)
        v_s = rng.uniform(0.01, 0.1)
        mujoco.mj_forward(m, d)
        before = d.qfrc_passive.copy()
        np.testing.assert_allclose(before, -m.dof_damping * d.qvel, rtol=1e-15, atol=0)
        other = mujoco.MjData(m)  # another mjData of the same model, same state
        other.qpos[:], other.qvel[:] = d.qpos, d.qvel
        assert mujoco_friction.install(d._address, coulomb, viscous, v_s)
        try:
            mujoco.mj_forward(m, d)
            mujoco.mj_forward(m, other)
        finally:
            mujoco_friction.release()
        np.testing.assert_allclose(d.qfrc_passive,
                                   before - friction_torque(d.qvel, coulomb, viscous, v_s),
                                   rtol=1e-14, atol=1e-14)  # fmt: skip
        np.testing.assert_array_equal(other.qfrc_passive, before)  # only the registered one
        mujoco.mj_forward(m, d)  # released: the callback, still set, does nothing
        np.testing.assert_array_equal(d.qfrc_passive, before)


def test_two_plants_stepped_in_turn_keep_their_own_friction():
    """The native callback's coefficients are global, as MuJoCo's callback is: each step sets
    its own plant's. Two MuJoCo plants of different friction, stepped in turn, each follow
    their explicit twin."""
    high = dict(coulomb=3.0 * BREAKAWAY_TORQUE, viscous=np.full(6, 2.5))
    pairs = [(MujocoPlant(PlantConfig(params=CONSISTENT, **kw), q0=Q0, qd0=QD0, contacts=False),
              Plant(PlantConfig(params=CONSISTENT, **kw), q0=Q0, qd0=QD0))
             for kw in ({}, high)]  # fmt: skip
    for t in torques(200):
        for mj, ex in pairs:
            mj.step(t, DT)
            ex.step(t, DT)
    for mj, ex in pairs:
        np.testing.assert_allclose(mj.q, ex.q, rtol=0, atol=1e-11)
    assert np.abs(pairs[0][0].q - pairs[1][0].q).max() > 1e-3  # the frictions differ


def test_held_friction_is_first_order_in_the_step():
    tau = torques(300)
    ref = trajectory(Plant(PlantConfig(params=CONSISTENT, substeps=8), q0=Q0, qd0=QD0), tau)
    errs = []
    for substeps in (1, 2, 4):
        mj = MujocoPlant(PlantConfig(params=CONSISTENT, substeps=substeps), q0=Q0, qd0=QD0,
                         contacts=False, friction_per_stage=False)  # fmt: skip
        errs.append(np.abs(trajectory(mj, tau)[:, :6] - ref[:, :6]).max())
    assert errs[0] > 1e-7  # held friction is visibly different ...
    for e1, e2 in zip(errs, errs[1:], strict=False):
        assert 1.6 < e1 / e2 < 2.4  # ... and first order: halves with the step


def test_free_fall_keeps_its_energy():
    """No friction, no torque, no contact: RK4 at 1 ms drifts O(h^4); over 0.4 s of fall
    from rest the energy (kinetic 16.7 J by the end) stays within 1e-8 J (measured 7e-12).
    Joint limits are not reached (asserted), so no constraint force acts."""
    config = PlantConfig(params=CONSISTENT, friction=False)
    q0 = np.array([0.0, -0.3, 0.4, 0.2, 0.6, 0.0])
    mj = MujocoPlant(config, q0=q0, contacts=False)
    e0 = mj.energy()
    lo, hi = np.deg2rad(POSITION_MIN_DEG), np.deg2rad(POSITION_MAX_DEG)
    for _ in range(400):
        mj.step(np.zeros(6), DT)
        assert np.all((mj.q > lo) & (mj.q < hi))
    kinetic = 0.5 * mj.qd @ ExplicitModel('full', 'consistent').A(mj.q) @ mj.qd
    assert kinetic > 1.0  # it fell
    assert abs(mj.energy() - e0) < 1e-8


def test_brakes_hold_the_arm():
    mj = MujocoPlant(PlantConfig(params=CONSISTENT), q0=Q0, qd0=QD0)
    mj.hold(0.1)
    np.testing.assert_array_equal(mj.q, Q0)
    np.testing.assert_array_equal(mj.qd, np.zeros(6))
    np.testing.assert_array_equal(mj.applied, np.zeros(6))
    assert mj.time == pytest.approx(0.1)
    mj.step(np.zeros(6), DT)  # released without torque: gravity moves it
    assert np.abs(mj.qd).max() > 1e-3


def test_payload_at_run_time_keeps_the_state_and_is_the_models():
    mj = MujocoPlant(PlantConfig(params=CONSISTENT), q0=Q0, qd0=QD0, contacts=False)
    mj.step(np.zeros(6), DT)
    q, qd, t = mj.q, mj.qd, mj.time
    mj.set_payload(2.0, 0.05)
    np.testing.assert_array_equal(mj.q, q)
    np.testing.assert_array_equal(mj.qd, qd)
    assert mj.time == t and mj.payload == (2.0, 0.05, 0.0, 0.0)
    M = np.zeros((6, 6))
    mujoco.mj_forward(mj.mj_model, mj.mj_data)
    mujoco.mj_fullM(mj.mj_model, mj.mj_data, M)
    A = ExplicitModel('full', lumped_constants(CONSISTENT.with_payload(2.0, r_z=0.05))).A(q)
    np.testing.assert_allclose(M, A, rtol=0, atol=1e-12)  # [kg m^2], rounding
    model = mj.mj_model
    with pytest.raises(ValueError, match='payload'):
        mj.set_payload(1.0, 0.05, 1e-4, 1e-3)  # I_zz > 2 I_xx: no such body
    with pytest.raises(ValueError, match='payload'):
        mj.set_payload(-1.0)
    assert mj.mj_model is model and mj.payload == (2.0, 0.05, 0.0, 0.0)  # kept
    mj.set_payload(0.0)
    assert mj.payload is None and mj.mj_model.nbody == 7


@pytest.mark.parametrize('seed', [0, 1, 2, 3, 11])
def test_perturbed_plants_compile_consistent(seed):
    """arm_sim's perturbed plant parameters (measured base) are made consistent and load."""
    config = PlantConfig(params=plant_parameters(seed, 1.0, 2.0, 0.05))
    mj = MujocoPlant(config, q0=Q0)
    assert mj.params == make_consistent(config.params)
    np.testing.assert_array_equal(mj.mj_model.body_mass[1:], mj.params.masses())
    ex = Plant(PlantConfig(params=mj.params, friction=False), q0=Q0)
    mj2 = MujocoPlant(PlantConfig(params=mj.params, friction=False), q0=Q0, contacts=False)
    tau = torques(100)
    np.testing.assert_allclose(trajectory(mj2, tau)[:, :6], trajectory(ex, tau)[:, :6],
                               rtol=0, atol=1e-11)  # fmt: skip


def test_joint_limits_stop_the_arm():
    """A constant torque drives joint 5 into its +100 deg stop; MuJoCo's limit holds it
    there (soft constraint: 0.4 mrad of penetration measured), where the explicit plant has
    none."""
    config = PlantConfig(params=CONSISTENT, friction=False)
    q0 = np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, 1.5, 0.0])
    mj = MujocoPlant(config, q0=q0, contacts=False)
    g = ExplicitModel('full', 'consistent')
    hi = np.deg2rad(POSITION_MAX_DEG[4])
    for _ in range(1000):
        tau = g.g(mj.q)
        tau[4] += 2.0
        mj.step(tau, DT)
    assert hi - 0.01 < mj.q[4] < hi + 0.02
    assert abs(mj.qd[4]) < 0.05


def test_bad_input():
    with pytest.raises(ValueError, match='integrator'):
        MujocoPlant(PlantConfig(params=CONSISTENT), integrator='RK45')
    mj = MujocoPlant(PlantConfig(params=CONSISTENT))
    with pytest.raises(ValueError, match='dt'):
        mj.step(np.zeros(6), 0.0)
    with pytest.raises(ValueError, match='tau_cmd'):
        mj.step(np.zeros(5), DT)
    # The global callback never leaks: none, or the native one, which acts on no data now.
    from puma560_control.sim import mujoco_friction
    assert mujoco.get_mjcb_passive() in (None, mujoco_friction.native_passive())
    assert mujoco_friction._DATA[0] == 0
    with pytest.raises(ValueError, match='MuJoCo refuses the printed arm: .*inertia'):
        load_mjcf(mjcf_xml(MEASURED), 'the printed arm')


def test_the_direct_mj_step_is_the_bindings_step():
    """sim.mujoco_direct calls mj_step in the bindings' own libmujoco (checked by a callback
    seen through both) holding the GIL: available with the pinned MuJoCo, and bit for bit
    the bindings' step (contacts, limits and the native friction included)."""
    from puma560_control.sim import mujoco_direct

    mj = MujocoPlant(PlantConfig(params=CONSISTENT), q0=Q0, qd0=QD0)
    assert mujoco_direct.direct_step(mj.mj_model, mj.mj_data) is not None, \
        mujoco_direct.UNAVAILABLE  # fmt: skip
    twin = MujocoPlant(PlantConfig(params=CONSISTENT), q0=Q0, qd0=QD0)
    twin._mj_step = lambda: mujoco.mj_step(twin.mj_model, twin.mj_data)  # the bindings'
    twin._fused = None  # step by step in Python (not plant_kernels.mujoco_period)
    limits = 0
    for t in torques(400) * 30.0:  # saturated torques, hard enough to reach a joint limit
        mj.step(t, DT)
        twin.step(t, DT)
        limits = max(limits, mj.mj_data.nefc)
        np.testing.assert_array_equal(mj.q, twin.q)
        np.testing.assert_array_equal(mj.qd, twin.qd)
    assert limits > 0  # a constraint (the limit) was active on the way


@pytest.mark.parametrize(('friction', 'substeps'), [(True, 1), (True, 3), (False, 2)])
def test_the_compiled_period_is_the_step_by_step_period(friction, substeps):
    """plant_kernels.mujoco_period (the whole period in one compiled call: saturation, the
    held command, the friction callback's data, the mj_step calls, the divergence check) is
    available with the pinned MuJoCo and gives the Python sequence's state, applied torque
    and time to the bit, contacts and limits included; also after a payload recompiles the
    model and after another plant has set MuJoCo's global passive callback to its own."""
    config = PlantConfig(params=CONSISTENT, friction=friction, substeps=substeps)
    mj = MujocoPlant(config, q0=Q0, qd0=QD0)
    assert mj._fused is not None
    twin = MujocoPlant(PlantConfig(params=CONSISTENT, friction=friction, substeps=substeps),
                       q0=Q0, qd0=QD0)
    twin._fused = None
    other = MujocoPlant(PlantConfig(params=CONSISTENT), q0=Q0, native_friction=False)
    from puma560_control.sim import mujoco_friction
    for k, t in enumerate(torques(300) * 30.0):
        if k == 100:
            mj.set_payload(1.5, 0.05, 0.002, 0.001)
            twin.set_payload(1.5, 0.05, 0.002, 0.001)
            twin._fused = None
        if k == 200:
            other.step(np.zeros(6), DT)  # its Python callback, set and removed
            mujoco.set_mjcb_passive(other._passive)  # and one left set by someone
        mj.step(t, DT)
        if k == 200 and friction:  # the compiled period put the native callback back
            assert mujoco.get_mjcb_passive() is mujoco_friction.native_passive()
        twin.step(t, DT)
        np.testing.assert_array_equal(mj.q, twin.q)
        np.testing.assert_array_equal(mj.qd, twin.qd)
        np.testing.assert_array_equal(mj.applied, twin.applied)
        assert mj.time == twin.time
    assert mujoco_friction._DATA[0] == 0
    mujoco.set_mjcb_passive(None)
    # a bad command: refused with its name, nothing changes
    q, qd = mj.q, mj.qd
    with pytest.raises(ValueError, match='tau_cmd'):
        mj.step(np.array([0, 0, np.nan, 0, 0, 0]), DT)
    with pytest.raises(ValueError, match='tau_cmd'):
        mj.step(np.zeros(7), DT)
    np.testing.assert_array_equal(mj.q, q)
    np.testing.assert_array_equal(mj.qd, qd)
