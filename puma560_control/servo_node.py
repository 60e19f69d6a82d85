"""
``servo_node``: the fast loop of computed-torque control, quantized to the 12-bit D/A.

Each period (``rate_hz``, default 1000):

1. reference (q_d, qd_d, qdd_d) sampled from the active trajectory at the time of the latest
   joint state;
2. configuration terms A, B, C, g: the newest ``dynamics_terms`` (from ``dynamics_node``,
   computed at a slower rate: the paper's Table 2 decomposition), or, with
   ``local_model: true``, evaluated here every period (the "full model each iteration"
   case). If the newest terms are older than ``stale_terms_s`` (the dynamics node stopped,
   or lags), the servo says so once and evaluates the model itself until fresh terms return;
3. Gamma = A (qdd_d + Kv e' + Kp e) + B [qd qd] + C [qd^2] + g (``mode: computed_torque``),
   or the baselines ``pd_gravity`` (Kp' e + Kv' e' + g) and ``pd`` (Kp' e + Kv' e') whose
   joint gains Kp' = a_ii Kp, Kv' = a_ii Kv give the same nominal bandwidth;
4. saturation to Table 7's maximum torque and quantization: LSB_i = max_i / 2048,
   counts = round(Gamma_i / LSB_i) clipped to [-2048, 2047], command = counts * LSB_i,
   published on ``effort_commands`` (std_msgs/Float64MultiArray [N m]);
5. ``~/reference`` (position q_d [rad], velocity qd_d [rad/s], effort qdd_d [rad/s^2]) and
   ``~/error`` (position e = q_d - q [rad], velocity e' [rad/s], effort: the commanded
   torque [N m]) as sensor_msgs/JointState, for plotting.

Goals arrive on ``joint_trajectory`` (trajectory_msgs/JointTrajectory) with
joint_trajectory_controller's semantics (:mod:`puma560_control.trajectory`): joint names in
any order, all six, checked points; a rejected goal is logged with the reason and changes
nothing. An accepted goal replaces the active one, starting from the current reference
state, so q_d, qd_d, qdd_d stay continuous. The goal starts when it is received
(``header.stamp`` is not used). With no goal the servo holds its reference; at start-up the
reference is the first measured position.

Triggers: ``timer`` (a timer at ``rate_hz`` in ROS time) or ``joint_state`` (one period per
arriving joint state, at most ``rate_hz``): the deterministic choice in lockstep simulation.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from puma560_dynamics import ExplicitModel
from puma560_dynamics.parameters import BREAKAWAY_TORQUE, MAX_TORQUE

from .arm_sim import JOINT_NAMES, STATE_QOS
from .control_law import MODES, ControlLaw, friction_feedforward, gains_from_bandwidth
from .dac import DAC
from .node_params import Param, declare_parameters, length, non_negative, one_of, positive
from .runner import run
from .state_input import JointStateInput
from .terms_msg import unpack_terms
from .trajectory import GoalRejected, JointLimits, Trajectory, TrajectoryPoint, validate_goal

__all__ = ['ServoNode', 'main', 'PARAMS']

PARAMS = [
    Param('rate_hz', 1000.0, 'servo rate [Hz]', 'float', positive),
    Param('trigger', 'timer', "'timer' or 'joint_state' (module docstring)", 'str',
          one_of('timer', 'joint_state')),
    Param('mode', 'computed_torque', f'control law: one of {MODES}', 'str', one_of(*MODES)),
    Param('local_model', False, 'evaluate A, B, C, g here every period instead of using '
          'dynamics_terms', 'bool'),
    Param('variant', 'full', "model for local evaluation: 'full' or 'abbreviated'", 'str',
          one_of('full', 'abbreviated')),
    Param('constants', 'table_a3', "constants for local evaluation: 'table_a3' or 'measured'",
          'str', one_of('table_a3', 'measured')),
    Param('stale_terms_s', 0.02, 'dynamics_terms older than this (5 periods at 250 Hz) are '
          'stale: evaluate locally [s]', 'float', positive),
    Param('natural_frequency', [25.0, 25.0, 25.0, 40.0, 40.0, 40.0], 'closed-loop natural '
          'frequency per joint [rad/s]', 'floats', length(6, positive)),
    Param('damping', [1.0] * 6, 'closed-loop damping ratio per joint', 'floats',
          length(6, positive)),
    Param('max_torque', list(MAX_TORQUE), 'saturation and D/A full scale [N m] (Table 7)',
          'floats', length(6, positive)),
    Param('dac_bits', 12, 'D/A converter width [bits]', 'int', positive),
    Param('dac_enabled', True, 'quantize the command (false: saturate only)', 'bool'),
    Param('friction_compensation', True, 'add the friction feedforward (all modes)', 'bool'),
    Param('coulomb_friction', list(BREAKAWAY_TORQUE), "controller's breakaway torques [N m] "
          '(Table 7)', 'floats', length(6, non_negative)),
    Param('viscous_friction', [2.0, 2.0, 1.0, 0.3, 0.3, 0.3], "controller's viscous "
          'coefficients [N m s/rad]', 'floats', length(6, non_negative)),
    Param('friction_velocity', 0.02, 'velocity scale of the Coulomb feedforward [rad/s]',
          'float', positive),
    Param('joint_names', JOINT_NAMES, 'joint names, in model order', 'strs', length(6)),
    Param('position_min_deg', [-160.0, -225.0, -45.0, -110.0, -100.0, -266.0],
          'lower joint limits [deg]', 'floats', length(6)),
    Param('position_max_deg', [160.0, 45.0, 225.0, 170.0, 100.0, 266.0],
          'upper joint limits [deg]', 'floats', length(6)),
    Param('max_velocity', [2.0, 2.0, 2.0, 4.0, 4.0, 4.0], 'trajectory velocity limits [rad/s]',
          'floats', length(6, positive)),
    Param('max_acceleration', [5.0, 5.0, 5.0, 10.0, 10.0, 10.0], 'trajectory acceleration '
          'limits [rad/s^2]', 'floats', length(6, positive)),
    Param('max_jerk', [30.0, 30.0, 30.0, 60.0, 60.0, 60.0], 'trajectory jerk limits '
          '[rad/s^3]', 'floats', length(6, positive)),
    Param('max_points', 1000, 'largest accepted goal [points]', 'int', positive),
    Param('nominal_configuration', [0.0] * 6, 'q [rad] whose A diagonal sets the PD '
          "baselines' joint gains", 'floats', length(6)),
    Param('log_period_s', 1.0, 'period of the status log line [s] (0: never)', 'float',
          non_negative),
]  # fmt: skip


class _Points(Sequence):
    """A JointTrajectory's points as plain data, converted only when read, so that an
    oversized goal is rejected on its length alone."""

    def __init__(self, points):
        self._points = points

    def __len__(self):
        return len(self._points)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        pt = self._points[k]
        t = pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec
        return TrajectoryPoint(list(pt.positions), list(pt.velocities),
                               list(pt.accelerations), t)  # fmt: skip


class ServoNode(Node):
    """The servo (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('servo_node', **kwargs)
        p = declare_parameters(self, PARAMS)
        lo, hi = np.deg2rad(p['position_min_deg']), np.deg2rad(p['position_max_deg'])
        if np.any(lo >= hi):
            raise ValueError('servo_node.position_min_deg: must be below position_max_deg')
        self.limits = JointLimits(lo, hi, p['max_velocity'], p['max_acceleration'],
                                  p['max_jerk'])  # fmt: skip
        self.names = p['joint_names']
        self.max_points = p['max_points']
        self.model = ExplicitModel(p['variant'], p['constants'])
        kp, kv = gains_from_bandwidth(p['natural_frequency'], p['damping'])
        a_nom = np.diag(self.model.A(p['nominal_configuration'])).copy()
        self.law = ControlLaw(p['mode'], kp, kv, a_nom)
        self.dac = DAC(p['max_torque'], p['dac_bits'], p['dac_enabled'])
        self.friction = ((p['coulomb_friction'], p['viscous_friction'], p['friction_velocity'])
                         if p['friction_compensation'] else None)  # fmt: skip
        self.local_model = p['local_model']
        self.stale_after = p['stale_terms_s']
        self.period = 1.0 / p['rate_hz']
        self.state = JointStateInput(self.names)
        self.terms = None  # newest DynamicsTerms
        self.traj: Trajectory | None = None
        self.record: list | None = None  # set to a list to keep every period (tests)
        self._stale = False
        self._next_due: float | None = None
        self.stats = {'periods': 0, 'saturated': 0, 'local_evaluations': 0, 'goals': 0,
                      'rejected_goals': 0, 'rejected_terms': 0, 'stale_events': 0}  # fmt: skip

        self.cmd_pub = self.create_publisher(Float64MultiArray, 'effort_commands', STATE_QOS)
        self.ref_pub = self.create_publisher(JointState, '~/reference', STATE_QOS)
        self.err_pub = self.create_publisher(JointState, '~/error', STATE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_state, STATE_QOS)
        self.create_subscription(Float64MultiArray, 'dynamics_terms', self._on_terms, STATE_QOS)
        self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_goal, 10)
        self.by_state = p['trigger'] == 'joint_state'
        if not self.by_state:
            self.create_timer(self.period, self._step)
        if p['log_period_s'] > 0:
            self.create_timer(p['log_period_s'], self._log_status)
        self.model.terms(np.zeros(6))  # compile before the first period
        self.get_logger().info(f'servo_node: {self.law!r}, {self.dac!r}, local_model '
                               f'{self.local_model}, {p["rate_hz"]:g} Hz ({p["trigger"]})')

    # -- inputs ------------------------------------------------------------------------
    def _on_state(self, msg: JointState) -> None:
        reason = self.state.accept(msg)
        if reason:
            self.get_logger().warn(f'joint_states rejected: {reason}', throttle_duration_sec=1.0)
            return
        if self.traj is None:
            self.traj = Trajectory.hold(self.state.q, self.state.stamp)
        if self.by_state:
            t = self.state.stamp
            if self._next_due is None or t >= self._next_due - 1e-9:
                self._step()
                due = self._next_due if self._next_due is not None else t
                while due <= t + 1e-9:
                    due += self.period
                self._next_due = due

    def _on_terms(self, msg: Float64MultiArray) -> None:
        try:
            self.terms = unpack_terms(msg)
        except ValueError as exc:
            self.stats['rejected_terms'] += 1
            self.get_logger().warn(f'dynamics_terms rejected: {exc}', throttle_duration_sec=1.0)

    def _on_goal(self, msg: JointTrajectory) -> None:
        try:
            if not self.state.valid:
                raise GoalRejected('no joint state received yet')
            goal = validate_goal(list(msg.joint_names), _Points(msg.points),
                                 self.names, self.limits, self.max_points)  # fmt: skip
            t = self.state.stamp
            traj = Trajectory.from_goal(goal, t, self.traj.sample(t), self.limits)
        except GoalRejected as exc:
            self.stats['rejected_goals'] += 1
            self.get_logger().warn(f'goal rejected: {exc}')
            return
        self.traj = traj
        self.stats['goals'] += 1
        self.get_logger().info(f'goal accepted: {len(goal.times)} point(s), ends at '
                               f'{traj.end_time - t:.3f} s from now')  # fmt: skip
        for k, gap, actual in traj.stretched:
            self.get_logger().warn(f'goal segment {k}: {gap:.3f} s is too short for the '
                                   f'limits; timing stretched to {actual:.3f} s')  # fmt: skip

    # -- the period --------------------------------------------------------------------
    def current_terms(self, q: np.ndarray, t: float):
        """(A, B, C, g) for this period: received, or evaluated here (module docstring)."""
        if not self.local_model:
            fresh = self.terms is not None and t - self.terms.stamp <= self.stale_after
            if fresh:
                if self._stale:
                    self._stale = False
                    self.get_logger().info('fresh dynamics_terms again: using them')
                tr = self.terms
                return tr.A, tr.B, tr.C, tr.g
            if not self._stale:
                self._stale = True
                self.stats['stale_events'] += 1
                age = 'none received' if self.terms is None else f'{t - self.terms.stamp:.3f} s old'
                self.get_logger().warn(f'dynamics_terms stale ({age}): evaluating the model '
                                       'locally until fresh terms return')  # fmt: skip
        self.stats['local_evaluations'] += 1
        return self.model.terms(q)

    def _step(self) -> None:
        if not self.state.valid:
            return
        q, qd, t = self.state.q, self.state.qd, self.state.stamp
        ref = self.traj.sample(t)
        terms = None if self.law.mode == 'pd' else self.current_terms(q, t)
        tau = self.law.torque(terms, q, qd, ref)
        if self.friction is not None:
            tau = tau + friction_feedforward(ref[1], *self.friction)
        out = self.dac.quantize(tau)
        self.stats['periods'] += 1
        self.stats['saturated'] += int(np.any(out.saturated))
        cmd = Float64MultiArray()
        cmd.data = out.command.tolist()
        self.cmd_pub.publish(cmd)
        if self.record is not None:
            self.record.append((t, q, qd, ref[0], ref[1], ref[2], out.command))
        stamp = self.state_stamp_msg()
        self.ref_pub.publish(self._joint_state(stamp, ref[0], ref[1], ref[2]))
        self.err_pub.publish(self._joint_state(stamp, ref[0] - q, ref[1] - qd, out.command))

    def state_stamp_msg(self) -> Time:
        ns = round(self.state.stamp * 1e9)
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def _joint_state(self, stamp, position, velocity, effort) -> JointState:
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = list(self.names)
        msg.position = np.asarray(position, dtype=float).tolist()
        msg.velocity = np.asarray(velocity, dtype=float).tolist()
        msg.effort = np.asarray(effort, dtype=float).tolist()
        return msg

    def _log_status(self) -> None:
        s = self.stats
        self.get_logger().info(
            f'periods {s["periods"]}, saturated {s["saturated"]}, local evaluations '
            f'{s["local_evaluations"]}, goals {s["goals"]} (+{s["rejected_goals"]} rejected)')


def main(args=None) -> int:
    return run(ServoNode, args)


if __name__ == '__main__':
    sys.exit(main())

