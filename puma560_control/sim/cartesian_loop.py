"""
A ROS-free closed loop around the servo's real core, for tests and benchmarks of Cartesian
goals: :class:`CartesianLoop` closes the loop on :class:`~.plant.Plant` (measured
parameters, friction, RK4 at the servo period) with :class:`~.servo_core.ServoCore`, the
very core ``servo_node`` wraps (no second servo). Every ``divider`` periods it plays the
configuration node, ``dynamics_node``: A, B, C, g of the controller's model and the task
terms (:func:`puma560_dynamics.operational.task_terms`) at the measured q, handed to the
core as in a container (:meth:`~.servo_core.ServoCore.take_terms`); every period it hands
the core the measured state, stamped with the loop's time, and applies its command.

The nodes in lockstep (:class:`~.harness.LockstepLoop`) do the same over DDS; this loop
needs no ROS graph, so it is quick and its order is fixed: at each configuration update
the terms are computed at the state of that period, before the servo's step.
"""

from __future__ import annotations

import math
import time

import numpy as np

from puma560_control.servo.cartesian_law import CARTESIAN_DAMPING, CARTESIAN_WN
from puma560_control.servo.cartesian_trajectory import (
    CARTESIAN_LIMITS,
    CartesianLimits,
    CartesianTrajectory,
    PoseTarget,
)
from puma560_control.servo.servo_core import TRACKING, Log, ServoConfig, ServoCore
from puma560_control.servo.trajectory import PUMA560_LIMITS, Goal, JointLimits, Trajectory
from puma560_control.sim.plant import Plant, PlantConfig
from puma560_control.wire.names import JOINT_NAMES
from puma560_control.wire.task_terms import TaskSource
from puma560_control.wire.terms_msg import DynamicsTerms
from puma560_dynamics import ExplicitModel
from puma560_dynamics.friction import STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.operational import (
    DAMPING_ONSET,
    MAX_DAMPING,
    SingularityThresholds,
    task_terms,
)
from puma560_dynamics.parameters import BREAKAWAY_TORQUE
from puma560_dynamics.rotations import quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['TRACKING', 'JOINT_WN', 'JOINT_NAMES', 'CartesianLoop']

JOINT_WN = (25.0, 25.0, 25.0, 40.0, 40.0, 40.0)  # [rad/s] the joint servo's defaults


class CartesianLoop:
    """
    The ROS-free closed loop (module docstring): plant, configuration terms every
    ``divider`` periods, the servo core every period.

    q0 (6,) [rad]: start configuration (at rest). rate_hz: servo = plant rate [Hz].
    divider: servo periods per configuration update (4: 250 Hz at 1 kHz). tracking:
    'operational' or 'joint' (for Cartesian goals, ``cartesian_tracking``). variant,
    constants: the controller's model (default: full, Table A3 as printed, as the nodes).
    plant_config: the plant (default: measured parameters, friction on). wn, damping:
    task-space bandwidths (:data:`~.cartesian_law.CARTESIAN_WN`); joint_wn, joint_damping:
    joint computed torque's. dac_bits, dac_enabled, friction_compensation: as the servo
    node's parameters. tool: tool offset (4, 4). limits, joint_limits: the planner's.
    onset, max_damping: the task terms' damping schedule (configuration node and servo).
    task_terms: False to leave the task terms out of the configuration updates (the servo
    then evaluates them itself, as with a dynamics_node whose ``task_terms`` is off).

    ``core`` is the :class:`~.servo_core.ServoCore`; ``log`` collects its (level, text)
    messages.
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
                 max_damping: float = MAX_DAMPING, task_terms: bool = True):  # fmt: skip
        if not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise ValueError(f'rate_hz must be > 0, got {rate_hz}')
        if int(divider) != divider or divider < 1:
            raise ValueError(f'divider must be an integer >= 1, got {divider!r}')
        self.dt_ns = int(round(1e9 / rate_hz))
        self.dt = self.dt_ns * 1e-9
        self.divider = int(divider)
        self.plant = Plant(plant_config, q0=q0)
        self.model = ExplicitModel(variant, constants)  # the configuration node's
        self.kin = ToolKinematics(tool=tool)
        self.onset = onset
        self.max_damping = max_damping
        self.with_task_terms = bool(task_terms)
        # what the task terms are computed for: carried with them, checked by the servo
        self.task_source = TaskSource.of(self.kin.tool, onset, max_damping).values()
        config = ServoConfig(
            names=JOINT_NAMES, limits=joint_limits, natural_frequency=np.broadcast_to(
                np.asarray(joint_wn, dtype=float), (6,)),
            damping=np.broadcast_to(np.asarray(joint_damping, dtype=float), (6,)),
            variant=variant, constants=constants, period_s=self.dt,
            stale_terms_s=max(0.02, 2.0 * self.divider * self.dt),
            dac_bits=dac_bits, dac_enabled=dac_enabled,
            friction=((BREAKAWAY_TORQUE, VISCOUS_FRICTION, STICTION_VELOCITY)
                      if friction_compensation else None),
            cartesian_tracking=tracking, cartesian_natural_frequency=wn,
            cartesian_damping=damping, cartesian_limits=limits, damping_onset=onset,
            max_damping=max_damping, tool=tool)  # fmt: skip
        self.log: list[tuple[str, str]] = []
        log = Log(*(lambda m, lv=lv: self.log.append((lv, m)) for lv in ('info', 'warn',
                                                                          'error')))  # fmt: skip
        self.core = ServoCore(config, log, clock=lambda: self.time)
        self.core.record = []
        self.n = 0
        self._rec: dict[str, list] = {k: [] for k in ('tau', 'saturated', 'damping')}
        self.terms_time = 0.0  # [s] of wall time spent in the configuration terms
        self.servo_time = 0.0  # [s] of wall time spent in the servo (state in, step)
        self._give_state()  # the servo holds the start configuration from t = 0

    @property
    def time(self) -> float:
        """The loop's time [s]: the start of the next period."""
        return self.n * self.dt

    def _give_state(self) -> None:
        ns = self.n * self.dt_ns
        if self.core.state.stamp_ns != ns:
            self.core.accept_state_values(self.plant.q.copy(), self.plant.qd.copy(), ns)

    def send_pose(self, target: PoseTarget) -> CartesianTrajectory:
        """A Cartesian goal now (:meth:`ServoCore.send_pose`; PoseRejected if refused)."""
        self._give_state()
        return self.core.send_pose(target)

    def send_joint_goal(self, goal: Goal) -> Trajectory:
        """A joint goal now (:meth:`ServoCore.send_joint_goal`; GoalRejected if refused)."""
        self._give_state()
        return self.core.send_joint_goal(goal)

    def update_terms(self) -> None:
        """The configuration node's work at the measured q, handed to the core."""
        q = self.plant.q.copy()
        A, B, C, g = self.model.terms(q)
        task = (task_terms(self.kin, A, q, self.onset, self.max_damping)
                if self.with_task_terms else None)  # fmt: skip
        self.core.take_terms(DynamicsTerms(self.time, q, A, B, C, g, task,
                                           None if task is None else self.task_source))

    def run_until(self, t_end: float) -> None:
        """Run periods until the loop time reaches t_end [s]."""
        r = self._rec
        core = self.core
        while self.time < t_end - 1e-12:
            w0 = time.perf_counter()
            if self.n % self.divider == 0:
                self.update_terms()
            w1 = time.perf_counter()
            self._give_state()
            command = core.step()
            w2 = time.perf_counter()
            self.terms_time += w1 - w0
            self.servo_time += w2 - w1
            r['tau'].append(core.torque.copy())
            r['saturated'].append(core.saturated)
            tt = core.task_used if core.cartesian else None
            r['damping'].append(tt.damping if tt is not None else 0.0)
            self.plant.step(command, self.dt)
            self.n += 1

    def record(self) -> dict[str, np.ndarray]:
        """
        Per period (M of them): t (M,) [s]; q, qd (M, 6); q_ref, qd_ref, qdd_ref (M, 6) (the
        joint image of a Cartesian reference, :mod:`servo_core`); command, tau (M, 6) [N m];
        saturated (M,) bool; damping (M,) delta^2 [-] of the task terms used (0 outside
        Cartesian periods); and the measured tool pose: position (M, 3) [m], orientation
        (M, 4) (x y z w), and the wrist centre (M, 3) [m].
        """
        rows = self.core.record
        keys = ('t', 'q', 'qd', 'q_ref', 'qd_ref', 'qdd_ref', 'command')
        out = {k: np.array([row[i] for row in rows]) for i, k in enumerate(keys)}
        out.update({k: np.array(v) for k, v in self._rec.items()})
        Q = out['q'].reshape(-1, 6)
        T = self.kin.fk(Q) if len(Q) else np.zeros((0, 4, 4))
        out['position'] = T[:, :3, 3]
        out['orientation'] = np.array([quat_from_matrix(R) for R in T[:, :3, :3]]).reshape(-1, 4)
        out['wrist_centre'] = self.kin.wrist_centre(Q) if len(Q) else np.zeros((0, 3))
        return out
