"""
The simulated PUMA 560: forward dynamics of the plant's own parameters, actuator saturation,
friction and joint brakes. Pure numpy; :mod:`puma560_control.nodes.arm_sim` is its ROS shell.

The plant integrates the explicit model with constants computed from *its* parameters
(Table A2, corrected, on the measured parameters, optionally perturbed within the paper's
tolerances and with a payload): puma560_dynamics proves this equal to the RNE of the same
parameters, and it is the fast path. It never uses the controller's constants (the
controller's default is the printed Table A3), so the controller's model is never perfect.

Friction (per joint, on by default): breakaway (Coulomb) torque from Table 7, regularised
as tau_c * tanh(qd / v_s) so that the explicit integrator stays stable (v_s = 0.02 rad/s
by default; the friction slope tau_c / v_s then stays well inside RK4's stability region at
1 ms for every joint), plus a viscous term b * qd. The viscous coefficients are not in the
paper: the defaults are assumptions, documented in config/puma560.yaml.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from puma560_control.sim.plant_kernels import saturate_into
from puma560_dynamics import MEASURED, ExplicitModel, Parameters, forward_dynamics
from puma560_dynamics.forward import ExplicitIntegrator
from puma560_dynamics.friction import (
    BREAKAWAY_TORQUE,
    STICTION_VELOCITY,
    VISCOUS_FRICTION,
    friction_torque,
)
from puma560_dynamics.parameters import MAX_TORQUE, plant_parameters  # re-exported

__all__ = ['PlantConfig', 'Plant', 'plant_parameters', 'VISCOUS_FRICTION', 'STICTION_VELOCITY']


def _vec6(x, name: str, nonneg: bool = True) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (6,):
        raise ValueError(f'{name} needs 6 values, got shape {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{name} must be finite, got {a}')
    if nonneg and np.any(a < 0):
        raise ValueError(f'{name} must be >= 0, got {a}')
    return a


@dataclass
class PlantConfig:
    """Settings of the simulated arm (SI units; see the module docstring)."""

    params: Parameters = field(default_factory=lambda: MEASURED)
    max_torque: np.ndarray = field(default_factory=lambda: MAX_TORQUE.copy())  # [N m]
    coulomb: np.ndarray = field(default_factory=lambda: BREAKAWAY_TORQUE.copy())  # [N m]
    viscous: np.ndarray = field(default_factory=lambda: np.array(VISCOUS_FRICTION))
    friction: bool = True
    stiction_velocity: float = STICTION_VELOCITY  # v_s [rad/s]
    substeps: int = 1  # RK4 steps per call of step()

    def __post_init__(self):
        if not isinstance(self.params, Parameters):
            raise ValueError('params must be a puma560_dynamics.Parameters')
        self.max_torque = _vec6(self.max_torque, 'max_torque')
        if np.any(self.max_torque <= 0):
            raise ValueError(f'max_torque must be > 0, got {self.max_torque}')
        self.coulomb = _vec6(self.coulomb, 'coulomb')
        self.viscous = _vec6(self.viscous, 'viscous')
        if not np.isfinite(self.stiction_velocity) or self.stiction_velocity <= 0:
            raise ValueError(f'stiction_velocity must be > 0, got {self.stiction_velocity}')
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f'substeps must be an integer >= 1, got {self.substeps}')
        self.substeps = int(self.substeps)


class Actuated:
    """What every plant shares whatever its physics (:class:`Plant`,
    :class:`~puma560_control.sim.mujoco_plant.MujocoPlant`): the actuator limits and the
    friction law of its ``config`` (:class:`PlantConfig`)."""

    config: PlantConfig

    def command(self, tau_cmd) -> np.ndarray:
        """The motor torque of a command tau_cmd [N m]: checked (6 finite values, else
        ValueError naming ``tau_cmd``) and saturated (:meth:`saturate`), in one compiled call
        per period (:func:`plant_kernels.saturate_into`)."""
        a = np.asarray(tau_cmd, dtype=float)
        out = np.empty(6)
        if a.shape != (6,) or not saturate_into(a, self.config.max_torque, out):
            _vec6(a, 'tau_cmd', nonneg=False)  # raises with the reason
        return out

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the compiled code of a period before the
        first one, on scratch values: the state is unchanged. On a cold cache that takes
        seconds, which inside a period would make it late (in lockstep: the arm's wait for
        the command runs out, and the run is another run)."""
        self.command(np.zeros(6))

    def saturate(self, tau) -> np.ndarray:
        """Command clipped to the actuator limits (Table 7 maximum torque)."""
        m = self.config.max_torque
        return np.clip(tau, -m, m)

    def friction_torque(self, qd: np.ndarray) -> np.ndarray:
        """Torque friction applies to the joints [N m] (opposes motion)."""
        c = self.config
        if not c.friction:
            return np.zeros_like(qd)
        return -friction_torque(qd, c.coulomb, c.viscous, c.stiction_velocity)


class Plant(Actuated):
    """
    State (q [rad], qd [rad/s]) of the simulated arm and its integration.

    ``step(tau_cmd, dt)`` saturates the command to +-max_torque, holds it over dt [s] and
    integrates with RK4 (``substeps`` per call). ``applied`` is the saturated motor torque
    of the last step [N m]; ``friction_torque(qd)`` the friction it had to overcome.
    """

    def __init__(self, config: PlantConfig | None = None, q0=None, qd0=None):
        self.config = config or PlantConfig()
        self.model = ExplicitModel('full', 'measured', params=self.config.params)
        c = self.config
        self._integrator = ExplicitIntegrator(self.model, c.coulomb, c.viscous,
                                              c.stiction_velocity, c.friction)  # fmt: skip
        self.q = _vec6(np.zeros(6) if q0 is None else q0, 'q0', nonneg=False)
        self.qd = _vec6(np.zeros(6) if qd0 is None else qd0, 'qd0', nonneg=False)
        self.applied = np.zeros(6)
        self.time = 0.0

    def accel(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qdd [rad/s^2] under motor torque tau [N m] and friction."""
        return forward_dynamics(self.model, q, qd, tau + self.friction_torque(qd))

    def step(self, tau_cmd, dt: float) -> None:
        """Advance by dt [s] with the command held (zero-order hold): ``substeps`` RK4
        steps of :meth:`accel`, compiled in one call (:class:`ExplicitIntegrator`)."""
        tau = self.command(tau_cmd)
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f'dt must be > 0, got {dt}')
        self.q, self.qd = self._integrator.step(self.q, self.qd, tau, dt, self.config.substeps)
        self.applied = tau
        self.time += dt

    def warm_up(self) -> None:
        """:meth:`Actuated.warm_up` and the RK4 step, from the current state into new
        arrays (the integrator writes only its outputs)."""
        super().warm_up()
        self._integrator.step(self.q, self.qd, np.zeros(6), 1e-3, self.config.substeps)

    def hold(self, dt: float) -> None:
        """Brakes engaged: the joints are locked for dt [s] (velocity zero, position kept)."""
        self.qd = np.zeros(6)
        self.applied = np.zeros(6)
        self.time += dt
