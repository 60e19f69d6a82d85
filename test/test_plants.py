"""
The choice of plant (puma560_control.sim.plants, ROS-free): ``make_plant`` builds the
explicit plant exactly as arm_sim always did (payload folded into link 6: bit for bit) or
the MuJoCo plant (payload as a body on link 6); bad choices are ValueErrors naming the
caller's field; ``described_parameters`` is what each plant simulates (for its URDF).
"""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from puma560_control.sim.mujoco_plant import MujocoPlant
from puma560_control.sim.plant import Plant, PlantConfig, plant_parameters
from puma560_control.sim.plants import PLANTS, described_parameters, make_plant
from puma560_dynamics.parameters import make_consistent

Q0 = np.deg2rad([10.0, -30.0, 60.0, 5.0, 45.0, 0.0])


def run(plant, periods: int = 200) -> np.ndarray:
    tau = np.array([5.0, -20.0, 8.0, 0.5, -0.5, 0.2])
    out = []
    for _ in range(periods):
        plant.step(tau, 1e-3)
        out.append(np.concatenate([plant.q, plant.qd]))
    return np.array(out)


def test_explicit_plant_is_the_one_arm_sim_built_before():
    """plant_parameters(seed, scale, mass, com_z) in the config (arm_sim before the plant
    parameter) against the base parameters plus make_plant's payload: identical."""
    before = Plant(PlantConfig(params=plant_parameters(2, 1.0, 1.5, 0.05)), q0=Q0)
    now = make_plant('explicit', PlantConfig(params=plant_parameters(2, 1.0)), q0=Q0,
                     payload=(1.5, 0.05))  # fmt: skip
    assert isinstance(now, Plant)
    np.testing.assert_array_equal(run(now), run(before))
    assert described_parameters(now) == plant_parameters(2, 1.0, 1.5, 0.05)


def test_mujoco_plant_with_its_payload_body():
    """The MuJoCo plant's payload is a body; the plant then moves as the explicit plant of
    its consistent parameters with the payload folded in: both RK4 at 1 ms on the same
    dynamics (M and bias equal to 1e-10 relative, test_engines), friction per stage, so
    they agree to rounding (measured: 4.4e-16 over 200 periods); the bound 1e-9 is far
    below any modelling difference (the explicit plant of the unbalanced perturbed
    parameters ends 5.0e-4 rad away)."""
    config = PlantConfig(params=plant_parameters(2, 1.0))
    mj = make_plant('mujoco', config, q0=Q0, payload=(1.5, 0.05))
    assert isinstance(mj, MujocoPlant) and mj.payload == (1.5, 0.05, 0.0, 0.0)
    mj.mj_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # rigid bodies only
    truth = described_parameters(mj)
    assert truth == make_consistent(plant_parameters(2, 1.0)).with_payload(1.5, r_z=0.05)
    ex = Plant(replace(config, params=truth), q0=Q0)
    np.testing.assert_allclose(run(mj), run(ex), rtol=0, atol=1e-9)


def test_bad_choices_name_the_field():
    config = PlantConfig()
    with pytest.raises(ValueError, match=r"arm_sim\.plant: must be one of \('explicit', "
                                         r"'mujoco'\), got 'bullet'"):
        make_plant('bullet', config, what='arm_sim.plant')
    with pytest.raises(ValueError, match=r'(?s)arm_sim\.plant = mujoco: MuJoCo refuses'):
        make_plant('mujoco', PlantConfig(params=plant_parameters(4, 50.0)),
                   what='arm_sim.plant')  # fmt: skip
    assert PLANTS == ('explicit', 'mujoco')


@pytest.mark.parametrize('kind', PLANTS)
def test_the_command_is_checked_and_saturated_as_numpy_would(kind):
    """Plant.command / the plants' step (compiled, sim.plant_kernels) give np.clip's torque
    to the bit, within and beyond Table 7's limits, and refuse a command that is not six
    finite values with tau_cmd's name; a step never runs on a bad command."""
    plant = make_plant(kind, PlantConfig(), q0=Q0)
    rng = np.random.default_rng(11)
    m = plant.config.max_torque
    for _ in range(200):
        u = rng.uniform(-2.0, 2.0, 6) * m * rng.choice([0.1, 1.0, 3.0])
        u[rng.integers(6)] = rng.choice([0.0, -0.0, m[0], -m[0]])
        np.testing.assert_array_equal(plant.command(u), np.clip(u, -m, m))
        np.testing.assert_array_equal(plant.command(list(u)), np.clip(u, -m, m))
    q = plant.q
    for bad, match in (([1.0] * 5, 'tau_cmd needs 6 values'),
                       ([0, 0, np.nan, 0, 0, 0], 'tau_cmd must be finite'),
                       ([0, 0, 0, 0, 0, -np.inf], 'tau_cmd must be finite')):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            plant.step(bad, 1e-3)
    for dt in (0.0, -1e-3, np.nan, np.inf):
        with pytest.raises(ValueError, match='dt must be > 0'):
            plant.step(np.zeros(6), dt)
    np.testing.assert_array_equal(plant.q, q)
    plant.step(np.full(6, 1e6), 1e-3)
    np.testing.assert_array_equal(plant.applied, m)
