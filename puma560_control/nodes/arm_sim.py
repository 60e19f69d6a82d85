"""
``arm_sim``: the simulated PUMA 560 (the plant) as a ROS 2 node.

Subscribes ``effort_commands`` (std_msgs/Float64MultiArray, 6 values [N m], the
forward_command_controller convention) and publishes ``joint_states``
(sensor_msgs/JointState: names, position [rad], velocity [rad/s], and as effort the motor
torque actually applied after saturation [N m]) every period, and every ``decimation``-th
of them also on ``joint_states/decimated`` (for the configuration node, which needs them at
its own, slower rate: it is not woken for the others). The plant (parameter ``plant``,
:func:`puma560_control.sim.plants.make_plant`) is :class:`plant.Plant`, one compiled RK4 step
per period, or ``mujoco``: :class:`mujoco_plant.MujocoPlant`, MuJoCo's RK4 on the MJCF of the
same parameters made consistent, the payload a body on link 6 (same topics, friction law,
brakes; ``robot_description`` is the URDF of what MuJoCo simulates). A plant MuJoCo refuses
is a ValueError naming ``arm_sim.plant`` and MuJoCo's reason: the node does not start. The
messages are filled into templates serialized once (:class:`contract.JointStateWire`), not
built each period.

Clock modes (parameter ``clock_mode``):

- ``realtime``: a wall timer at ``publish_rate_hz`` advances the plant, holding the latest
  command, by as many periods as the wall clock has run (so plant time keeps pace with wall
  time when ticks are late), and publishes the state stamped with the ROS time its plant
  time corresponds to (on the period's grid, whatever the tick's lateness). The arm owns
  the loop's clock: the servo computes on each state it publishes.
- ``lockstep``: simulated time. The node publishes ``/clock`` and the state at t_k, then
  waits for the servo's command; when it arrives it advances to t_{k+1} = t_k + 1 /
  ``publish_rate_hz`` and publishes again. If no command arrives within
  ``lockstep_timeout_s`` of wall time, it advances with the held command (and says so,
  throttled), so the simulation never hangs. The closed loop then runs as fast as the
  nodes answer, independent of the machine's load.

In one process with the servo (:mod:`puma560_control.composition.container`, real time only) the arm
calls the servo each period after reading the state, ros2_control's read -> update -> write
(:meth:`ArmSim.attach_controller`): the command interface is then claimed and
``effort_commands`` is not subscribed (it is still published by the servo, for observers).

Brakes: engaged at start-up (the arm is locked, zero velocity) until the first valid
command arrives, and again whenever no valid command has arrived for ``brake_timeout_s`` of
simulated time, until the next valid command.
Invalid commands (wrong length, NaN/inf: :func:`validation.check_effort_command`) are
rejected with a log throttled per reason (:class:`validation.RejectionLog`); the last valid
command stays held, and they do not count as commands for the brake timeout (nor, in
lockstep, for advancing). Commands in the owner's own form take a compiled fast path
(:func:`puma560_control.wire.cdr.read_float64_array`); any other goes through the complete checks.

One writer of the arm's commands (ros2_control's rule: one controller owns a command
interface): each command names its writer in ``layout.dim[0].label``
(:func:`contract.writer_label`; none: ``anonymous``). The first valid command's writer owns
the arm's commands until it has been silent for ``brake_timeout_s`` of simulated time (0.5 s
when the brake timeout is disabled); then the next valid writer takes over. Valid commands
of any other writer are ignored (they neither move the arm nor, in lockstep, advance it),
counted per writer and reported on ``/diagnostics`` (``command_owner``, ``ignored_commands``,
``ignored_writers``, and the graph's ``command_writer_ids``) and in a log throttled to one
line per 5 s. ``effort_commands`` is subscribed with depth 10, so that a second writer's
messages cannot push the owner's out of the queue before they were read.

``robot_description`` (std_msgs/String, reliable, transient local, as robot_state_publisher
publishes it): the URDF of the plant's own parameters (:mod:`puma560_dynamics.urdf`),
once at start-up; a late subscriber (robot_state_publisher, RViz, Foxglove) still gets it.

Loop statistics on ``/diagnostics`` once a second: the tick period and its execution time,
the commands received per second, and the latency from publishing a state to receiving the
command computed from it (the loop's stamp -> command time, as the hardware sees it).

QoS: the state streams are published reliable, depth 1 (:data:`contract.STREAM_PUB_QOS`);
``effort_commands`` is subscribed as ``command_qos`` says: ``best_effort`` (the newest
command: queued ones are read in order) in real time; ``reliable`` in lockstep (one period
per command); depth 10 in both (:data:`COMMAND_DEPTH`: the owner's commands are not displaced
by a second writer's). ``/clock`` is reliable depth 1 (rclpy's
best-effort clock subscription accepts it).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool

from puma560_control.nodes.diagnostics import DiagnosticsTimer
from puma560_control.nodes.node_params import (
    DIAGNOSTICS_PERIOD,
    JOINT_NAMES_PARAM,
    MAX_PAYLOAD,
    Param,
    RuntimeParameters,
    declare_parameters,
    length,
    non_negative,
    one_of,
    positive,
    scheduling_params,
)
from puma560_control.nodes.runner import run
from puma560_control.nodes.scheduling import Scheduling
from puma560_control.servo.loop_stats import LoopStats
from puma560_control.servo.validation import RejectionLog, check_effort_command
from puma560_control.sim.command_owner import CommandOwner
from puma560_control.sim.plant import PlantConfig, plant_parameters
from puma560_control.sim.plants import PLANTS, described_parameters, make_plant
from puma560_control.wire.cdr import read_float64_array
from puma560_control.wire.contract import (
    ARM_SIM,
    CLOCK,
    EFFORT_COMMANDS,
    JOINT_STATES,
    JOINT_STATES_DECIMATED,
    LATCHED_QOS,
    ROBOT_DESCRIPTION,
    STREAM_PUB_QOS,
    STREAM_QOS_CHOICES,
    Controller,
    Float64ArrayWire,
    JointStateWire,
    StateListener,
    command_prefix,
    loop_status,
    writer_identity,
)
from puma560_dynamics.friction import BREAKAWAY_TORQUE, STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.urdf import urdf_xml

__all__ = ['ArmSim', 'main', 'PARAMS']

# Real time: most periods integrated in one tick (0.5 s at 1 kHz, ~5 ms of compiled RK4):
# a stall of the process is replayed, as the physical arm would have moved on under the held
# command; only a longer one is skipped over.
MAX_CATCH_UP = 500
# effort_commands queue: a second writer's messages must not displace the owner's (per
# topic, not per writer, in DDS's keep-last history) before the owner check has read them.
COMMAND_DEPTH = 10

PARAMS = [
    Param('plant', 'explicit', "the simulated arm's physics: 'explicit' (our own equations, "
          "RK4) or 'mujoco' (MuJoCo's mj_step on the MJCF of the same parameters, "
          'docs/ENGINES.md)', 'str', one_of(*PLANTS)),
    JOINT_NAMES_PARAM,
    Param('publish_rate_hz', 1000.0, 'state rate = integration period^-1 [Hz]', 'float',
          positive),
    Param('decimation', 4, 'every N-th state also on joint_states/decimated (the '
          'configuration rate, Table 2: 4); 0: none', 'int', non_negative),
    Param('clock_mode', 'realtime', "'realtime' (wall timer) or 'lockstep' (publishes /clock, "
          'advances when the command for the current period arrived)', 'str',
          one_of('realtime', 'lockstep')),
    Param('lockstep_timeout_s', 0.05, 'lockstep: wall time to wait for a command before '
          'advancing with the held one [s]', 'float', positive),
    Param('command_qos', 'best_effort', "effort_commands subscription: 'best_effort' "
          "(real time) or 'reliable' (lockstep), depth 1", 'str', one_of(*STREAM_QOS_CHOICES)),
    Param('initial_position', [0.0] * 6, 'q at start [rad]', 'floats', length(6)),
    Param('friction', True, 'simulate Coulomb (breakaway) and viscous friction', 'bool',
          dynamic=True),
    Param('coulomb_friction', list(BREAKAWAY_TORQUE), 'breakaway torque per joint [N m] '
          '(Table 7)', 'floats', length(6, non_negative), dynamic=True),
    Param('viscous_friction', list(VISCOUS_FRICTION), 'viscous coefficient per joint '
          '[N m s/rad] (assumed; not in the paper)', 'floats', length(6, non_negative),
          dynamic=True),
    Param('stiction_velocity', STICTION_VELOCITY, 'velocity scale of the regularised Coulomb '
          'term [rad/s]', 'float', positive, dynamic=True),
    Param('substeps', 1, 'RK4 steps per period', 'int', positive),
    Param('perturbation_seed', -1, 'seed for perturbing the plant parameters within the '
          "paper's tolerances; -1: the measured parameters", 'int'),
    Param('perturbation_scale', 1.0, 'perturbation as a multiple of the tolerances', 'float',
          non_negative),
    Param('payload_mass', 0.0, 'payload on link 6 unknown to the controller [kg]', 'float',
          non_negative, dynamic=True),
    Param('payload_com_z', 0.05, "payload's centre of gravity on the z6 axis [m]", 'float',
          dynamic=True),
    Param('brake_timeout_s', 0.5, 'simulated time without a valid command before the brakes '
          'engage [s]; 0 disables', 'float', non_negative, dynamic=True),
    Param('robot_description', True, "publish the plant's URDF on robot_description "
          '(latched, as robot_state_publisher does)', 'bool'),
    DIAGNOSTICS_PERIOD,
    MAX_PAYLOAD,
    *scheduling_params(),
]  # fmt: skip


def plant_config(p: dict) -> PlantConfig:
    """The plant's configuration of arm_sim's parameter values ``p``, its parameters without
    the payload (:func:`make_plant_of` adds it); ValueError naming the parameter."""
    if p['payload_mass'] > p['max_payload_kg']:
        raise ValueError(f'arm_sim.payload_mass: {p["payload_mass"]:g} kg exceeds '
                         f'max_payload_kg = {p["max_payload_kg"]:g} kg')  # fmt: skip
    seed = p['perturbation_seed']
    params = plant_parameters(None if seed < 0 else seed, p['perturbation_scale'])
    return PlantConfig(params=params, coulomb=p['coulomb_friction'],
                       viscous=p['viscous_friction'], friction=p['friction'],
                       stiction_velocity=p['stiction_velocity'], substeps=p['substeps'])


def make_plant_of(p: dict, node_name: str, q0=None, qd0=None):
    """The plant (``plant``: explicit or MuJoCo) of arm_sim's parameter values ``p`` with
    its payload; ValueError naming the parameter and the reason (MuJoCo's own)."""
    return make_plant(p['plant'], plant_config(p), q0=q0, qd0=qd0,
                      payload=(p['payload_mass'], p['payload_com_z']),
                      what=f'{node_name}.plant')  # fmt: skip


def graph_writers(node: Node, topic: str) -> list[str]:
    """The publishers on ``topic`` from ``node``'s view of the graph, sorted, as
    '<namespace>/<node>@<endpoint GID hex, 24 digits>'."""
    out = []
    for info in node.get_publishers_info_by_topic(topic):
        ns = info.node_namespace.rstrip('/')
        out.append(f'{ns}/{info.node_name}@{bytes(info.endpoint_gid).hex()[:24]}')
    return sorted(out)


class ArmSim(Node):
    """The plant node (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__(ARM_SIM, **kwargs)
        p = declare_parameters(self, PARAMS)
        seed = p['perturbation_seed']
        # ValueError naming arm_sim.plant and MuJoCo's reason: the node refuses to start
        self.plant = make_plant_of(p, self.get_name(), q0=p['initial_position'])
        self.names = p['joint_names']
        self.dt = 1.0 / p['publish_rate_hz']
        self.decimation = p['decimation']
        self.lockstep = p['clock_mode'] == 'lockstep'
        self.lockstep_timeout = p['lockstep_timeout_s']
        self.brake_timeout = p['brake_timeout_s']
        self.command = np.zeros(6)
        self.last_command_time = 0.0  # simulated time of the last valid command
        self.braking = True  # as on a real PUMA: brakes on until the controller commands
        self.brakes_held = False  # engaged by the operator (~/brakes): commands do not release
        self.steps = 0
        self.overruns = 0  # real time: periods skipped after a stall
        self.commands = 0  # valid commands received
        self._wall0: float | None = None  # real time: steady time of plant time 0
        self._ros_offset = 0.0  # real time: ROS time - steady time [s]
        self.rejections = RejectionLog(self.get_logger().warn)
        self.timeouts = 0
        self._published_wall = time.monotonic()
        self._published_at = None  # perf_counter() of the last state, until its command
        self._wire = JointStateWire(self.names)
        self._command_buf = np.empty(6)
        self._controller: Controller | None = None
        self._state_listener: StateListener | None = None
        self.loop = LoopStats(self.dt, extras=('latency',))
        self._commands_in_window = 0
        # the one writer of the arm's commands (module docstring)
        self.writers = CommandOwner(self.get_logger(), lambda: self.brake_timeout,
                                    command_prefix)  # fmt: skip

        self.state_pub = self.create_publisher(JointState, JOINT_STATES, STREAM_PUB_QOS)
        self.decimated_pub = (self.create_publisher(JointState, JOINT_STATES_DECIMATED,
                                                    STREAM_PUB_QOS)
                              if self.decimation else None)  # fmt: skip
        self.diagnostics = DiagnosticsTimer(self, self._publish_diagnostics,
                                            p['diagnostics_period_s'])  # fmt: skip
        self.description_pub = None
        if p['robot_description']:  # the plant's own (perturbed, loaded) arm, once, latched
            how = (f'arm_sim plant ({p["plant"]}): perturbation seed {seed} x '
                   f'{p["perturbation_scale"]:g}, payload {p["payload_mass"]:g} kg at z6 = '
                   f'{p["payload_com_z"]:g} m')
            self.description_pub = self.create_publisher(String, ROBOT_DESCRIPTION,
                                                         LATCHED_QOS)  # fmt: skip
            urdf = urdf_xml(described_parameters(self.plant), joint_names=self.names, note=how)
            self.description_pub.publish(String(data=urdf))
        reliability = (ReliabilityPolicy.RELIABLE if p['command_qos'] == 'reliable'
                       else ReliabilityPolicy.BEST_EFFORT)  # fmt: skip
        self.command_sub = self.create_subscription(
            Float64MultiArray, EFFORT_COMMANDS, self._on_command,
            QoSProfile(depth=COMMAND_DEPTH, reliability=reliability), raw=True)  # fmt: skip
        self._warm_up()
        if self.lockstep:
            self.clock_pub = self.create_publisher(Clock, CLOCK, STREAM_PUB_QOS)
            self.create_timer(min(self.lockstep_timeout / 4, 0.01), self._on_watchdog)
            self.publish_state()
        else:
            self.create_timer(self.dt, self._on_tick)
        self.create_service(SetBool, '~/brakes', self._on_brakes)
        self.diagnostics.set(p['diagnostics_period_s'])
        self.params = RuntimeParameters(self, PARAMS, p, self._prepare_parameters,
                                        self._apply_parameters, self.get_logger().info)
        self.scheduling = Scheduling.of(p)  # applied by the runner (:mod:`scheduling`)
        if getattr(self.plant, 'friction_per_stage', False) and p['friction'] and \
                not self.plant.native_friction:  # fmt: skip
            from puma560_control.sim.mujoco_friction import UNAVAILABLE  # MuJoCo plant only

            self.get_logger().warning(  # the MuJoCo plant's slow path: say so, and why
                f'arm_sim: friction through a Python callback (slower): {UNAVAILABLE}')
        self.get_logger().info(
            f'arm_sim: {p["plant"]} plant, {p["clock_mode"]} at {p["publish_rate_hz"]:g} Hz, '
            f'friction {"on" if p["friction"] else "off"}, perturbation seed {seed}, payload '
            f'{p["payload_mass"]:g} kg')

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the command's fast reader before the first
        state goes out, on a command of this node's own making (the plant warmed itself in
        make_plant): the first command's period would otherwise compile it, seconds on a
        cold cache (in lockstep the servo's next command then waits for it)."""
        wire = Float64ArrayWire(6)
        read_float64_array(np.frombuffer(wire.encode(np.zeros(6)), dtype=np.uint8),
                           wire.prefix, np.empty(6))  # fmt: skip

    # -- run-time parameters (node_params.RuntimeParameters) ----------------------------
    def _prepare_parameters(self, p: dict):
        """The plant for a candidate set (friction, payload), built now so that a model the
        plant refuses (MuJoCo's reason) refuses the set and the current plant stays."""
        return make_plant_of(p, self.get_name(), q0=self.plant.q, qd0=self.plant.qd)

    def _apply_parameters(self, plant, changed: dict) -> None:
        """At the period boundary: the plant with the new friction and payload, in the
        same state at the same time."""
        old = self.plant
        if set(changed) & {'friction', 'coulomb_friction', 'viscous_friction',
                           'stiction_velocity', 'payload_mass', 'payload_com_z'}:
            plant.q, plant.qd = old.q.copy(), old.qd.copy()
            plant.time, plant.applied = old.time, old.applied
            self.plant = plant
        p = {**self.params.values, **changed}
        self.brake_timeout = p['brake_timeout_s']
        if 'diagnostics_period_s' in changed:
            self.diagnostics.set(p['diagnostics_period_s'])

    # -- in-process links (container) ----------------------------------------------------
    def attach_controller(self, controller: Controller) -> None:
        """Call ``controller.update_in_process`` each period (real time only): the command
        interface is claimed, ``effort_commands`` no longer subscribed."""
        if self.lockstep:
            raise ValueError('arm_sim: an in-process controller needs clock_mode realtime')
        self._controller = controller
        self.destroy_subscription(self.command_sub)
        self.command_sub = None
        self.get_logger().info('effort command interface claimed by an in-process controller '
                               '(effort_commands not subscribed)')  # fmt: skip

    def attach_state_listener(self, listener: StateListener) -> None:
        """Hand every decimated state to ``listener.on_state_in_process`` as well."""
        if not self.decimation:
            raise ValueError('arm_sim: an in-process state listener needs decimation > 0')
        self._state_listener = listener

    # -- commands ----------------------------------------------------------------------
    def _on_command(self, raw: bytes) -> None:
        data = self._command_buf
        prefix = self.writers.prefix
        if prefix is None or not read_float64_array(np.frombuffer(raw, dtype=np.uint8),
                                                    prefix, data):  # fmt: skip
            try:  # not the owner's own form: the complete checks (and their reasons)
                msg = deserialize_message(raw, Float64MultiArray)
                data = check_effort_command(msg.data)
                writer = writer_identity(msg.layout)
            except ValueError as exc:
                self.rejections.reject('effort_commands', str(exc),
                                       '; holding the last valid command')  # fmt: skip
                return
            if not self.writers.may_write(writer, self.plant.time - self.last_command_time):
                self.writers.ignore(writer, self.command_writers)
                return
        self._take_command(data)
        if self.lockstep:
            self._advance()

    def _take_command(self, data: np.ndarray) -> None:
        if self._published_at is not None:
            self.loop.extra('latency', time.perf_counter() - self._published_at)
            self._published_at = None
        self.command = data.copy()
        self.commands += 1
        self._commands_in_window += 1
        self.last_command_time = self.plant.time
        if self.braking and not self.brakes_held:
            self.braking = False
            self.get_logger().info('valid effort command: brakes released')

    def _on_brakes(self, request, response):
        """``~/brakes`` (std_srvs/SetBool): true engages the brakes (the joints locked,
        whatever commands arrive) until false releases that hold; the brakes then come off
        with the next valid command, as at start-up."""
        t = self.plant.time
        if request.data:
            self.brakes_held = self.braking = True
            response.message = f'brakes engaged by request at t = {t:.3f} s'
        else:
            self.brakes_held = False
            response.message = (f'brake hold released at t = {t:.3f} s: the brakes come off '
                                'with the next valid command')  # fmt: skip
        response.success = True
        self.get_logger().info(response.message)
        return response

    def command_writers(self) -> list[str]:
        """The publishers on effort_commands from the graph, as '<node>@<endpoint GID hex>'
        (none while an in-process controller owns the command interface). Reported on
        /diagnostics beside the owner (the writer named in the messages): the graph says
        which nodes publish, the label which of them wrote a message (docs/OPERATIONS.md)."""
        return [] if self.command_sub is None else graph_writers(self, EFFORT_COMMANDS)

    owner = property(lambda self: self.writers.owner,
                     doc="The writer that owns the arm's commands (CommandOwner), or None.")
    ignored = property(lambda self: self.writers.ignored,
                       doc='Valid commands of writers other than the owner, ignored, per writer.')

    @property
    def rejected(self) -> int:
        """Effort commands rejected so far."""
        return self.rejections.total('effort_commands')

    # -- time --------------------------------------------------------------------------
    def _advance(self, publish: bool = True) -> None:
        """One period with the held command (or the brakes), then publish."""
        if self.params.pending is not None:  # a parameter change, at the period boundary
            self.params.apply_pending()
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
        if publish:  # catching up (real time), only the last period is published
            self.publish_state()

    def _on_tick(self) -> None:
        """
        Real time: advance by as many periods as the wall (steady) clock has run since the
        start, so plant time keeps pace with wall time when ticks come late on a loaded
        machine (the servo samples its reference at the states' wall-clock stamps): the arm
        moves on under the held command, as a physical one would while its controller
        stalls. At most ``MAX_CATCH_UP`` periods per tick; a longer stall is skipped over,
        counted in ``overruns`` and logged (throttled). Then, with an in-process
        controller, read -> update -> write.
        """
        start = time.perf_counter()
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - self.plant.time
            self._ros_offset = self.get_clock().now().nanoseconds * 1e-9 - now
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
        if self._controller is not None:
            stamp = self._last_stamp_ns
            command = self._controller.update_in_process(self.plant.q.copy(),
                                                         self.plant.qd.copy(), stamp)  # fmt: skip
            if command is not None:
                if np.isfinite(command).all() and command.shape == (6,):
                    self._take_command(command)
                else:
                    self.rejections.reject('effort_commands', 'in-process command not 6 '
                                           'finite values', '; holding the last valid one')
        self.loop.tick(start, time.perf_counter())

    def _on_watchdog(self) -> None:
        if time.monotonic() - self._published_wall > self.lockstep_timeout:
            self.timeouts += 1
            self.get_logger().warn('lockstep: no command within '
                                   f'{self.lockstep_timeout:g} s; advancing with the held '
                                   'command', throttle_duration_sec=2.0)  # fmt: skip
            self._advance()

    def sim_time(self) -> Time:
        return Time(nanoseconds=round(self.plant.time * 1e9))

    def _stamp_ns(self) -> int:
        """The state's stamp: simulated time in lockstep; in real time the ROS time the
        plant time corresponds to (plant time on the wall clock, not the moment of
        publishing), so that stamps lie on the period's grid however late a tick comes."""
        if self.lockstep:
            return round(self.plant.time * 1e9)
        if self._wall0 is None:  # before the first tick
            return self.get_clock().now().nanoseconds
        return round((self._wall0 + self.plant.time + self._ros_offset) * 1e9)

    def publish_state(self) -> None:
        """Publish the current state (and in lockstep /clock); the harness calls it to
        (re)start a lockstep loop without waiting for the timeout."""
        ns = self._stamp_ns()
        if self.lockstep:
            self.clock_pub.publish(Clock(clock=self.sim_time().to_msg()))
        p = self.plant
        self.state_pub.publish(self._wire.encode(ns, p.q, p.qd, p.applied))
        self._last_stamp_ns = ns
        self._published_wall = time.monotonic()
        self._published_at = time.perf_counter()
        if self.decimation and self.steps % self.decimation == 0:
            self._publish_decimated(ns)

    def _publish_decimated(self, ns: int) -> None:
        p = self.plant
        self.decimated_pub.publish(self._wire.encode(ns, p.q, p.qd, p.applied))
        if self._state_listener is not None:
            self._state_listener.on_state_in_process(p.q.copy(), p.qd.copy(), ns)

    def _publish_diagnostics(self) -> None:
        summary = self.loop.summary(time.perf_counter())
        window = summary['window_s']
        writers = self.command_writers()
        owner = 'in-process controller' if self._controller is not None else self.owner
        values = {'commands_hz': self._commands_in_window / window if window > 0 else 0.0,
                  'overruns': self.overruns, 'braking': self.braking,
                  'rejected_commands': self.rejected,
                  'in_process_controller': self._controller is not None,
                  'command_owner': owner or 'none',
                  'ignored_commands': self.writers.ignored_commands,
                  'ignored_writers': ' '.join(f'{w}={n}' for w, n in self.ignored.items()),
                  'command_writers': len(writers),
                  'command_writer_ids': ' '.join(writers)}  # fmt: skip
        self._commands_in_window = 0
        self.diagnostics.publish(
            [loop_status(f'{self.get_name()}: loop', summary, 1.0 / self.dt, values)])


def main(args=None) -> int:
    return run(ArmSim, args)


if __name__ == '__main__':
    sys.exit(main())
