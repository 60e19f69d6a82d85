"""
The choice of simulated arm: ``explicit`` (:class:`plant.Plant`, our own equations) or
``mujoco`` (:class:`mujoco_plant.MujocoPlant`, MuJoCo's ``mj_step`` on the MJCF of the same
parameters). Both have the same interface (``step``, ``hold``, ``q``, ``qd``, ``applied``,
``time``), so arm_sim, the lockstep harness and the benchmarks take either. ROS-free.

The payload differs in form, not in dynamics: the explicit plant folds it into link 6's
parameters (:meth:`Parameters.with_payload`), the MuJoCo plant adds it as a ``payload`` body
on link 6 (equal to 1e-10 relative: test/test_engines.py).
"""

from __future__ import annotations

from dataclasses import replace

from puma560_control.sim.plant import Plant, PlantConfig
from puma560_dynamics.parameters import Parameters

__all__ = ['PLANTS', 'make_plant', 'described_parameters']

PLANTS = ('explicit', 'mujoco')


def make_plant(kind: str, config: PlantConfig, q0=None, qd0=None,
               payload: tuple[float, float] = (0.0, 0.0), what: str = 'plant'):  # fmt: skip
    """
    The plant ``kind`` ('explicit' | 'mujoco') of ``config`` (its params without the
    payload), starting at q0, qd0 [rad, rad/s] (zeros if None), with ``payload`` (mass [kg],
    centre of gravity on Z6 [m]). ValueError naming ``what`` (e.g. 'arm_sim.plant') and the
    reason for an unknown kind, a model MuJoCo refuses (with MuJoCo's message) or a payload
    it rejects. The plant's compiled code is loaded (``warm_up``) before it is returned, so
    that its first step compiles nothing: arm_sim builds its plant here at start-up and for
    a run-time parameter change, before the swap at the period boundary.
    """
    if kind not in PLANTS:
        raise ValueError(f'{what}: must be one of {PLANTS}, got {kind!r}')
    mass, com_z = (float(v) for v in payload)
    if kind == 'explicit':
        if mass:
            config = replace(config, params=config.params.with_payload(mass, r_z=com_z))
        plant = Plant(config, q0=q0, qd0=qd0)
        plant.warm_up()
        return plant
    from puma560_control.sim.mujoco_plant import MujocoPlant  # MuJoCo only when asked for

    try:
        plant = MujocoPlant(config, q0=q0, qd0=qd0)
        if mass:
            plant.set_payload(mass, com_z)
    except ValueError as exc:
        raise ValueError(f'{what} = mujoco: {exc}') from None
    plant.warm_up()
    return plant


def described_parameters(plant) -> Parameters:
    """The parameters the plant simulates, payload folded in (for its URDF): the explicit
    plant's own; the MuJoCo plant's consistent ones with its payload body."""
    params = getattr(plant, 'params', None)
    if params is None:  # the explicit plant
        return plant.config.params
    if plant.payload is not None:
        mass, com_z, ixx, izz = plant.payload
        params = params.with_payload(mass, r_z=com_z, inertia_xx=ixx, inertia_zz=izz)
    return params
