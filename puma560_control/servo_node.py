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
any order, all six, checked points (sizes, finite values, strictly increasing times,
positions, velocities and accelerations within the limits, at most ``max_points``); a
rejected goal is logged with the reason and changes nothing. An accepted goal replaces the
active one, starting from the current reference state, so q_d, qd_d, qdd_d stay continuous.
The goal starts when it is received (``header.stamp`` is not used).

Goals faster than the limits are *stretched*, not rejected: a segment whose
``time_from_start`` gap is too short for the velocity, acceleration and jerk limits takes
the time-optimal duration instead (ruckig), every later waypoint is delayed by as much, and
the servo logs one warning per goal naming the segments and the new end time
(``stats['stretched_goals']``). Rejecting would make a client's slightly optimistic timing
fatal; stretching keeps the reference inside the limits, which is what protects the arm.

Start-up and restart. The reference starts from the first measured state: a hold at the
measured q if the arm is at rest (as it is with its brakes on), else a jerk-limited stop
from the measured (q, qd) within the limits, then a hold where it stops
(:func:`reference_from_state`). So a servo restarted during a motion takes over without a
jump: at its first period e = 0 and e' = 0 and the command is the model's torque for the
measured motion (gravity, velocity terms, friction feedforward), not a step.

Bad input (each counted and logged, throttled per reason: :class:`validation.RejectionLog`;
nothing else changes): ``joint_states`` with NaN/inf, wrong lengths, missing, duplicate or
unknown names, or a stamp older than the last accepted (names in another order are mapped,
not rejected); ``dynamics_terms`` with a wrong layout or sizes, non-finite values, or an A
that is not symmetric positive definite (the previous terms stay, and go stale as usual);
goals as above. A torque that comes out non-finite (finite but absurd inputs overflowing)
is never sent: the servo evaluates the model itself for that period, and if even that is
not finite commands the gravity torque at the measured q (``stats['nonfinite_torques']``).
With the ``joint_state`` trigger the inputs are subscribed reliable, depth 10
(:data:`arm_sim.INPUT_QOS`), so a burst of bad messages cannot push a valid one out of the
queue; with the timer trigger depth 1, the newest wins (:mod:`arm_sim`'s docstring).

Lost joint states. When no valid joint state has arrived for ``state_timeout_s`` of steady
(wall) time, checked on a steady-clock timer, the servo stops controlling: it logs an
error once, commands the gravity torque g(q) at the last measured q (quantized) on every
check for ``hold_gravity_s``, then commands zero once and publishes nothing more. Zero
torque is unsafe for a PUMA under gravity, so the arm is first held where it was last
seen; but a gravity torque for a configuration that is no longer measured cannot be
vouched for indefinitely, so it ends, and the silence lets the arm's own watchdog engage
its brakes (``arm_sim``'s ``brake_timeout_s``). Steady time, because in lockstep simulation
ROS time stops with the arm. When valid states return, the servo logs it and resumes from
the measured state as at start-up: the active goal is dropped (``stats['aborted_goals']``;
its timing is meaningless after an outage, and continuing it would make the reference
jump by the outage's duration), and the reference restarts from the measured state with
no jump. Goals sent while states are lost are rejected. An outage also forgets the stamp
order (:class:`state_input.JointStateInput`), so a restarted publisher is taken back.
The default timeout, 0.5 s, is generous: the shipped configuration runs on desktops where a
loaded machine stalls processes for a few hundred ms (each stall would otherwise drop the
goal); on a real-time host 10-20 servo periods are the usual choice.

Triggers: ``timer`` (a timer at ``rate_hz`` in ROS time) or ``joint_state`` (one period per
arriving joint state, at most ``rate_hz``): the deterministic choice in lockstep simulation.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from puma560_dynamics import ExplicitModel
from puma560_dynamics.friction import BREAKAWAY_TORQUE, STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.parameters import MAX_TORQUE

from . import trajectory as T
from .arm_sim import INPUT_QOS, JOINT_NAMES, STATE_QOS
from .control_law import MODES, ControlLaw, friction_feedforward, gains_from_bandwidth
from .dac import DAC
from .node_params import Param, declare_parameters, length, non_negative, one_of, positive
from .runner import run
from .state_input import Decimator, JointStateInput
from .terms_msg import unpack_terms
from .trajectory import (
    Goal,
    GoalRejected,
    JointLimits,
    Trajectory,
    TrajectoryPoint,
    validate_goal,
)
from .validation import RejectionLog

__all__ = ['ServoNode', 'main', 'PARAMS', 'reference_from_state']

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
    Param('state_timeout_s', 0.5, 'no valid joint_states for this long (steady clock): '
          'states lost, hold gravity then zero [s]', 'float', positive),
    Param('hold_gravity_s', 1.0, 'states lost: command the last gravity torque this long, '
          'then zero [s]', 'float', non_negative),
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
    Param('viscous_friction', list(VISCOUS_FRICTION), "controller's viscous "
          'coefficients [N m s/rad]', 'floats', length(6, non_negative)),
    Param('friction_velocity', STICTION_VELOCITY, 'velocity scale of the Coulomb feedforward '
          '[rad/s]', 'float', positive),
    Param('joint_names', JOINT_NAMES, 'joint names, in model order', 'strs', length(6)),
    Param('position_min_deg', list(T.POSITION_MIN_DEG),
          'lower joint limits [deg]', 'floats', length(6)),
    Param('position_max_deg', list(T.POSITION_MAX_DEG),
          'upper joint limits [deg]', 'floats', length(6)),
    Param('max_velocity', list(T.MAX_VELOCITY), 'trajectory velocity limits [rad/s]',
          'floats', length(6, positive)),
    Param('max_acceleration', list(T.MAX_ACCELERATION), 'trajectory acceleration '
          'limits [rad/s^2]', 'floats', length(6, positive)),
    Param('max_jerk', list(T.MAX_JERK), 'trajectory jerk limits '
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


def reference_from_state(q, qd, t: float, limits: JointLimits) -> Trajectory:
    """
    The reference a servo starts (or resumes) with at the measured state: q (6,) [rad],
    qd (6,) [rad/s] at time t [s].

    At rest (qd all zero): a hold at q. Moving: a jerk-limited stop from (q, qd, qdd = 0)
    within the limits (qd clipped to the velocity limit), each joint braking time-optimally
    to the point it reaches (v T / 2 with T = |v|/a + a/j, or 2 sqrt(|v|/j) if |v| < a^2/j),
    then a hold there; if that stop would leave the position limits, a hold at q (the
    servo's feedback then brakes the arm). The sample at t is (q, clipped qd, 0): no jump.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if not np.any(qd):
        return Trajectory.hold(q, t)
    v = np.clip(qd, -limits.velocity, limits.velocity)
    a, j = limits.acceleration, limits.jerk
    speed = np.abs(v)
    duration = np.where(speed >= a * a / j, speed / a + a / j, 2.0 * np.sqrt(speed / j))
    stop = q + v * duration / 2.0
    goal = Goal(stop[np.newaxis], None, None, np.array([1e-3]))
    try:
        return Trajectory.from_goal(goal, t, (q, v, np.zeros_like(q)), limits)
    except ValueError:
        return Trajectory.hold(q, t)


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
        self.state_timeout = p['state_timeout_s']
        self.hold_gravity = p['hold_gravity_s']
        self.state = JointStateInput(self.names, restart_after_s=self.state_timeout)
        self.rejections = RejectionLog(self.get_logger().warn)
        self.lost_since: float | None = None  # steady time states were declared lost
        self.released = False  # states lost and hold_gravity_s over: zero sent, silent
        self._hold_command: np.ndarray | None = None
        self.terms = None  # newest DynamicsTerms
        self.traj: Trajectory | None = None
        self.record: list | None = None  # set to a list to keep every period (tests)
        self._stale = False
        self._stale_logged = False
        self._stale_unlogged = 0
        self._fresh_since: float | None = None
        self.schedule = Decimator(self.period)
        self.stats = {'periods': 0, 'saturated': 0, 'local_evaluations': 0, 'goals': 0,
                      'rejected_goals': 0, 'rejected_terms': 0, 'rejected_states': 0,
                      'stale_events': 0, 'stretched_goals': 0, 'state_lost_events': 0,
                      'hold_commands': 0, 'aborted_goals': 0, 'nonfinite_torques': 0}  # fmt: skip

        self.cmd_pub = self.create_publisher(Float64MultiArray, 'effort_commands', STATE_QOS)
        self.ref_pub = self.create_publisher(JointState, '~/reference', STATE_QOS)
        self.err_pub = self.create_publisher(JointState, '~/error', STATE_QOS)
        self.by_state = p['trigger'] == 'joint_state'
        qos = INPUT_QOS if self.by_state else STATE_QOS  # arm_sim's docstring
        self.create_subscription(JointState, 'joint_states', self._on_state, qos)
        self.create_subscription(Float64MultiArray, 'dynamics_terms', self._on_terms, qos)
        self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_goal, 10)
        if not self.by_state:
            self.create_timer(self.period, self._step)
        self.create_timer(min(self.state_timeout / 2.0, 0.01), self._watch_states,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))  # fmt: skip
        if p['log_period_s'] > 0:
            self.create_timer(p['log_period_s'], self._log_status)
        self.model.terms(np.zeros(6))  # compile before the first period
        self.get_logger().info(f'servo_node: {self.law!r}, {self.dac!r}, local_model '
                               f'{self.local_model}, {p["rate_hz"]:g} Hz ({p["trigger"]})')

    # -- inputs ------------------------------------------------------------------------
    def _on_state(self, msg: JointState) -> None:
        restarts, last_stamp, last_wall = (self.state.restarts, self.state.stamp,
                                           self.state.accepted_at)  # fmt: skip
        reason = self.state.accept(msg)
        if reason:
            self.stats['rejected_states'] += 1
            self.rejections.reject('joint_states', reason)
            return
        if self.traj is None:
            self.traj = reference_from_state(self.state.q, self.state.qd, self.state.stamp,
                                             self.limits)  # fmt: skip
        elif self.lost_since is not None or self.state.restarts != restarts:
            self._resume(last_stamp, self.state.accepted_at - last_wall,
                         self.state.restarts != restarts)  # fmt: skip
        if self.by_state and self.schedule.due(self.state.stamp):
            self._step()

    def _on_terms(self, msg: Float64MultiArray) -> None:
        try:
            self.terms = unpack_terms(msg)
        except ValueError as exc:
            self.stats['rejected_terms'] += 1
            self.rejections.reject('dynamics_terms', str(exc), '; keeping the previous terms')

    def _on_goal(self, msg: JointTrajectory) -> None:
        try:
            if not self.state.valid:
                raise GoalRejected('no joint state received yet')
            if self.lost_since is not None:
                raise GoalRejected('joint_states lost: no goal until they return')
            goal = validate_goal(list(msg.joint_names), _Points(msg.points),
                                 self.names, self.limits, self.max_points)  # fmt: skip
            t = self.state.stamp
            traj = Trajectory.from_goal(goal, t, self.traj.sample(t), self.limits)
        except ValueError as exc:  # GoalRejected, or a start state from_goal refuses
            self.stats['rejected_goals'] += 1
            self.rejections.reject('goal', str(exc))
            return
        self.traj = traj
        self.stats['goals'] += 1
        self.get_logger().info(f'goal accepted: {len(goal.times)} point(s), ends at '
                               f'{traj.end_time - t:.3f} s from now')  # fmt: skip
        if traj.stretched:
            self.stats['stretched_goals'] += 1
            late = traj.end_time - t - goal.times[-1]
            shown = ', '.join(f'{k}: {gap:.3f} s -> {actual:.3f} s'
                              for k, gap, actual in traj.stretched[:5])  # fmt: skip
            more = f' (+{len(traj.stretched) - 5} more)' if len(traj.stretched) > 5 else ''
            self.get_logger().warn(
                f'goal timing stretched: {len(traj.stretched)} of {len(goal.times)} '
                f'segment(s) too short for the velocity/acceleration/jerk limits (segment '
                f'{shown}{more}); the goal ends {late:.3f} s later than requested')

    # -- lost joint states ---------------------------------------------------------------
    def _watch_states(self) -> None:
        """Steady-clock check for lost joint states (module docstring)."""
        if not self.state.valid or self.released:
            return
        now = time.monotonic()
        if self.lost_since is None:
            age = self.state.age(now)
            if age <= self.state_timeout:
                return
            self.lost_since = now
            self.stats['state_lost_events'] += 1
            self._hold_command = self.dac.quantize(self.model.g(self.state.q)).command
            self.get_logger().error(
                f'no valid joint_states for {age:.3f} s (last stamped {self.state.stamp:.3f} '
                f's): holding the gravity torque at the last measured q for '
                f'{self.hold_gravity:g} s, then zero torque')
        if now - self.lost_since < self.hold_gravity:
            self._publish_command(self._hold_command)
            self.stats['hold_commands'] += 1
            return
        self._publish_command(np.zeros(6))
        self.released = True
        self.get_logger().error(f'joint_states still lost after {self.hold_gravity:g} s of '
                                'gravity hold: zero torque commanded, no further commands '
                                'until they return')  # fmt: skip

    def _resume(self, last_stamp: float, outage: float, restarted: bool) -> None:
        """Valid states again after an outage or a stream restart: start over from them.
        last_stamp: stamp of the last state before [s]; outage: steady time since it [s]."""
        aborted = not self.traj.done(last_stamp)
        self.stats['aborted_goals'] += int(aborted)
        self.lost_since = None
        self.released = False
        self.traj = reference_from_state(self.state.q, self.state.qd, self.state.stamp,
                                         self.limits)  # fmt: skip
        self.schedule.reset()
        why = 'joint_states restarted (an older stamp after the outage)' if restarted else (
            'joint_states back')
        self.get_logger().warn(f'{why} after {outage:.3f} s without a valid state: resuming '
                               'from the measured state'
                               + ('; the active goal is dropped' if aborted else ''))

    # -- the period --------------------------------------------------------------------
    def current_terms(self, q: np.ndarray, t: float):
        """
        (A, B, C, g) for this period: received, or evaluated here (module docstring).

        Each stale episode is logged once, with its return; episodes that follow a fresh
        spell shorter than 0.5 s (of state time: terms flapping on a loaded machine) are
        only counted, and the count is reported with the next logged one.
        """
        if not self.local_model:
            # terms stamped ahead of the state by more than the same margin are not trusted
            fresh = self.terms is not None and abs(t - self.terms.stamp) <= self.stale_after
            if fresh:
                if self._stale:
                    self._stale = False
                    self._fresh_since = t
                    if self._stale_logged:
                        self.get_logger().info('fresh dynamics_terms again: using them')
                tr = self.terms
                return tr.A, tr.B, tr.C, tr.g
            if not self._stale:
                self._stale = True
                self.stats['stale_events'] += 1
                self._stale_logged = self._fresh_since is None or t - self._fresh_since >= 0.5
                if self._stale_logged:
                    age = ('none received' if self.terms is None
                           else f'{t - self.terms.stamp:.3f} s old')  # fmt: skip
                    flaps = (f' ({self._stale_unlogged} short episodes since the last report)'
                             if self._stale_unlogged else '')  # fmt: skip
                    self._stale_unlogged = 0
                    self.get_logger().warn(f'dynamics_terms stale ({age}): evaluating the '
                                           'model locally until fresh terms return'
                                           f'{flaps}')  # fmt: skip
                else:
                    self._stale_unlogged += 1
        self.stats['local_evaluations'] += 1
        return self.model.terms(q)

    def _step(self) -> None:
        if not self.state.valid or self.lost_since is not None:
            return
        q, qd, t = self.state.q, self.state.qd, self.state.stamp
        ref = self.traj.sample(t)
        tau = self._torque(q, qd, t, ref)
        out = self.dac.quantize(tau)
        self.stats['periods'] += 1
        self.stats['saturated'] += int(np.any(out.saturated))
        self._publish_command(out.command)
        if self.record is not None:
            self.record.append((t, q, qd, ref[0], ref[1], ref[2], out.command))
        stamp = self.state_stamp_msg()
        self.ref_pub.publish(self._joint_state(stamp, ref[0], ref[1], ref[2]))
        self.err_pub.publish(self._joint_state(stamp, ref[0] - q, ref[1] - qd, out.command))

    def _torque(self, q, qd, t, ref) -> np.ndarray:
        """The control law's torque [N m] (6,), always finite (module docstring)."""
        terms = None if self.law.mode == 'pd' else self.current_terms(q, t)
        ff = (friction_feedforward(ref[1], *self.friction) if self.friction is not None
              else np.zeros(6))  # fmt: skip
        with np.errstate(over='ignore', invalid='ignore'):
            tau = self.law.torque(terms, q, qd, ref) + ff
            if np.all(np.isfinite(tau)):
                return tau
            self.stats['nonfinite_torques'] += 1
            if terms is not None and not self.local_model:
                tau = self.law.torque(self.model.terms(q), q, qd, ref) + ff
        if np.all(np.isfinite(tau)):
            what = 'the local model'
        else:
            tau, what = self.model.g(q), 'the gravity torque at q'
        self.get_logger().error(f'non-finite torque at t = {t:.3f} s (absurd terms or state); '
                                f'commanding {what} instead', throttle_duration_sec=1.0)
        return tau

    def _publish_command(self, command) -> None:
        cmd = Float64MultiArray()
        cmd.data = np.asarray(command, dtype=float).tolist()
        self.cmd_pub.publish(cmd)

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
            f'{s["local_evaluations"]}, goals {s["goals"]} (+{s["rejected_goals"]} rejected), '
            f'rejected joint_states {s["rejected_states"]}, dynamics_terms '
            f'{s["rejected_terms"]}')


def main(args=None) -> int:
    return run(ServoNode, args)


if __name__ == '__main__':
    sys.exit(main())

