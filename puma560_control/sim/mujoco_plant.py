"""
The simulated PUMA 560 with MuJoCo's physics: the interface of :class:`plant.Plant`
(saturation, a held command, friction, brakes), but the arm is ``mj_step`` on the MJCF of
the plant's parameters (:func:`puma560_dynamics.mjcf.mjcf_xml`, generated in memory), not
our own equations. Pure Python and MuJoCo; no ROS.

- Parameters: ``config.params`` (arm_sim's plant parameters: measured, perturbed with
  ``perturbation_seed``, with a payload) made physically consistent by
  :func:`puma560_dynamics.parameters.make_consistent`, because MuJoCo refuses the printed
  link 1 and a perturbed draw can break a triangle inequality. The change is the least one
  inside the tolerances (docs/ERRATA.md, P1); ``params`` holds what MuJoCo simulates, and
  :class:`plant.Plant` on the same ``params`` is the explicit plant of the same arm.
- Friction: the law of :mod:`puma560_dynamics.friction` (tau_c tanh(qd / v_s) + b qd, the
  same coefficients), applied as a joint force. By default it is added to the passive joint
  forces by MuJoCo's ``mjcb_passive`` callback, so every RK4 stage sees the friction of its
  own velocity, as in the explicit plant: the two plants then agree to rounding (friction
  included). The callback is native code (:mod:`.mujoco_friction`, compiled once per
  process); where it cannot be made, a Python callback computes the same law
  (``native_friction`` says which runs). ``friction_per_stage=False`` instead holds it in
  ``qfrc_applied`` over each MuJoCo step (first order in the step; docs/ENGINES.md has the
  measured error per substeps). The callback is global in MuJoCo: the native one acts only
  on this plant's data and only inside :meth:`step`; the Python one is set only inside
  :meth:`step` and removed after.
- ``mj_step`` is called with Python's GIL held (:mod:`.mujoco_direct`; the bindings
  release it, and a busy thread elsewhere in the process then delays every step's return
  by up to its switch interval), as the explicit plant's compiled step holds it.
- Integrator: MuJoCo's RK4 (the MJCF's option; ``integrator='Euler'`` or
  ``'implicitfast'`` trade accuracy for time), timestep dt / substeps.
- Brakes: :meth:`hold` locks the joints for dt (velocity zero, position kept), as Plant.
- Joint ranges are MuJoCo limits (constraint forces beyond the range; the explicit plant
  has none). Contacts with the floor and between non-adjacent links are on by default
  (``contacts=False`` disables them).
- Payload at run time: :meth:`set_payload` regenerates and recompiles the model with a
  ``payload`` body on link 6 and keeps the state; a payload MuJoCo rejects raises
  ValueError and the current model stays.
"""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np

from puma560_control.sim import mujoco_friction
from puma560_control.sim import plant_kernels as pk
from puma560_control.sim.mujoco_direct import addresses, direct_step
from puma560_control.sim.plant import Actuated, PlantConfig, _vec6
from puma560_control.sim.plant_kernels import all_finite
from puma560_dynamics.friction import friction_torque
from puma560_dynamics.mjcf import mjcf_xml
from puma560_dynamics.parameters import Parameters, make_consistent

__all__ = ['MujocoPlant', 'load_mjcf', 'INTEGRATORS']

INTEGRATORS = {
    'RK4': mujoco.mjtIntegrator.mjINT_RK4,  # the default: the explicit plant's method
    'Euler': mujoco.mjtIntegrator.mjINT_EULER,  # semi-implicit Euler
    'implicitfast': mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def load_mjcf(xml: str, what: str = 'the generated MJCF') -> mujoco.MjModel:
    """Compile an MJCF string; ValueError naming ``what`` and MuJoCo's reason."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ValueError(f'MuJoCo refuses {what}: {exc}') from None


class MujocoPlant(Actuated):
    """
    State (q [rad], qd [rad/s]) of the simulated arm, integrated by MuJoCo.

    ``step(tau_cmd, dt)`` saturates the command to +-max_torque, holds it over dt [s] and
    takes ``config.substeps`` MuJoCo RK4 steps of dt / substeps, friction applied as a joint
    force at the start of each. ``applied`` is the saturated motor torque of the last step
    [N m]; ``friction_torque(qd)`` the friction torque [N m] (opposes motion); ``params``
    the consistent parameters MuJoCo simulates; ``mj_model``, ``mj_data`` MuJoCo's objects.
    """

    def __init__(self, config: PlantConfig | None = None, q0=None, qd0=None,
                 contacts: bool = True, integrator: str = 'RK4',
                 friction_per_stage: bool = True, native_friction: bool = True):  # fmt: skip
        self.config = config or PlantConfig()
        if integrator not in INTEGRATORS:
            raise ValueError(f'integrator must be one of {tuple(INTEGRATORS)}, got '
                             f'{integrator!r}')  # fmt: skip
        self.integrator = integrator
        self.friction_per_stage = bool(friction_per_stage)
        # The native callback if asked for and available (its reason in
        # mujoco_friction.UNAVAILABLE otherwise): compiled here, never in a step.
        self.native_friction = bool(native_friction) and \
            mujoco_friction.native_passive() is not None  # fmt: skip
        self.params: Parameters = make_consistent(self.config.params)
        self.contacts = bool(contacts)
        self.payload: tuple[float, float, float, float] | None = None
        self.mj_model = self._compile(None)
        self._bind(mujoco.MjData(self.mj_model))
        self.q = _vec6(np.zeros(6) if q0 is None else q0, 'q0', nonneg=False)
        self.qd = _vec6(np.zeros(6) if qd0 is None else qd0, 'qd0', nonneg=False)
        self.applied = np.zeros(6)
        self.time = 0.0

    def _compile(self, payload) -> mujoco.MjModel:
        m = load_mjcf(mjcf_xml(self.params, payload=payload),
                      'the plant model' if payload is None else f'the payload {payload}')
        m.opt.integrator = INTEGRATORS[self.integrator]
        if not self.contacts:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        return m

    def _bind(self, data: mujoco.MjData) -> None:
        """Make data the plant's MjData; keep numpy views of the arrays a step touches (each
        attribute read of MjData makes a new view: a microsecond a read at 1 kHz)."""
        self.mj_data = data
        self._qpos, self._qvel, self._qfrc_applied = data.qpos, data.qvel, data.qfrc_applied
        self._address = data._address  # what the native friction callback acts on
        # mj_step holding the GIL (mujoco_direct: the bindings release it, and the step's
        # return can then wait a thread switch interval), else the bindings' own.
        self._mj_step = direct_step(self.mj_model, data) or \
            functools.partial(mujoco.mj_step, self.mj_model, data)  # fmt: skip
        self._timestep = None  # the model's opt.timestep is set at the first step
        # The whole period in one compiled call (plant_kernels.mujoco_period: the same steps
        # in the same order as below) where MuJoCo's own mj_step and, for friction, the
        # native callback are reachable from compiled code; else None.
        found, cb = addresses(), mujoco_friction.callback_address()
        self._fused = None
        if found is not None:
            coeffs, slot = mujoco_friction.coefficients()
            self._fused = (coeffs, slot, found[1], cb or 0, found[0], self.mj_model._address,
                           data._address)

    # -- state, kept in MuJoCo's data ----------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        return self._qpos.copy()

    @q.setter
    def q(self, value) -> None:
        self._qpos[:] = value

    @property
    def qd(self) -> np.ndarray:
        return self._qvel.copy()

    @qd.setter
    def qd(self, value) -> None:
        self._qvel[:] = value

    # -- the Plant interface -------------------------------------------------------------
    def accel(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qdd [rad/s^2] under motor torque tau [N m] and friction, by MuJoCo's forward
        dynamics (limits and contacts included); the plant's state is left unchanged."""
        d = mujoco.MjData(self.mj_model)
        d.qpos[:] = q
        d.qvel[:] = qd
        d.qfrc_applied[:] = np.asarray(tau, dtype=float) + self.friction_torque(np.asarray(qd))
        mujoco.mj_forward(self.mj_model, d)
        return d.qacc.copy()

    def step(self, tau_cmd, dt: float) -> None:
        """Advance by dt [s] with the command held (zero-order hold): ``substeps`` MuJoCo
        steps. Friction: with ``friction_per_stage`` (the default) MuJoCo's passive-force
        callback adds it at every stage of every step, exactly as the explicit plant's RK4
        does; otherwise it is a joint force held over each MuJoCo step."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f'dt must be > 0, got {dt}')
        m, c = self.mj_model, self.config
        h = dt / c.substeps
        if h != self._timestep:
            m.opt.timestep = self._timestep = h
        fused = self._fused
        if fused is not None and (not c.friction or (self.friction_per_stage
                                                     and self.native_friction)):
            self._fused_step(tau_cmd, dt, fused)
            return
        tau = self.command(tau_cmd)
        self._qfrc_applied[:] = tau
        if c.friction and self.friction_per_stage:
            if self.native_friction:
                mujoco_friction.install(self._address, c.coulomb, c.viscous,
                                        c.stiction_velocity)  # fmt: skip
                # the callback stays set, but acts on nothing until the next install
                done = mujoco_friction.release
            else:
                mujoco.set_mjcb_passive(self._passive)
                # the callback is global in MuJoCo: never leave it to other models
                done = functools.partial(mujoco.set_mjcb_passive, None)
            try:
                for _ in range(c.substeps):
                    self._mj_step()
            finally:
                done()
        else:
            for _ in range(c.substeps):
                if c.friction:
                    self._qfrc_applied[:] = tau - friction_torque(
                        self._qvel, c.coulomb, c.viscous, c.stiction_velocity)  # fmt: skip
                self._mj_step()
        if not all_finite(self._qpos, self._qvel):
            raise ValueError(f'the MuJoCo plant diverged at t = {self.time:.6f} s')
        self.applied = tau
        self.time += dt

    def _fused_step(self, tau_cmd, dt: float, fused) -> None:
        """:meth:`step`'s sequence in one compiled call (plant_kernels.mujoco_period)."""
        c = self.config
        a = np.asarray(tau_cmd, dtype=float)
        if a.shape != (6,):
            _vec6(a, 'tau_cmd', nonneg=False)  # raises with the reason
        coeffs, slot, callback_slot, callback, step, model, data = fused
        applied = np.empty(6)
        for _ in range(2):
            done = pk.mujoco_period(a, c.max_torque, applied, self._qfrc_applied, c.friction,
                                    c.coulomb, c.viscous, c.stiction_velocity, coeffs, slot,
                                    callback_slot, callback, step, model, data, c.substeps,
                                    self._qpos, self._qvel)  # fmt: skip
            if done != pk.PERIOD_NO_CALLBACK:
                break
            # another plant's step (or anyone) set MuJoCo's callback: set ours, once
            mujoco_friction.install(self._address, c.coulomb, c.viscous, c.stiction_velocity)
            mujoco_friction.release()
        if done == pk.PERIOD_BAD_COMMAND:
            _vec6(a, 'tau_cmd', nonneg=False)  # raises with the reason
        if done == pk.PERIOD_DIVERGED:
            raise ValueError(f'the MuJoCo plant diverged at t = {self.time:.6f} s')
        if done != pk.PERIOD_DONE:
            raise RuntimeError(f'MuJoCo plant: the compiled period answered {done}')
        self.applied = applied
        self.time += dt

    def warm_up(self) -> None:
        """:meth:`Actuated.warm_up`, the divergence check and the compiled period, which is
        run with a command that is not finite: it answers PERIOD_BAD_COMMAND having changed
        nothing but its scratch output (MuJoCo's data, the friction callback's slots and
        the state are untouched)."""
        super().warm_up()
        all_finite(self._qpos, self._qvel)
        if self._fused is not None:
            c = self.config
            coeffs, slot, callback_slot, callback, step, model, data = self._fused
            done = pk.mujoco_period(np.full(6, np.nan), c.max_torque, np.empty(6),
                                    self._qfrc_applied, c.friction, c.coulomb, c.viscous,
                                    c.stiction_velocity, coeffs, slot, callback_slot, callback,
                                    step, model, data, c.substeps, self._qpos,
                                    self._qvel)  # fmt: skip
            if done != pk.PERIOD_BAD_COMMAND:
                raise RuntimeError(f'MuJoCo plant: the warm-up period answered {done}')

    def _passive(self, m, d) -> None:
        """mjcb_passive: the friction joint force at this stage's velocity."""
        c = self.config
        d.qfrc_passive[:] -= friction_torque(d.qvel, c.coulomb, c.viscous, c.stiction_velocity)

    def hold(self, dt: float) -> None:
        """Brakes engaged: the joints are locked for dt [s] (velocity zero, position kept)."""
        self.qd = np.zeros(6)
        self.applied = np.zeros(6)
        self.time += dt

    def set_payload(self, mass: float, com_z: float = 0.0, inertia_xx: float = 0.0,
                    inertia_zz: float = 0.0) -> None:  # fmt: skip
        """
        Replace the payload body on link 6 (mass [kg], centre com_z [m] on Z6, moments
        inertia_xx = I_yy and inertia_zz [kg m^2] about its centre); mass 0 removes it. The
        model is regenerated and recompiled; q, qd and time are kept. ValueError naming the
        payload and the reason if it is not a valid body: the current model stays.
        """
        payload = (float(mass), float(com_z), float(inertia_xx), float(inertia_zz))
        new = None if payload[0] == 0.0 else payload
        try:
            m = self._compile(new)
        except ValueError as exc:
            raise ValueError(f'payload {payload}: {exc}') from None
        q, qd = self.q, self.qd
        self.mj_model = m
        self._bind(mujoco.MjData(m))
        self.q, self.qd = q, qd
        self.payload = new

    def energy(self) -> float:
        """Kinetic plus potential energy [J] of the arm (rigid bodies and armature), MuJoCo's
        (potential relative to the world origin)."""
        m, d = self.mj_model, self.mj_data
        flags = m.opt.enableflags
        m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        try:
            mujoco.mj_forward(m, d)
            mujoco.mj_energyPos(m, d)
            mujoco.mj_energyVel(m, d)
            return float(d.energy[0] + d.energy[1])
        finally:
            m.opt.enableflags = flags
