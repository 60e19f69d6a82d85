"""
A servo core that takes joint and Cartesian goals, and a ROS-free closed loop around it.
Pure numpy; no ROS. The servo node's Cartesian mode is meant to be this core in its shell.

:class:`ServoCore` holds one active reference, a joint :class:`~.trajectory.Trajectory` or
a :class:`~.cartesian.CartesianTrajectory`, and turns the measured state into a command
every period:

- a Cartesian reference with ``tracking='operational'``: the operational-space law
  (:class:`~.cartesian_law.CartesianLaw`) on the task terms;
- a Cartesian reference with ``tracking='joint'`` (the baseline): every period the reference
  pose is solved by IK on the path's branch, q_d, qd_d = J^-1 xd_d, qdd_d = J^-1 (xdd_d -
  Jd qd_d) (:func:`~.cartesian.cartesian_to_joint`, at the reference configuration), and
  joint-space computed torque (:func:`~.control_law.computed_torque`) follows it;
- a joint reference: joint-space computed torque.

Every law adds the friction feedforward on the reference joint velocity and goes through the
same D/A. Replacing the active reference never makes it jump: a new goal starts from the
active reference's state at the replacement time, converted between joint and Cartesian
form where the kinds differ (:func:`~.cartesian.joint_to_cartesian`,
:func:`~.cartesian.cartesian_to_joint`). A rejected goal changes nothing.

:class:`CartesianLoop` closes the loop on :class:`~.plant.Plant` (measured parameters,
friction, RK4 at the servo period): every ``divider`` periods it plays the configuration
node (A, B, C, g of the controller's model and the task terms at the measured q), every
period the servo.
"""

from __future__ import annotations

import math
import time

import numpy as np

from puma560_dynamics import ExplicitModel
from puma560_dynamics.friction import STICTION_VELOCITY, VISCOUS_FRICTION, friction_torque
from puma560_dynamics.operational import (
    DAMPING_ONSET,
    MAX_DAMPING,
    SingularityThresholds,
    TaskTerms,
    task_terms,
)
from puma560_dynamics.parameters import BREAKAWAY_TORQUE
from puma560_dynamics.rotations import quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

from .cartesian import (
    CARTESIAN_LIMITS,
    CartesianLimits,
    CartesianPlanner,
    CartesianTrajectory,
    PoseTarget,
    cartesian_to_joint,
    joint_to_cartesian,
)
from .cartesian_law import (
    CARTESIAN_DAMPING,
    CARTESIAN_WN,
    CartesianLaw,
    LawOutput,
    cartesian_gains,
)
from .control_law import computed_torque, gains_from_bandwidth
from .dac import DAC
from .plant import Plant, PlantConfig
from .trajectory import PUMA560_LIMITS, Goal, JointLimits, Trajectory

__all__ = ['TRACKING', 'JOINT_WN', 'ServoCore', 'CartesianLoop']

TRACKING = ('operational', 'joint')
JOINT_WN = (25.0, 25.0, 25.0, 40.0, 40.0, 40.0)  # [rad/s] the joint servo's defaults


class ServoCore:
    """
    The servo's reference handling and control laws (module docstring).

    kin: tool kinematics; planner: the :class:`CartesianPlanner` (its joint limits are also
    the joint goals'); law: the :class:`CartesianLaw` (its D/A and friction feedforward are
    used by every law); joint_kp (6,) [1/s^2], joint_kv (6,) [1/s]: joint computed-torque
    gains; tracking: how Cartesian references are followed ('operational' or 'joint');
    q0 (6,) [rad], t0 [s]: the configuration to hold at start.
    """

    def __init__(self, kin: ToolKinematics, planner: CartesianPlanner, law: CartesianLaw,
                 joint_kp, joint_kv, tracking: str = 'operational', q0=None,
                 t0: float = 0.0):  # fmt: skip
        if tracking not in TRACKING:
            raise ValueError(f'unknown tracking {tracking!r}: expected one of {TRACKING}')
        self.kin = kin
        self.planner = planner
        self.law = law
        self.joint_limits: JointLimits = planner.joint_limits
        self.joint_kp = np.array(joint_kp, dtype=float)
        self.joint_kv = np.array(joint_kv, dtype=float)
        for name, k in (('joint_kp', self.joint_kp), ('joint_kv', self.joint_kv)):
            if k.shape != (6,) or not np.isfinite(k).all() or np.any(k <= 0.0):
                raise ValueError(f'{name} must be 6 finite values > 0, got {k.tolist()}')
        self.tracking = tracking
        q0 = np.zeros(6) if q0 is None else np.asarray(q0, dtype=float)
        self.active: Trajectory | CartesianTrajectory = Trajectory.hold(q0, t0)
        self.q_measured = q0.copy()
        self.terms: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, TaskTerms] | None = None

    @property
    def kind(self) -> str:
        """'cartesian' or 'joint': the active reference's kind."""
        return 'cartesian' if isinstance(self.active, CartesianTrajectory) else 'joint'

    def set_terms(self, A, B, C, g, task: TaskTerms) -> None:
        """The configuration node's latest terms: eq. 1's A, B, C, g and the task terms."""
        self.terms = (A, B, C, g, task)

    # -- reference states -------------------------------------------------------------
    def joint_reference(self, t: float, q_near=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) of the active reference at t (IK on the path's branch for a Cartesian
        one, angles nearest q_near, default the last measured q)."""
        if isinstance(self.active, CartesianTrajectory):
            near = self.q_measured if q_near is None else q_near
            return cartesian_to_joint(self.kin, self.active.sample(t), near,
                                      self.active.branch, thresholds=(0.0, 0.0, 0.0))
        return self.active.sample(t)

    def cartesian_reference(self, t: float):
        """(CartesianState, q (6,) [rad]) of the active reference at t."""
        if isinstance(self.active, CartesianTrajectory):
            s = self.active.sample(t)
            q = cartesian_to_joint(self.kin, s, self.q_measured, self.active.branch,
                                   thresholds=(0.0, 0.0, 0.0))[0]
            return s, q
        q, qd, qdd = self.active.sample(t)
        return joint_to_cartesian(self.kin, q, qd, qdd), q

    # -- goals ------------------------------------------------------------------------
    def send_pose(self, target: PoseTarget, t: float) -> CartesianTrajectory:
        """Replace the active reference at t [s] by a Cartesian motion to ``target``; raises
        PoseRejected (nothing changes) if the planner refuses it."""
        start, q_start = self.cartesian_reference(t)
        traj = self.planner.plan(target, t, start, q_start)
        self.active = traj
        return traj

    def send_joint_goal(self, goal: Goal, t: float) -> Trajectory:
        """Replace the active reference at t [s] by a joint trajectory through ``goal`` (a
        validated :class:`~.trajectory.Goal`); GoalRejected leaves it unchanged."""
        start = self.joint_reference(t)
        traj = Trajectory.from_goal(goal, t, start, self.joint_limits)
        self.active = traj
        return traj

    # -- the period -------------------------------------------------------------------
    def step(self, t: float, q, qd):
        """
        The command for the measured q (6,) [rad], qd (6,) [rad/s] at t [s]: a
        :class:`~.cartesian_law.LawOutput` (e, edot are task-space errors for the
        operational law, joint errors otherwise).
        """
        if self.terms is None:
            raise ValueError('no terms yet: call set_terms first')
        A, B, C, g, task = self.terms
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        self.q_measured = q
        law = self.law
        if isinstance(self.active, CartesianTrajectory) and self.tracking == 'operational':
            return law.torque(q, qd, self.active.sample(t), task, B, C, g)
        q_ref, qd_ref, qdd_ref = self.joint_reference(t)
        tau = computed_torque(A, B, C, g, q, qd, q_ref, qd_ref, qdd_ref, self.joint_kp,
                              self.joint_kv)  # fmt: skip
        if law.coulomb is not None:
            tau = tau + friction_torque(qd_ref, law.coulomb, law.viscous, law.velocity_scale)
        out = law.dac.quantize(tau)
        return LawOutput(out.command, tau, q_ref - q, qd_ref - qd, out.saturated)


class CartesianLoop:
    """
    The ROS-free closed loop (module docstring): plant, configuration terms every
    ``divider`` periods, the servo core every period.

    q0 (6,) [rad]: start configuration (at rest). rate_hz: servo = plant rate [Hz].
    divider: servo periods per configuration update (4: 250 Hz at 1 kHz). tracking:
    'operational' or 'joint' (for Cartesian goals). variant, constants: the controller's
    model (default: full, Table A3 as printed, as the nodes). plant_config: the plant
    (default: measured parameters, friction on). wn, damping: task-space bandwidths
    (:data:`~.cartesian_law.CARTESIAN_WN`); joint_wn, joint_damping: joint computed torque's.
    dac_bits, dac_enabled, friction_compensation: as the servo node's parameters. tool:
    tool offset (4, 4). limits, joint_limits: the planner's. onset, max_damping: the task
    terms' damping schedule.
    """

    def __init__(self, q0, rate_hz: float = 1000.0, divider: int = 4,
                 tracking: str = 'operational', variant: str = 'full',
                 constants='table_a3', plant_config: PlantConfig | None = None,
                 wn=CARTESIAN_WN, damping=CARTESIAN_DAMPING, joint_wn=JOINT_WN,
                 joint_damping=1.0, dac_bits: int = 12, dac_enabled: bool = True,
                 friction_compensation: bool = True, tool=None,
                 limits: CartesianLimits = CARTESIAN_LIMITS,
                 joint_limits: JointLimits = PUMA560_LIMITS,
                 onset: SingularityThresholds = DAMPING_ONSET,
                 max_damping: float = MAX_DAMPING):  # fmt: skip
        if not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise ValueError(f'rate_hz must be > 0, got {rate_hz}')
        if int(divider) != divider or divider < 1:
            raise ValueError(f'divider must be an integer >= 1, got {divider!r}')
        self.dt = 1.0 / rate_hz
        self.divider = int(divider)
        self.plant = Plant(plant_config, q0=q0)
        self.model = ExplicitModel(variant, constants)
        self.kin = ToolKinematics(tool=tool)
        self.onset = onset
        self.max_damping = max_damping
        kp, kv = cartesian_gains(wn, damping)
        law = CartesianLaw(
            self.kin, kp, kv,
            coulomb=BREAKAWAY_TORQUE if friction_compensation else None,
            viscous=VISCOUS_FRICTION, velocity_scale=STICTION_VELOCITY,
            dac=DAC(bits=dac_bits, enabled=dac_enabled),
        )  # fmt: skip
        planner = CartesianPlanner(self.kin, limits, joint_limits)
        jkp, jkv = gains_from_bandwidth(joint_wn, joint_damping)
        self.core = ServoCore(self.kin, planner, law, jkp, jkv, tracking, q0=self.plant.q, t0=0.0)
        self.n = 0
        self._rec: dict[str, list] = {k: [] for k in ('t', 'q', 'qd', 'command', 'tau',
                                                       'saturated', 'damping')}  # fmt: skip
        self.terms_time = 0.0  # [s] of wall time spent in the configuration terms
        self.servo_time = 0.0  # [s] of wall time spent in the servo step

    @property
    def time(self) -> float:
        """The loop's time [s]: the start of the next period."""
        return self.n * self.dt

    def send_pose(self, target: PoseTarget) -> CartesianTrajectory:
        """A Cartesian goal now (see :meth:`ServoCore.send_pose`)."""
        return self.core.send_pose(target, self.time)

    def send_joint_goal(self, goal: Goal) -> Trajectory:
        """A joint goal now (see :meth:`ServoCore.send_joint_goal`)."""
        return self.core.send_joint_goal(goal, self.time)

    def update_terms(self) -> None:
        """The configuration node's work at the measured q."""
        q = self.plant.q
        A, B, C, g = self.model.terms(q)
        task = task_terms(self.kin, A, q, self.onset, self.max_damping)
        self.core.set_terms(A, B, C, g, task)

    def run_until(self, t_end: float) -> None:
        """Run periods until the loop time reaches t_end [s]."""
        while self.time < t_end - 1e-12:
            t = self.time
            w0 = time.perf_counter()
            if self.n % self.divider == 0:
                self.update_terms()
            w1 = time.perf_counter()
            out = self.core.step(t, self.plant.q, self.plant.qd)
            w2 = time.perf_counter()
            self.terms_time += w1 - w0
            self.servo_time += w2 - w1
            r = self._rec
            r['t'].append(t)
            r['q'].append(self.plant.q.copy())
            r['qd'].append(self.plant.qd.copy())
            r['command'].append(out.command)
            r['tau'].append(out.tau)
            r['saturated'].append(out.saturated)
            r['damping'].append(self.core.terms[4].damping)
            self.plant.step(out.command, self.dt)
            self.n += 1

    def record(self) -> dict[str, np.ndarray]:
        """Per period: t (M,) [s], q, qd (M, 6), command, tau (M, 6) [N m], saturated (M, 6),
        damping (M,) [-]; and the measured tool pose position (M, 3) [m], orientation (M, 4)."""
        out = {k: np.array(v) for k, v in self._rec.items()}
        T = self.kin.fk(out['q']) if len(out['q']) else np.zeros((0, 4, 4))
        out['position'] = T[:, :3, 3]
        out['orientation'] = np.array([quat_from_matrix(R) for R in T[:, :3, :3]]).reshape(-1, 4)
        return out
