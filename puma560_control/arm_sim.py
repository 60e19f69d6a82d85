"""
``arm_sim``: the simulated PUMA 560 (the plant) as a ROS 2 node.

Subscribes ``effort_commands`` (std_msgs/Float64MultiArray, 6 values [N m], the
forward_command_controller convention) and publishes ``joint_states``
(sensor_msgs/JointState: names, position [rad], velocity [rad/s], and as effort the motor
torque actually applied after saturation [N m]).

Clock modes (parameter ``clock_mode``):

- ``realtime``: a wall timer at ``publish_rate_hz`` advances the plant, holding the latest
  command, by as many periods as the wall clock has run (so plant time keeps pace with wall
  time when ticks are late), and publishes the state stamped with the ROS clock.
- ``lockstep``: simulated time. The node publishes ``/clock`` and the state at t_k, then
  waits for the servo's command; when it arrives it advances to t_{k+1} = t_k + 1 /
  ``publish_rate_hz`` and publishes again. If no command arrives within
  ``lockstep_timeout_s`` of wall time, it advances with the held command (and says so,
  throttled), so the simulation never hangs. The closed loop then runs as fast as the
  nodes answer, independent of the machine's load.

Brakes: engaged at start-up (the arm is locked, zero velocity) until the first valid
command arrives, and again whenever no valid command has arrived for ``brake_timeout_s`` of
simulated time, until the next valid command.
Invalid commands (wrong length, NaN/inf: :func:`validation.check_effort_command`) are
rejected with a log throttled per reason (:class:`validation.RejectionLog`); the last valid
command stays held, and they do not count as commands for the brake timeout (nor, in
lockstep, for advancing).

QoS: ``joint_states`` is published reliable, depth 1 (:data:`STATE_QOS`): consumers want
only the newest sample. A node triggered by a timer subscribes to its inputs the same way
(the newest wins; a queue would only add latency). A node triggered by ``joint_state``
(the lockstep choice: one state per period, the arm waits for the answer) subscribes
reliable, depth 10 (:data:`INPUT_QOS`): it handles every message in order anyway, and a
burst of messages from another publisher (bad ones included) cannot push a valid sample
out of the queue before it was checked. ``effort_commands`` is depth 1 in both modes: the
newest command wins, and in lockstep (one period per command) an older pending command must
never be applied late. ``/clock`` is reliable depth 1 (rclpy's best-effort clock
subscription accepts it).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from puma560_dynamics.friction import STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.parameters import BREAKAWAY_TORQUE

from .node_params import Param, declare_parameters, length, non_negative, one_of, positive
from .plant import Plant, PlantConfig, plant_parameters
from .runner import run
from .validation import RejectionLog, check_effort_command

__all__ = ['ArmSim', 'main', 'JOINT_NAMES', 'STATE_QOS', 'INPUT_QOS']

JOINT_NAMES = [f'joint_{i}' for i in range(1, 7)]
MAX_CATCH_UP = 20  # real time: most periods integrated in one tick
STATE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)  # publishers
INPUT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # see the docstring

PARAMS = [
    Param('joint_names', JOINT_NAMES, 'names of joints 1..6 in joint_states', 'strs',
          length(6)),
    Param('publish_rate_hz', 1000.0, 'state rate = integration period^-1 [Hz]', 'float',
          positive),
    Param('clock_mode', 'realtime', "'realtime' (wall timer) or 'lockstep' (publishes /clock, "
          'advances when the command for the current period arrived)', 'str',
          one_of('realtime', 'lockstep')),
    Param('lockstep_timeout_s', 0.05, 'lockstep: wall time to wait for a command before '
          'advancing with the held one [s]', 'float', positive),
    Param('initial_position', [0.0] * 6, 'q at start [rad]', 'floats', length(6)),
    Param('friction', True, 'simulate Coulomb (breakaway) and viscous friction', 'bool'),
    Param('coulomb_friction', list(BREAKAWAY_TORQUE), 'breakaway torque per joint [N m] '
          '(Table 7)', 'floats', length(6, non_negative)),
    Param('viscous_friction', list(VISCOUS_FRICTION), 'viscous coefficient per joint '
          '[N m s/rad] (assumed; not in the paper)', 'floats', length(6, non_negative)),
    Param('stiction_velocity', STICTION_VELOCITY, 'velocity scale of the regularised Coulomb '
          'term [rad/s]', 'float', positive),
    Param('substeps', 1, 'RK4 steps per period', 'int', positive),
    Param('perturbation_seed', -1, 'seed for perturbing the plant parameters within the '
          "paper's tolerances; -1: the measured parameters", 'int'),
    Param('perturbation_scale', 1.0, 'perturbation as a multiple of the tolerances', 'float',
          non_negative),
    Param('payload_mass', 0.0, 'payload on link 6 unknown to the controller [kg]', 'float',
          non_negative),
    Param('payload_com_z', 0.05, "payload's centre of gravity on the z6 axis [m]", 'float'),
    Param('brake_timeout_s', 0.5, 'simulated time without a valid command before the brakes '
          'engage [s]; 0 disables', 'float', non_negative),
]  # fmt: skip


class ArmSim(Node):
    """The plant node (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('arm_sim', **kwargs)
        p = declare_parameters(self, PARAMS)
        seed = p['perturbation_seed']
        params = plant_parameters(None if seed < 0 else seed, p['perturbation_scale'],
                                  p['payload_mass'], p['payload_com_z'])  # fmt: skip
        config = PlantConfig(params=params, coulomb=p['coulomb_friction'],
                             viscous=p['viscous_friction'], friction=p['friction'],
                             stiction_velocity=p['stiction_velocity'], substeps=p['substeps'])
        self.plant = Plant(config, q0=p['initial_position'])
        self.names = p['joint_names']
        self.dt = 1.0 / p['publish_rate_hz']
        self.lockstep = p['clock_mode'] == 'lockstep'
        self.lockstep_timeout = p['lockstep_timeout_s']
        self.brake_timeout = p['brake_timeout_s']
        self.command = np.zeros(6)
        self.last_command_time = 0.0  # simulated time of the last valid command
        self.braking = True  # as on a real PUMA: brakes on until the controller commands
        self.steps = 0
        self.overruns = 0  # real time: periods skipped after a stall
        self._wall0: float | None = None  # real time: steady time of plant time 0
        self.rejections = RejectionLog(self.get_logger().warn)
        self.timeouts = 0
        self._pending = False  # lockstep: a command arrived for the current period
        self._published_wall = time.monotonic()

        self.state_pub = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.create_subscription(Float64MultiArray, 'effort_commands', self._on_command,
                                 STATE_QOS)  # fmt: skip
        if self.lockstep:
            self.clock_pub = self.create_publisher(Clock, '/clock', STATE_QOS)
            self.create_timer(min(self.lockstep_timeout / 4, 0.01), self._on_watchdog)
            self.publish_state()
        else:
            self.create_timer(self.dt, self._on_tick)
        self.get_logger().info(
            f'arm_sim: {p["clock_mode"]} at {p["publish_rate_hz"]:g} Hz, friction '
            f'{"on" if p["friction"] else "off"}, perturbation seed {seed}, payload '
            f'{p["payload_mass"]:g} kg')

    # -- commands ----------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            data = check_effort_command(msg.data)
        except ValueError as exc:
            self.rejections.reject('effort_commands', str(exc),
                                   '; holding the last valid command')  # fmt: skip
            return
        self.command = data
        self.last_command_time = self.plant.time
        if self.braking:
            self.braking = False
            self.get_logger().info('valid effort command: brakes released')
        if self.lockstep:
            self._advance()

    @property
    def rejected(self) -> int:
        """Effort commands rejected so far."""
        return self.rejections.total('effort_commands')

    # -- time --------------------------------------------------------------------------
    def _advance(self, publish: bool = True) -> None:
        """One period with the held command (or the brakes), then publish."""
        if (self.brake_timeout > 0 and not self.braking
                and self.plant.time - self.last_command_time > self.brake_timeout):
            self.braking = True
            speed = float(np.abs(self.plant.qd).max())
            self.get_logger().error(
                f'no valid effort command for {self.brake_timeout:g} s (last at t = '
                f'{self.last_command_time:.3f} s): brakes engaged at t = {self.plant.time:.3f} '
                f's, max |qd| {speed:.3g} rad/s')
        if self.braking:
            self.plant.hold(self.dt)
        else:
            self.plant.step(self.command, self.dt)
        self.steps += 1
        if publish:
            self.publish_state()

    def _on_tick(self) -> None:
        """
        Real time: advance by as many periods as the wall (steady) clock has run since the
        start, so plant time keeps pace with wall time when ticks come late on a loaded
        machine (the servo samples its reference at the states' wall-clock stamps). At most
        ``MAX_CATCH_UP`` periods per tick; a longer stall is skipped over, counted in
        ``overruns`` and logged (throttled), rather than replayed at full speed.
        """
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - self.plant.time
        due = int((now - self._wall0 - self.plant.time) / self.dt + 0.5)
        if due > MAX_CATCH_UP:
            skipped = due - MAX_CATCH_UP
            self.overruns += skipped
            self._wall0 += skipped * self.dt
            self.get_logger().warn(f'real time: {skipped} period(s) behind the wall clock '
                                   'skipped (the machine stalled this node)',
                                   throttle_duration_sec=5.0)  # fmt: skip
            due = MAX_CATCH_UP
        if due <= 0:
            return
        for _ in range(due - 1):
            self._advance(publish=False)
        self._advance()

    def _on_watchdog(self) -> None:
        if time.monotonic() - self._published_wall > self.lockstep_timeout:
            self.timeouts += 1
            self.get_logger().warn('lockstep: no command within '
                                   f'{self.lockstep_timeout:g} s; advancing with the held '
                                   'command', throttle_duration_sec=2.0)  # fmt: skip
            self._advance()

    def sim_time(self) -> Time:
        return Time(nanoseconds=round(self.plant.time * 1e9))

    def publish_state(self) -> None:
        """Publish the current state (and in lockstep /clock); the harness calls it to
        (re)start a lockstep loop without waiting for the timeout."""
        if self.lockstep:
            stamp = self.sim_time().to_msg()
            self.clock_pub.publish(Clock(clock=stamp))
        else:
            stamp = self.get_clock().now().to_msg()
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = list(self.names)
        msg.position = self.plant.q.tolist()
        msg.velocity = self.plant.qd.tolist()
        msg.effort = self.plant.applied.tolist()
        self.state_pub.publish(msg)
        self._published_wall = time.monotonic()


def main(args=None) -> int:
    return run(ArmSim, args)


if __name__ == '__main__':
    sys.exit(main())
