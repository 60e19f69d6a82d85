"""
The viewer's ROS side, thin: subscriptions turn messages into arrays for the
:class:`~.scene.ViewerScene`, the page's actions leave as messages; a timer draws at
``draw_hz`` (<= 60 Hz), whatever rate the streams arrive at.

Subscribed (names and QoS from :mod:`puma560_control.wire.contract`): ``robot_description``
(latched), ``joint_states/decimated`` (best effort: the newest state; never the 1 kHz
``joint_states``), ``/<servo>/reference`` (the ghost), ``/<servo>/error`` (tracking error and
the commanded torque, at the servo's observation rate, 250 Hz: the decimated command;
``effort_commands`` is the 1 kHz stream and is not read), ``target_pose``, ``/diagnostics``
and ``/rosout`` (the servo's verdicts on goals and targets). Published: ``target_pose`` (a
gizmo release) and ``joint_trajectory`` (send, and hold without the servo's hold service).

The three 250 Hz streams are not on the executor: their subscriptions belong to a second
node, ``<name>_streams``, which no executor spins, and the draw timer drains their queues
(``take``) at ``draw_hz``: one wake-up per draw instead of 750 callbacks a second
(docs/VISUALIZE.md, "Cost").
The state and the reference keep the newest message (depth 1); the error keeps its queue
(depth 16, best effort), of which the plots take one sample per ``TimeWindow.min_dt``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from puma560_control.wire.cdr import read_joint_state
from puma560_control.wire.contract import (
    DIAGNOSTICS,
    DIAGNOSTICS_QOS,
    GOAL_QOS,
    JOINT_NAMES,
    JOINT_STATES_DECIMATED,
    JOINT_TRAJECTORY,
    LATCHED_QOS,
    POSE_QOS,
    ROBOT_DESCRIPTION,
    SERVO_NODE,
    TARGET_POSE,
    JointStateWire,
    pose_msg,
    stream_qos,
    trajectory_msg,
)

__all__ = ['ViewerNode', 'VERDICTS']

# the servo's log lines about what it was sent (servo_core, validation.RejectionLog)
VERDICTS = ('target_pose rejected', 'target_pose accepted', 'goal rejected', 'goal accepted')


# ~/error: a queue between two draws (250 Hz / 30 Hz), best effort: a plot misses nothing
# by a lost sample, and the reader then sends no acknowledgements
ERROR_QOS = QoSProfile(depth=16, reliability=ReliabilityPolicy.BEST_EFFORT)


def _level(level) -> int:
    return level[0] if isinstance(level, bytes | bytearray) else int(level)


def _unspun(_msg) -> None:
    """The callback of a polled subscription: never called (its node is not spun)."""


def _seconds(stamp) -> float:
    """A builtin_interfaces/Time as seconds."""
    return stamp.sec + stamp.nanosec * 1e-9

class ViewerNode(Node):
    """
    The viewer's node: feeds ``scene`` (a :class:`~.scene.ViewerScene` in 'live' mode) and
    sets its callbacks. ``servo``: the servo node's name; ``draw_hz``: drawing rate
    (<= 60); ``hold_time_s``: the duration of the hold goal sent when the servo offers no
    ``~/hold`` service.
    """

    def __init__(self, scene, servo: str = SERVO_NODE, draw_hz: float = 30.0,
                 hold_time_s: float = 0.5, node_name: str = 'viewer', **kw):  # fmt: skip
        super().__init__(node_name, **kw)
        if not 0 < draw_hz <= 60:
            raise ValueError(f'draw_hz must be in (0, 60] Hz, got {draw_hz}')
        self.scene, self.servo = scene, servo.strip('/')
        self.hold_time = hold_time_s
        self.received = {'state': 0, 'reference': 0, 'error': 0, 'diagnostics': 0}
        self._q, self._qd = np.empty(6), np.empty(6)
        self._blob = JointStateWire(JOINT_NAMES).names_blob
        self._names = list(JOINT_NAMES)
        self._started = time.time()
        best = stream_qos('best_effort')
        self.create_subscription(String, ROBOT_DESCRIPTION, self._on_description, LATCHED_QOS)
        # the streams: polled by the draw timer from a node no executor spins (module doc)
        self.streams = Node(f'{node_name}_streams', context=self.context,
                            namespace=self.get_namespace())  # fmt: skip
        sub = self.streams.create_subscription
        self._polled = [  # (subscription, handler, every message or the newest only)
            (sub(JointState, JOINT_STATES_DECIMATED, _unspun, best, raw=True), self._on_state,
             False),
            (sub(JointState, f'/{self.servo}/reference', _unspun, best, raw=True),
             self._on_reference, False),
            (sub(JointState, f'/{self.servo}/error', _unspun, ERROR_QOS, raw=True),
             self._on_error, True)]  # fmt: skip
        self._error_t = -math.inf  # stamp of the last ~/error sample kept [s]
        self._min_dt = scene.errors.min_dt
        self.create_subscription(PoseStamped, TARGET_POSE, self._on_target, POSE_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 DIAGNOSTICS_QOS)  # fmt: skip
        self.create_subscription(Log, '/rosout', self._on_log,
                                 QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE))
        self.pose_pub = self.create_publisher(PoseStamped, TARGET_POSE, POSE_QOS)
        self.goal_pub = self.create_publisher(JointTrajectory, JOINT_TRAJECTORY, GOAL_QOS)
        self.hold_client = self.create_client(Trigger, f'/{self.servo}/hold')
        scene.on_target, scene.on_joint_goal, scene.on_hold = (
            self.publish_target, self.publish_joint_goal, self.hold)
        self.create_timer(1.0 / draw_hz, self.tick)

    def tick(self) -> None:
        """The draw timer: take what the streams queued since the last tick, then draw."""
        for sub, handler, every in self._polled:
            data = None
            with sub.handle:
                while (m := sub.handle.take_message(sub.msg_type, True)) is not None:
                    data = m[0]
                    if every:
                        handler(data)
            if not every and data is not None:
                handler(data)
        self.scene.draw()

    def destroy_node(self) -> None:
        self.streams.destroy_node()
        super().destroy_node()

    # -- in --------------------------------------------------------------------------------
    def _joint_state(self, data: bytes):
        """(q, qd, effort or None, stamp [s]) of a serialized JointState of the arm's joints,
        or None (logged, throttled) if it is not one."""
        stamp = read_joint_state(np.frombuffer(data, np.uint8), self._blob, self._q, self._qd)
        if stamp >= 0:
            return self._q, self._qd, None, stamp * 1e-9
        try:
            msg = deserialize_message(data, JointState)
            order = [list(msg.name).index(n) for n in self._names]
            q = np.asarray(msg.position, dtype=float)[order]
            eff = np.asarray(msg.effort, dtype=float)
            eff = eff[order] if eff.size == len(self._names) else None
            return q, np.zeros(6), eff, _seconds(msg.header.stamp)
        except (ValueError, IndexError, TypeError) as exc:
            self.get_logger().warn(f'ignoring a joint state: {exc}', throttle_duration_sec=5.0)
            return None

    def _on_description(self, msg) -> None:
        err = self.scene.set_description(msg.data)
        if err:
            self.get_logger().error(err)
        else:
            self.get_logger().info(f'arm from {self.scene.arm_label}')

    def _on_state(self, data: bytes) -> None:
        js = self._joint_state(data)
        if js is not None:
            self.received['state'] += 1
            self.scene.set_state(js[0], js[3])

    def _on_reference(self, data: bytes) -> None:
        js = self._joint_state(data)
        if js is not None:
            self.received['reference'] += 1
            self.scene.set_reference(js[0])

    def _on_error(self, data: bytes) -> None:
        # the stamp from the fast reader; a sample the plots would drop (closer than their
        # resolution to the last one kept) costs no more. The effort (the commanded torque)
        # is not on the fast path: the complete reader for the samples kept
        js = self._joint_state(data)
        if js is not None and 0 <= js[3] - self._error_t < self._min_dt:
            return  # as TimeWindow.add would
        try:
            msg = deserialize_message(data, JointState)
            order = [list(msg.name).index(n) for n in self._names]
            e = np.asarray(msg.position, dtype=float)[order]
            tau = np.asarray(msg.effort, dtype=float)[order]
        except (ValueError, IndexError, TypeError) as exc:
            self.get_logger().warn(f'ignoring a ~/error message: {exc}',
                                   throttle_duration_sec=5.0)  # fmt: skip
            return
        self.received['error'] += 1
        self._error_t = js[3] if js is not None else _seconds(msg.header.stamp)
        self.scene.add_observation(self._error_t, e, tau)

    def _on_target(self, msg) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        self.scene.set_target((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))

    def _on_diagnostics(self, msg) -> None:
        self.received['diagnostics'] += 1
        now = time.monotonic()
        for s in msg.status:
            self.scene.set_health(s.name, _level(s.level), s.message,
                                  {kv.key: kv.value for kv in s.values}, now)  # fmt: skip

    def _on_log(self, msg) -> None:
        if not msg.name.endswith(self.servo) or not msg.msg.startswith(VERDICTS):
            return
        if msg.stamp.sec + 1e-9 * msg.stamp.nanosec < self._started - 1.0:
            return
        rejected = 'rejected' in msg.msg.split(':', 1)[0]
        self.scene.message(f'{self.servo}: {msg.msg}', 'error' if rejected else 'ok')

    # -- out ---------------------------------------------------------------------------------
    def publish_target(self, position, orientation_xyzw) -> None:
        """One geometry_msgs/PoseStamped on target_pose, in base_link."""
        self.pose_pub.publish(pose_msg(position, orientation_xyzw))

    def publish_joint_goal(self, q, duration: float) -> None:
        self.goal_pub.publish(trajectory_msg([q], [duration]))

    def hold(self) -> None:
        """The servo's ~/hold service if it offers one; otherwise a goal at the measured
        state, reached in hold_time_s."""
        if self.hold_client.service_is_ready():
            future = self.hold_client.call_async(Trigger.Request())

            def done(f):
                r = f.result()
                kind = 'ok' if r is not None and r.success else 'error'
                self.scene.message(f'hold: {r.message if r is not None else "no answer"}', kind)

            future.add_done_callback(done)
            self.scene.message(f'hold: called /{self.servo}/hold')
            return
        pose = self.scene.measured()
        if pose is None:
            self.scene.message('hold: no joint state yet', 'error')
            return
        self.publish_joint_goal(pose, self.hold_time)
        self.scene.message(f'hold: no /{self.servo}/hold service; sent a goal at the measured '
                           f'state in {self.hold_time:g} s')  # fmt: skip
