"""
``dynamics_node``: the configuration-dependent terms A(q), B(q), C(q), g(q) at a slow rate.

The decomposition of the paper's section 3 and Table 2: configuration changes more slowly
than velocity and acceleration, so the terms that depend only on q are computed at
``rate_hz`` (default 250, once per four servo periods) while the servo multiplies them by the
velocities and accelerations at its own, faster rate.

Subscribes ``joint_states/decimated`` (arm_sim's every-``decimation``-th state: the node is
not woken at the servo's rate for states it would not use; remap it to ``joint_states`` for
an arm that publishes only that), names in any order, mapped. A bad state (NaN/inf, wrong
lengths, missing, duplicate or unknown names, a stamp going backwards) is rejected with a
log throttled per reason and changes nothing: the terms keep being computed at the last
valid state. A stream that goes backwards after ``state_timeout_s`` without a valid state is
taken as restarted (as the servo does).
Subscribes ``payload`` (geometry_msgs/Inertia, latched): a load on link 6, its centre of
gravity on z6 (the appendix's way of representing one), added to the start-up constants
(:mod:`model_source`; mass 0 removes it).
Publishes ``dynamics_terms`` (std_msgs/Float64MultiArray, layout in
:mod:`puma560_control.wire.terms_msg`: the terms with the configuration and the stamp of the
joint state they were computed at), reliable, depth 1 (the servo subscribes it reliable,
:func:`contract.terms_qos`).

With ``task_terms: true`` (the default) the same message carries, while the servo asks for
them (latched std_msgs/Bool ``task_terms_request``: from a Cartesian target's arrival while a
Cartesian reference is pending or active, or always; joint-space control pays nothing for
them), the task blocks of :mod:`puma560_control.wire.task_terms`: the configuration-only
terms of operational-space control of the tool frame (``tool_offset`` in frame 6), computed
from the same A(q) of the same explicit model (:func:`puma560_dynamics.operational.task_terms`:
the geometric Jacobian J, the damped Lambda_delta = (J A^-1 J^T + delta^2 N)^-1 with delta^2
from ``damping_onset`` and ``max_damping``, Jbar = A^-1 J^T Lambda_delta, the quadratic form
D, E of Jd qd, the singularity measures and delta^2), and the tool offset and damping
schedule they were computed for. They are what the servo needs besides B, C, g to run
Khatib's law at its own rate (docs/OPERATIONAL_SPACE.md); ``tool_offset``, ``damping_onset``
and ``max_damping`` must equal servo_node's, which checks the carried ones against its own.

Triggers (parameter ``trigger``): ``joint_state`` (default) evaluates on the arrival of the
first joint state whose stamp reaches the next multiple of 1 / ``rate_hz``, so the terms are
as fresh as the states (and in lockstep simulation the configurations used are exactly
determined by the simulated time); ``timer`` evaluates on a timer at ``rate_hz`` (ROS time,
so simulated time with ``use_sim_time``) at the latest state. In a container with arm_sim
the arm hands the decimated states over directly (:meth:`DynamicsNode.on_state_in_process`),
and with servo_node too, the terms go to the servo directly; the topics are still published
for observers (the task terms travel with the terms, :class:`terms_msg.DynamicsTerms`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Inertia
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray

from puma560_control.nodes.node_params import (
    CONSTANTS,
    DAMPING_ONSET_PARAM,
    DIAGNOSTICS_PERIOD,
    JOINT_NAMES_PARAM,
    MAX_DAMPING_PARAM,
    MAX_PAYLOAD,
    STATE_QOS,
    TOOL_OFFSET,
    VARIANT,
    Param,
    RuntimeParameters,
    declare_parameters,
    one_of,
    positive,
    scheduling_params,
)
from puma560_control.nodes.runner import run
from puma560_control.nodes.scheduling import Scheduling
from puma560_control.servo.cartesian_trajectory import tool_transform
from puma560_control.servo.loop_stats import LoopStats
from puma560_control.servo.model_source import ModelSource, payload_from_inertia
from puma560_control.servo.state_input import Decimator, JointStateInput
from puma560_control.servo.validation import RejectionLog
from puma560_control.wire.cdr import read_joint_state
from puma560_control.wire.contract import (
    BLOCKS,
    DIAGNOSTICS,
    DIAGNOSTICS_QOS,
    DYNAMICS_NODE,
    DYNAMICS_TERMS,
    JOINT_STATES_DECIMATED,
    LATCHED_QOS,
    PAYLOAD,
    STREAM_PUB_QOS,
    TASK_BLOCKS,
    TASK_TERMS_REQUEST,
    DynamicsTerms,
    JointStateWire,
    LabelledArrayWire,
    loop_status,
    stream_qos,
    terms_data,
)
from puma560_control.wire.task_terms import TaskSource
from puma560_dynamics.operational import task_terms
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['DynamicsNode', 'main', 'PARAMS']


PARAMS = [
    Param('rate_hz', 250.0, 'evaluation rate of A, B, C, g [Hz]', 'float', positive),
    VARIANT,
    CONSTANTS,
    Param('trigger', 'joint_state', "'joint_state' or 'timer' (module docstring)", 'str',
          one_of('joint_state', 'timer')),
    JOINT_NAMES_PARAM,
    STATE_QOS,
    Param('state_timeout_s', 0.5, 'no valid joint state for this long (steady clock): a '
          'stream going backwards is taken as restarted [s]', 'float', positive, True),
    DIAGNOSTICS_PERIOD,
    Param('task_terms', True, 'add the task blocks to dynamics_terms while the servo asks '
          '(task_terms_request): the operational-space terms of the tool frame (J, Lambda, '
          'Jbar, Jd qd terms)', 'bool'),
    TOOL_OFFSET,
    DAMPING_ONSET_PARAM,
    MAX_DAMPING_PARAM,
    MAX_PAYLOAD,
    *scheduling_params(),
]  # fmt: skip


class DynamicsNode(Node):
    """Publishes the configuration-dependent terms (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__(DYNAMICS_NODE, **kwargs)
        p = declare_parameters(self, PARAMS)
        self.source = ModelSource(p['variant'], p['constants'], p['max_payload_kg'])
        self.model = self.source.model()
        self.kin = ToolKinematics(tool=tool_transform(p['tool_offset']))
        self.onset = tuple(float(x) for x in p['damping_onset'])
        self.max_damping = p['max_damping']
        self.with_task_terms = p['task_terms']
        self.task_source = TaskSource.of(self.kin.tool, self.onset, self.max_damping)
        self._source_values = self.task_source.values()
        self.task_requested = False  # the latest task_terms_request
        self.task_published = 0
        self.period = 1.0 / p['rate_hz']
        self.state = JointStateInput(p['joint_names'], restart_after_s=p['state_timeout_s'])
        self.rejections = RejectionLog(self.get_logger().warn)
        self.published = 0
        self.schedule = Decimator(self.period)
        self.loop = LoopStats(self.period)
        self._wire = JointStateWire(p['joint_names'])
        self._listener: Callable[[DynamicsTerms], None] | None = None
        self._listener_wants_task: Callable[[], bool] | None = None
        self._last_stamp: float | None = None
        self._slow_run, self._slow_warned = 0, False
        self.pub = self.create_publisher(Float64MultiArray, DYNAMICS_TERMS, STREAM_PUB_QOS)
        self._terms_wire = LabelledArrayWire(BLOCKS)  # dynamics_terms, serialized once
        self._task_wire = LabelledArrayWire(TASK_BLOCKS)  # the same, with the task blocks
        if self.with_task_terms:
            self.create_subscription(Bool, TASK_TERMS_REQUEST, self._on_task_request,
                                     LATCHED_QOS)  # fmt: skip
        self.diag_pub = (self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
                         if p['diagnostics_period_s'] > 0 else None)  # fmt: skip
        self.by_state = p['trigger'] == 'joint_state'
        self.state_sub = self.create_subscription(JointState, JOINT_STATES_DECIMATED,
                                                  self._on_state, stream_qos(p['state_qos']),
                                                  raw=True)  # fmt: skip
        self.create_subscription(Inertia, PAYLOAD, self._on_payload, LATCHED_QOS)
        if not self.by_state:
            self.create_timer(self.period, self._on_timer)
        self._diag_timer = None
        self._set_diagnostics(p['diagnostics_period_s'])
        # Its dynamic parameters are read between evaluations only, so a change is applied
        # in the callback (the executor runs it between two evaluations).
        self.params = RuntimeParameters(self, PARAMS, p, self._prepare_parameters,
                                        self._apply_parameters, self.get_logger().info,
                                        immediate=True)  # fmt: skip
        A0 = self.model.terms(np.zeros(6))[0]  # compile before the first period
        z = np.zeros(6)  # and the state's fast reader, on a state in the node's own form
        read_joint_state(np.frombuffer(self._wire.encode(0, z, z, z), dtype=np.uint8),
                         self._wire.names_blob, np.empty(6), np.empty(6))  # fmt: skip
        if self.with_task_terms:
            task_terms(self.kin, A0, np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0]), self.onset,
                       self.max_damping)  # fmt: skip
        self.scheduling = Scheduling.of(p)  # applied by the runner (:mod:`scheduling`)
        task = 'on' if self.with_task_terms else 'off'
        self.get_logger().info(f'dynamics_node: {self.model!r} at {p["rate_hz"]:g} Hz '
                               f'({p["trigger"]}); task_terms {task}')  # fmt: skip

    def _set_diagnostics(self, period: float) -> None:
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = None
        if period > 0:
            if self.diag_pub is None:
                self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                      DIAGNOSTICS_QOS)  # fmt: skip
            self._diag_timer = self.create_timer(period, self._publish_diagnostics,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _prepare_parameters(self, p: dict) -> None:
        m = self.source.payload[0]
        if m > p['max_payload_kg']:
            raise ValueError(f'dynamics_node.max_payload_kg: below the payload in use '
                             f'({m:g} kg), got {p["max_payload_kg"]:g}')  # fmt: skip

    def _apply_parameters(self, _prepared, changed: dict) -> None:
        if 'state_timeout_s' in changed:
            self.state.restart_after_s = changed['state_timeout_s']
        if 'max_payload_kg' in changed:
            self.source.max_payload_kg = changed['max_payload_kg']
        if 'diagnostics_period_s' in changed:
            self._set_diagnostics(changed['diagnostics_period_s'])

    def _on_state(self, raw: bytes) -> None:
        start = time.perf_counter()
        q, qd = np.empty(6), np.empty(6)
        ns = read_joint_state(np.frombuffer(raw, dtype=np.uint8), self._wire.names_blob, q, qd)
        restarts = self.state.restarts
        if ns >= 0:
            reason = self.state.accept_values(q, qd, ns)
        else:  # not in the arm's own form: the complete checks (and their reasons)
            reason = self.state.accept(deserialize_message(raw, JointState))
        self._after_state(start, restarts, reason)

    def on_state_in_process(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int) -> None:
        """A decimated state from the arm in this process (:class:`contract.StateListener`)."""
        start = time.perf_counter()
        restarts = self.state.restarts
        self._after_state(start, restarts, self.state.accept_values(q, qd, stamp_ns))

    def take_in_process(self) -> None:
        """In a container with the arm: states arrive by direct calls, so the subscription
        goes (no sample is taken twice)."""
        if self.state_sub is not None:
            self.destroy_subscription(self.state_sub)
            self.state_sub = None
        self.get_logger().info('in process: decimated joint states direct')

    def _on_task_request(self, msg: Bool) -> None:
        self.task_requested = bool(msg.data)

    def _wants_task(self) -> bool:
        return self._listener_wants_task is None or self._listener_wants_task()

    def attach_terms_listener(self, listener: Callable[[DynamicsTerms], None],
                              wants_task: Callable[[], bool] | None = None) -> None:  # fmt: skip
        """Hand every new set of terms to ``listener`` (the servo in this process), with
        task terms whenever ``wants_task()`` (default: always)."""
        self._listener = listener
        self._listener_wants_task = wants_task

    def _after_state(self, start: float, restarts: int, reason: str | None) -> None:
        if reason:
            self.rejections.reject('joint_states', reason)
            return
        if self.state.restarts != restarts:
            self.schedule.reset()
            self.get_logger().warn('joint_states: no valid state for '
                                   f'{self.state.restart_after_s:g} s, then an older stamp: '
                                   'taking the stream as restarted')  # fmt: skip
        self._check_input_rate()
        if self.by_state and self.schedule.due(self.state.stamp):
            self._evaluate(start)

    def _check_input_rate(self) -> None:
        """Say once if states come more slowly than rate_hz asks (e.g. an arm decimating
        by more than the configuration rate needs): the terms are then as fresh as the
        states, not as rate_hz says."""
        t, last = self.state.stamp, self._last_stamp
        self._last_stamp = t
        if last is None or self._slow_warned:
            return
        self._slow_run = self._slow_run + 1 if t - last > 1.5 * self.period else 0
        if self._slow_run >= 10:
            self._slow_warned = True
            self.get_logger().warn(f'joint states arrive every {1e3 * (t - last):.1f} ms, '
                                   f'more slowly than rate_hz ({1e3 * self.period:.1f} ms): '
                                   "the terms follow the states' rate (arm_sim decimation?)")

    def _on_payload(self, msg: Inertia) -> None:
        """A load on link 6 (geometry_msgs/Inertia): the model with it from now on."""
        try:
            model = self.source.with_payload(*payload_from_inertia(msg))
        except ValueError as exc:
            self.rejections.reject('payload', str(exc), '; keeping the current model')
            return
        model.terms(np.zeros(6))  # compiled before it is swapped in
        self.model = model
        m, z, _, _ = self.source.payload
        self.get_logger().info(f'payload {m:g} kg at z6 = {z:g} m: {self.model!r}')

    def _on_timer(self) -> None:
        self._evaluate(time.perf_counter())

    def _evaluate(self, start: float) -> None:
        if not self.state.valid:
            return
        q, stamp = self.state.q, self.state.stamp
        A, B, C, g = self.model.terms(q)
        wanted = self._wants_task() if self._listener is not None else self.task_requested
        task = self._task_terms(A, q) if self.with_task_terms and wanted else None
        if task is not None:
            self.task_published += 1
        if self._listener is not None:
            self._listener(DynamicsTerms(stamp, q, A, B, C, g, task,
                                         None if task is None else self._source_values))
            if self.pub.get_subscription_count():  # observers only
                self._publish(A, B, C, g, q, stamp, task)
        else:
            self._publish(A, B, C, g, q, stamp, task)
        self.published += 1
        self.loop.tick(start, time.perf_counter())

    def _task_terms(self, A, q):
        try:
            return task_terms(self.kin, A, q, self.onset, self.max_damping)
        except ValueError as exc:  # max_damping 0 at a singularity
            self.rejections.reject('task_terms', str(exc), '; none published at this state')
            return None

    def _publish(self, A, B, C, g, q, stamp: float, task) -> None:
        wire = self._terms_wire if task is None else self._task_wire
        self.pub.publish(wire.encode(terms_data(A, B, C, g, q, stamp, task, self.task_source)))

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        values = {'rejected_states': self.state.rejected, 'published': self.published,
                  'task_terms_published': self.task_published}
        msg.status = [loop_status(f'{self.get_name()}: loop', self.loop.summary(
            time.perf_counter()), 1.0 / self.period, values)]  # fmt: skip
        self.diag_pub.publish(msg)


def main(args=None) -> int:
    return run(DynamicsNode, args)


if __name__ == '__main__':
    sys.exit(main())
