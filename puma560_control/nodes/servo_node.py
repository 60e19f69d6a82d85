"""
``servo_node``: the fast loop of computed-torque control, quantized to the 12-bit D/A.

The law and its policies are :class:`servo_core.ServoCore` (no ROS; its docstring has them
all); this node turns messages into arrays, calls the core, and publishes.

Each period with a joint reference (Cartesian targets: below):

1. reference (q_d, qd_d, qdd_d) sampled from the active trajectory at the stamp of the
   latest joint state;
2. configuration terms A, B, C, g: the newest ``dynamics_terms`` (from ``dynamics_node``,
   computed at a slower rate: the paper's Table 2 decomposition), or, with
   ``local_model: true``, evaluated here every period. Terms older than ``stale_terms_s``
   are stale: the servo says so once and evaluates the model itself until fresh terms
   return;
3. Gamma = A (qdd_d + Kv e' + Kp e) + B [qd qd] + C [qd^2] + g (``mode: computed_torque``),
   or the baselines ``pd_gravity`` (Kp' e + Kv' e' + g) and ``pd`` (Kp' e + Kv' e') whose
   joint gains Kp' = a_ii Kp, Kv' = a_ii Kv give the same nominal bandwidth, plus the
   friction feedforward on qd_d;
4. saturation to Table 7's maximum torque and quantization: LSB_i = max_i / 2048,
   counts = round(Gamma_i / LSB_i) clipped to [-2048, 2047], command = counts * LSB_i,
   published on ``effort_commands`` (std_msgs/Float64MultiArray [N m]).

Steps 1-4 are one compiled call (:mod:`kernels`) on preallocated arrays.

When: with ``trigger: joint_state`` (the default) a period runs on the arrival of each joint
state whose stamp reaches the next multiple of 1 / ``rate_hz``, so the arm, which owns the
clock, drives the servo as a hardware interface drives ros2_control's read -> update ->
write; the state-timeout timer is the watchdog. ``trigger: timer`` runs periods on a timer
at ``rate_hz`` instead, with the latest state. In a container with arm_sim
(:mod:`puma560_control.composition.container`) the arm calls
:meth:`ServoNode.update_in_process` each
period instead: no message crosses for the state or the command (both topics are still
published for observers).

Observation: ``~/reference`` (position q_d [rad], velocity qd_d [rad/s], effort qdd_d
[rad/s^2]) and ``~/error`` (position e = q_d - q [rad], velocity e' [rad/s], effort: the
commanded torque [N m]) as sensor_msgs/JointState, at most ``observation_rate_hz`` and only
while somebody subscribes. Loop statistics (period, execution time, missed periods, tracking
RMS) on ``/diagnostics`` once a second: ``exec_*`` is a period's whole work, from the state
(or the timer) through the command and the observation; ``command_*`` the part up to the
command's publication (the latency the arm sees).

The model (local evaluation, fallbacks, the gravity hold) has the ``constants`` of the
parameter (Table A3, measured, or a file written by ``identify``) plus the payload last
announced on ``payload`` (geometry_msgs/Inertia, latched; :mod:`model_source`).

Goals arrive on ``joint_trajectory`` (trajectory_msgs/JointTrajectory) with
joint_trajectory_controller's semantics (:mod:`puma560_control.servo.trajectory`): joint names in
any order, all six, checked points; a rejected goal is logged with the reason and changes
nothing; an accepted one replaces the active one from the current reference state; a goal
faster than the limits is stretched to the time-optimal duration and logged. The goal starts
when it is received (``header.stamp`` is not used).

Cartesian targets arrive on ``target_pose`` (geometry_msgs/PoseStamped): the pose of the
tool frame (frame 6 at the wrist centre, then ``tool_offset``) in ``header.frame_id``, which
must be one of ``target_frames``: ``base_link`` (frame 0 of Table A1) only, since the servo
transforms no pose (another frame's pose would be read as base_link's). A target is planned
from the active reference's state (joint or Cartesian, converted, so nothing jumps) as a
time-optimal jerk-limited straight line of the tool point and a slerp of its orientation
within the ``cartesian_max_*`` limits, checked along the path by IK against the workspace,
the singularities (``singularity_reject``), the joint position limits and the joint rate
limits (slowed down up to ``max_replans`` times for the latter), and tracked with Khatib's
operational-space law on the task blocks of ``dynamics_terms``
(``cartesian_tracking: operational``; gains ``cartesian_natural_frequency``,
``cartesian_damping`` per task axis x y z rx ry rz) or, as the baseline, by IK every period
and the joint law (``cartesian_tracking: joint``). It ends holding the pose. Joint goals and
targets replace each other without a jump. A rejected target is logged with its reason
(``frame``, ``quaternion``, ``position``, ``state``, ``start``, ``unreachable``,
``singularity``, ``joint_limit``, ``joint_rate``, ``planning``: :data:`cartesian.REASONS`),
throttled per reason, and changes nothing.

Planning off the loop (``planning: process``, the default outside simulated time, or
``thread``): the callback validates a target (or a joint goal of more than
``plan_inline_points`` points) and hands it to a planning thread, which plans it from the
active reference's state ``plan_lead_s`` ahead (with ``process``, a target's path check, a
few ms of Python, in a planning process: :mod:`puma560_control.servo.plan_worker`, so that
it does not hold the interpreter lock the periods need); the period at that time swaps it
in (no jump; the newest of several requests wins, none is planned twice; a late plan is
planned again;
:mod:`puma560_control.servo.plan_handover`). With ``use_sim_time`` (``planning: auto``) or
``planning: inline`` it is planned in the callback and taken at once (deterministic
lockstep). ``~/plan`` (std_msgs/Float64MultiArray, :data:`contract.PLAN_BLOCKS`, latched):
the reference taken last, its start and end [s]; ``send_goal --pose --wait`` waits for it.

Task terms: the servo asks for them on ``task_terms_request`` (std_msgs/Bool, latched)
while a Cartesian target is pending or active (``task_terms_on_demand``; always otherwise),
and dynamics_node adds them to ``dynamics_terms`` with the tool offset and damping
schedule they were computed for, which the servo compares with its own. Task terms older
than ``stale_terms_s`` while a Cartesian reference is active: the servo evaluates them itself
(logged once per episode) until fresh ones return.
While a Cartesian reference is active, ``~/reference`` and ``~/error`` carry its joint image
(q + Jbar e, Jbar xd_d, Jbar (xdd_d - Jd qd); :mod:`servo_core`) and ``~/cartesian_error``
(std_msgs/Float64MultiArray, labelled blocks :data:`contract.CARTESIAN_ERROR_BLOCKS`) the
task-space error e (position [m], orientation [rad], base_link), its rate, the singularity
measures and delta^2, at most ``observation_rate_hz`` and only while subscribed.

Bad input (each counted and logged, throttled per reason; nothing else changes):
``joint_states`` with NaN/inf, wrong lengths, missing, duplicate or unknown names, or a stamp
older than the last accepted (names in another order are mapped, not rejected);
``dynamics_terms`` with a wrong layout or sizes, non-finite values, or an A that is not
symmetric positive definite; its task blocks likewise, or computed for another tool offset
or damping schedule than this servo's (the joint-space blocks are still used); goals and
targets as above. Joint states in the
arm's own form take a compiled fast path
(:func:`puma560_control.wire.cdr.read_joint_state`); any other goes
through the complete checks, which give the reason if it is bad. A torque that comes out
non-finite is never sent.

Lost joint states: after ``state_timeout_s`` without a valid state (steady clock), the
gravity torque at the last measured q for ``hold_gravity_s``, then zero once, then silence,
so that the arm's brakes engage; when valid states return the goal is dropped and the
reference restarts from the measured state. The default timeout, 0.5 s, is generous for
desktops where a loaded machine stalls processes for a few hundred ms; on a real-time host
10-20 servo periods are the usual choice.

QoS: ``joint_states`` is subscribed as ``state_qos`` says (:func:`contract.stream_qos`):
``best_effort`` depth 1 (the newest state) in real time, ``reliable`` depth 10 in lockstep.
``dynamics_terms`` (its task blocks with it) is always reliable (:func:`contract.terms_qos`):
depth 1 in real time (the newest set, never lost), depth 10 in lockstep.
"""

from __future__ import annotations

import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Inertia, PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from puma560_control.nodes.node_params import RuntimeParameters, declare_parameters
from puma560_control.nodes.runner import run
from puma560_control.nodes.scheduling import Scheduling
from puma560_control.nodes.servo_params import PARAMS, planning, servo_config
from puma560_control.servo.loop_stats import LoopStats
from puma560_control.servo.model_source import ModelSource, payload_from_inertia
from puma560_control.servo.servo_core import Log, ServoCore, points_of
from puma560_control.servo.state_input import Decimator
from puma560_control.wire.cdr import read_joint_state, read_pose_stamped
from puma560_control.wire.contract import (
    CARTESIAN_ERROR_BLOCKS,
    DIAGNOSTICS,
    DIAGNOSTICS_QOS,
    DYNAMICS_TERMS,
    EFFORT_COMMANDS,
    GOAL_QOS,
    JOINT_STATES,
    JOINT_TRAJECTORY,
    LATCHED_QOS,
    PAYLOAD,
    PLAN_BLOCKS,
    POSE_QOS,
    SERVO_CARTESIAN_ERROR,
    SERVO_ERROR,
    SERVO_NODE,
    SERVO_PLAN,
    SERVO_REFERENCE,
    STREAM_PUB_QOS,
    TARGET_POSE,
    TASK_TERMS_REQUEST,
    DynamicsTerms,
    Float64ArrayWire,
    JointStateWire,
    LabelledArrayWire,
    TermsReader,
    loop_status,
    stream_qos,
    terms_qos,
    writer_label,
)

__all__ = ['ServoNode', 'main', 'PARAMS']

SWITCH_INTERVAL_S = 2e-4  # the interpreter's GIL switch interval with a planning thread [s]


class ServoNode(Node):
    """The servo's ROS shell (module docstring); the servo itself is ``self.core``."""

    def __init__(self, **kwargs):
        super().__init__(SERVO_NODE, **kwargs)
        p = declare_parameters(self, PARAMS)
        self.names = p['joint_names']
        self.period = 1.0 / p['rate_hz']
        config = servo_config(p, self._sim_time())
        logger = self.get_logger()
        self.core = ServoCore(config, Log(logger.info, logger.warn, logger.error), time.monotonic)
        self.by_state = p['trigger'] == 'joint_state'
        self.loop = LoopStats(self.period, extras=('terms_age', 'command'))
        self._wire = JointStateWire(self.names)  # names_blob for the fast reader; ~/ messages
        self._warm_up()
        # effort_commands name their writer (one writer of the arm's commands: contract)
        self._cmd_wire = Float64ArrayWire(6, writer_label(self.get_fully_qualified_name()))
        self._observe = (Decimator(1.0 / p['observation_rate_hz'])
                         if p['observation_rate_hz'] > 0 else None)  # fmt: skip
        self._err_sq, self._err_n = np.zeros(6), 0
        self._cerr_sq, self._cerr_n = np.zeros(2), 0  # position [m^2], orientation [rad^2]
        self._cerr_wire = LabelledArrayWire(CARTESIAN_ERROR_BLOCKS)
        self._cerr_data = np.zeros(self._cerr_wire.size)
        self.cartesian_error_published = 0  # ~/cartesian_error messages sent (observers, tests)

        self.cmd_pub = self.create_publisher(Float64MultiArray, EFFORT_COMMANDS, STREAM_PUB_QOS)
        self.ref_pub = self.create_publisher(JointState, SERVO_REFERENCE, STREAM_PUB_QOS)
        self.err_pub = self.create_publisher(JointState, SERVO_ERROR, STREAM_PUB_QOS)
        self.cerr_pub = self.create_publisher(Float64MultiArray, SERVO_CARTESIAN_ERROR,
                                              STREAM_PUB_QOS)  # fmt: skip
        self.plan_pub = self.create_publisher(Float64MultiArray, SERVO_PLAN, LATCHED_QOS)
        self._plan_wire = LabelledArrayWire(PLAN_BLOCKS)
        self._plan_published = 0  # the core's plan_seq last published on ~/plan
        self.diag_pub = (self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
                         if p['diagnostics_period_s'] > 0 else None)  # fmt: skip
        qos = stream_qos(p['state_qos'])
        self.state_sub = self.create_subscription(JointState, JOINT_STATES, self._on_state, qos,
                                                  raw=True)  # fmt: skip
        self._terms_reader = TermsReader()
        self.terms_sub = self.create_subscription(Float64MultiArray, DYNAMICS_TERMS,
                                                  self._on_terms, terms_qos(p['state_qos']),
                                                  raw=True)  # fmt: skip
        self.task_always = not p['task_terms_on_demand']
        self.task_request_pub = self.create_publisher(Bool, TASK_TERMS_REQUEST, LATCHED_QOS)
        self._task_requested: bool | None = None
        self._request_task_terms()
        self.create_subscription(JointTrajectory, JOINT_TRAJECTORY, self._on_goal, GOAL_QOS)
        self.source = ModelSource(p['variant'], p['constants'], p['max_payload_kg'])
        self.create_subscription(Inertia, PAYLOAD, self._on_payload, LATCHED_QOS)
        self.create_subscription(PoseStamped, TARGET_POSE, self._on_pose, POSE_QOS,
                                 raw=True)  # read on the loop thread: wire.cdr
        self.create_service(Trigger, '~/hold', self._on_hold)
        if not self.by_state:
            self.create_timer(self.period, self._on_timer)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._servo_timers = {}
        self._set_timers(p)
        self.params = RuntimeParameters(self, PARAMS, p, self._prepare_parameters,
                                        self._apply_parameters, logger.info)  # fmt: skip
        self.scheduling = Scheduling.of(p)  # applied by the runner (:mod:`scheduling`)
        self._planner: threading.Thread | None = None
        self.planning = planning(p['planning'], self._sim_time())
        if self.core.deferred:
            # A thread waiting for the GIL takes it from a running one after the switch
            # interval (5 ms by default): the period's thread must not wait that long while
            # the planner computes.
            sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
            self._planner = threading.Thread(target=self._plan_loop, name='servo_planner',
                                             daemon=True)  # fmt: skip
            self._planner.start()
        logger.info(f'servo_node: {self.core.law!r}, {self.core.dac!r}, local_model '
                    f'{self.core.local_model}, {p["rate_hz"]:g} Hz ({p["trigger"]}); '
                    f'Cartesian targets: {self.core.tracking}, tool_offset '
                    f'{np.asarray(p["tool_offset"]).tolist()}')  # fmt: skip

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the state's fast reader before the first
        state, on a state in the node's own form (the core warmed everything its periods
        call when it was built): on a cold cache the first state's callback would otherwise
        compile for seconds, so that the first command comes late (in lockstep: after the
        arm's wait for it ran out, and the run is another run)."""
        z = np.zeros(6)
        read_joint_state(np.frombuffer(self._wire.encode(0, z, z, z), dtype=np.uint8),
                         self._wire.names_blob, np.empty(6), np.empty(6))  # fmt: skip

    def _sim_time(self) -> bool:
        return bool(self.get_parameter('use_sim_time').value)

    def _plan_loop(self) -> None:
        """The planning thread (``planning: thread`` or ``process``): plans requests until
        destroyed; with ``process`` it starts the planning process first, and ends it."""
        h = self.core.handover
        try:
            if self.planning == 'process' and not h.closed:
                self.core.start_worker()
            self._plan_requests(h)
        finally:
            self.core.close_worker()

    def _plan_requests(self, h) -> None:
        while not h.closed:
            try:
                self.core.plan_next(0.5)
            except Exception as exc:  # noqa: BLE001 - the thread must not die silently
                self.get_logger().error(f'planning thread: {type(exc).__name__}: {exc}')
                h.settle()
                h.finish()

    def destroy_node(self):
        self.core.handover.close()
        if self._planner is not None:
            self._planner.join(10.0)  # a planning process starting: its warm-up first
        return super().destroy_node()

    # -- run-time parameters (node_params.RuntimeParameters) ----------------------------
    def _set_timers(self, p: dict) -> None:
        """(Re)create the watchdog, status-log and diagnostics timers for the values p."""
        for timer in self._servo_timers.values():
            self.destroy_timer(timer)
        watch = min(p['state_timeout_s'] / 2.0, 0.01)
        t = self._servo_timers = {
            'watch': self.create_timer(watch, self._watch_states, clock=self._steady)}
        if p['log_period_s'] > 0:
            t['log'] = self.create_timer(p['log_period_s'], self._log_status)
        if p['diagnostics_period_s'] > 0:
            if self.diag_pub is None:
                self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                      DIAGNOSTICS_QOS)  # fmt: skip
            t['diagnostics'] = self.create_timer(p['diagnostics_period_s'],
                                                 self._publish_diagnostics, clock=self._steady)

    def _prepare_parameters(self, p: dict) -> ServoCore:
        """A candidate set of values: the core it configures (ServoCore validates the law,
        the gains, the limits and thresholds), or ValueError naming what is wrong."""
        m = self.source.payload[0]
        if m > p['max_payload_kg']:
            raise ValueError(f'servo_node.max_payload_kg: below the payload in use ({m:g} kg), '
                             f'got {p["max_payload_kg"]:g}')  # fmt: skip
        try:
            return ServoCore(servo_config(p, self._sim_time()), self.core.log, self.core.clock)
        except ValueError as exc:
            msg = str(exc)
            raise ValueError(msg if msg.startswith('servo_node.') else f'servo_node: {msg}') \
                from None

    def _apply_parameters(self, core: ServoCore, changed: dict) -> None:
        """Between two periods: the new configuration in place."""
        self.core.adopt(core)
        p = {**self.params.values, **changed}
        self.source.max_payload_kg = p['max_payload_kg']
        if 'observation_rate_hz' in changed:
            rate = p['observation_rate_hz']
            self._observe = Decimator(1.0 / rate) if rate > 0 else None
        if {'state_timeout_s', 'log_period_s', 'diagnostics_period_s'} & set(changed):
            self._set_timers(p)

    # -- inputs ------------------------------------------------------------------------
    def _on_state(self, raw: bytes) -> None:
        start = time.perf_counter()
        q, qd = np.empty(6), np.empty(6)  # kept by the core (the record, the reference)
        ns = read_joint_state(np.frombuffer(raw, dtype=np.uint8), self._wire.names_blob, q, qd)
        if ns >= 0:
            ok = self.core.accept_state_values(q, qd, ns)
        else:  # not in the arm's own form: the complete checks (and their reasons)
            ok = self.core.accept_state(deserialize_message(raw, JointState))
        if ok and self.by_state and self.core.due():
            self._period(start)

    def update_in_process(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int
                          ) -> np.ndarray | None:  # fmt: skip
        """The arm's read -> update -> write in one process (:class:`contract.Controller`):
        q (6,) [rad], qd (6,) [rad/s] (kept: pass fresh arrays), the stamp [ns]; returns
        the command (6,) [N m] (a new array), or None when there is none this period."""
        start = time.perf_counter()
        if not self.core.accept_state_values(q, qd, stamp_ns) or not self.core.due():
            return None
        command = self._period(start)
        return None if command is None else command.copy()

    def take_in_process(self, state: bool, terms: bool) -> None:
        """In a container: states (from the arm) and/or terms (from the configuration node)
        arrive by direct calls, so their subscriptions go (no sample is taken twice)."""
        if state and self.state_sub is not None:
            self.destroy_subscription(self.state_sub)
            self.state_sub = None
        if terms and self.terms_sub is not None:
            self.destroy_subscription(self.terms_sub)
            self.terms_sub = None
        how = 'direct' if terms else 'topic'
        self.get_logger().info(f'in process: joint states {"direct" if state else "topic"}, '
                               f'dynamics_terms {how}')

    def _on_terms(self, raw: bytes) -> None:
        data = self._terms_reader.read(raw)
        if data is not None:
            self.core.accept_terms_data(data)
        else:  # not in an expected layout: the complete checks (and their reasons)
            self.core.accept_terms(deserialize_message(raw, Float64MultiArray))

    def take_terms(self, terms: DynamicsTerms) -> None:
        """The configuration node's terms in one process (:class:`contract.TermsListener`),
        with its task terms in ``terms.task``."""
        self.core.take_terms(terms)

    def wants_task_terms(self) -> bool:
        """Whether the configuration node should compute and send task terms: while a
        Cartesian target is pending or active (``task_terms_on_demand``), else always."""
        return self.task_always or self.core.wants_task_terms()

    def _request_task_terms(self) -> None:
        """Publish ``task_terms_request`` (latched) when :meth:`wants_task_terms` changed."""
        want = self.wants_task_terms()
        if want != self._task_requested:
            self._task_requested = want
            self.task_request_pub.publish(Bool(data=want))

    def _on_goal(self, msg: JointTrajectory) -> None:
        self.core.accept_goal(msg.joint_names, points_of(msg.points))

    def _on_payload(self, msg: Inertia) -> None:
        """A load on link 6 (geometry_msgs/Inertia): the local model (the stale-terms and
        non-finite fallbacks, the gravity hold) with it from now on; the received terms
        carry it once dynamics_node has it too."""
        try:
            model = self.source.with_payload(*payload_from_inertia(msg))
        except ValueError as exc:
            self.core.rejections.reject('payload', str(exc), '; keeping the current model')
            return
        self.core.set_model(model)
        m, z, _, _ = self.source.payload
        self.get_logger().info(f'payload {m:g} kg at z6 = {z:g} m: {model!r}')

    def _on_pose(self, raw: bytes) -> None:
        """A target_pose, read from its bytes on the loop's thread (wire.cdr.read_pose_stamped;
        the complete deserialisation for any other form)."""
        fast = read_pose_stamped(raw)
        if fast is None:
            msg = deserialize_message(raw, PoseStamped)
            fast = msg.header.frame_id, msg.pose.position, msg.pose.orientation
        frame, position, orientation = fast
        self.core.accept_pose(position, orientation, frame)
        self._request_task_terms()

    def _on_hold(self, _request, response):
        """``~/hold`` (std_srvs/Trigger): stop the active motion, jerk-limited, and hold
        (:meth:`ServoCore.hold`); the answer says where."""
        try:
            q, duration = self.core.hold()
        except ValueError as exc:
            response.success, response.message = False, f'not holding: {exc}'
            return response
        response.success = True
        response.message = (f'holding at {np.round(np.rad2deg(q), 3).tolist()} deg (joints '
                            f'1..6) after a jerk-limited stop of {duration:.3f} s')
        return response

    # -- the period --------------------------------------------------------------------
    def _on_timer(self) -> None:
        self._period(time.perf_counter())

    def _period(self, start: float) -> np.ndarray | None:
        if self.params.pending is not None:  # a parameter change, at the period boundary
            self.params.apply_pending()
        command = self.core.step()
        if command is None:
            self.loop.reset_gap()
            self.core.after_period()
            return None
        self._publish_command(command)
        self.loop.extra('command', time.perf_counter() - start)
        # off the critical path: the command is out
        core = self.core
        q, ref = core.state.q, core.ref
        e = ref[0] - q
        self._err_sq += e * e
        self._err_n += 1
        if core.terms is not None and not core.local_model:
            self.loop.extra('terms_age', core.state.stamp - core.terms.stamp)
        operational = core.cartesian and core.tracking == 'operational'
        if operational:
            ce = core.cartesian_error
            self._cerr_sq += (ce[0:3] @ ce[0:3], ce[3:6] @ ce[3:6])
            self._cerr_n += 1
        if self._observe is not None and self._observe.due(core.state.stamp):
            self._publish_observation(e, command)
            if operational and core.task_used is not None \
                    and self.cerr_pub.get_subscription_count():  # fmt: skip
                d = self._cerr_data
                d[:12] = core.cartesian_error
                d[12:15] = core.task_used.measures
                d[15] = core.task_used.damping
                self.cerr_pub.publish(self._cerr_wire.encode(d))
                self.cartesian_error_published += 1
        if self._task_requested != (self.task_always or core.wants_task_terms()):
            self._request_task_terms()
        if core.plan_seq != self._plan_published:
            self._publish_plan()
        self.loop.tick(start, time.perf_counter())  # the period's work, observation included
        self.core.after_period()  # the planning thread's window (PlanHandover.await_window)
        return command

    def _publish_observation(self, e: np.ndarray, command: np.ndarray) -> None:
        core = self.core
        ns = core.state.stamp_ns
        ref = core.ref
        if self.ref_pub.get_subscription_count():
            self.ref_pub.publish(self._wire.encode(ns, ref[0], ref[1], ref[2]))
        if self.err_pub.get_subscription_count():
            self.err_pub.publish(self._wire.encode(ns, e, ref[1] - core.state.qd, command))

    def _publish_plan(self) -> None:
        """~/plan (latched): the reference taken last, its start and end [s]."""
        info = self.core.plan_info
        self._plan_published = info[0]
        self.plan_pub.publish(self._plan_wire.encode(np.array(info, dtype=float)))

    def _publish_command(self, command) -> None:
        self.cmd_pub.publish(self._cmd_wire.encode(command))

    # -- watchdog, status, diagnostics ---------------------------------------------------
    def _watch_states(self) -> None:
        if self.params.pending is not None and not self.core.state.valid:
            self.params.apply_pending()  # no periods run (no states yet): apply here
        command = self.core.watch()
        if command is not None:
            self._publish_command(command)

    def _log_status(self) -> None:
        self.get_logger().info(self.core.status_line())

    def _publish_diagnostics(self) -> None:
        summary = self.loop.summary(time.perf_counter())
        n = self._err_n
        rms = np.sqrt(self._err_sq / n) if n else np.full(6, np.nan)
        self._err_sq, self._err_n = np.zeros(6), 0
        s = self.core.stats
        cn = self._cerr_n
        crms = np.sqrt(self._cerr_sq / cn) if cn else np.full(2, np.nan)
        self._cerr_sq, self._cerr_n = np.zeros(2), 0
        values = {'tracking_rms_rad': float(np.sqrt(np.mean(rms**2))),
                  'tracking_rms_per_joint_rad': ' '.join(f'{x:.4g}' for x in rms),
                  'local_evaluations': s['local_evaluations'], 'stale_events': s['stale_events'],
                  'rejected_states': s['rejected_states'], 'saturated': s['saturated'],
                  'goals': s['goals'], 'reference': 'cartesian' if self.core.cartesian
                  else 'joint', 'cartesian_rms_m': float(crms[0]),
                  'cartesian_rms_rad': float(crms[1]),
                  'task_local_evaluations': s['task_local_evaluations'],
                  'task_stale_events': s['task_stale_events'], 'poses': s['poses']}  # fmt: skip
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [loop_status(f'{self.get_name()}: loop', summary, 1.0 / self.period,
                                  values)]  # fmt: skip
        self.diag_pub.publish(msg)


def main(args=None) -> int:
    return run(ServoNode, args)


if __name__ == '__main__':
    sys.exit(main())
