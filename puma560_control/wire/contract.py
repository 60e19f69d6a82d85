"""
The contract the nodes share: joint and node names, topics, QoS profiles, message layouts
and the builders and fast readers of the two stream messages. Every node, ``send_goal``,
the harness, the container, the demo and the benchmarks import this module; no node module
imports another node module.

Topics (relative names are resolved in the node's namespace; remap as usual with
``--ros-args -r``):

==========================  =========================================  ===================
topic                       type                                       publisher
==========================  =========================================  ===================
``joint_states``            sensor_msgs/JointState (names, q, qd,      arm_sim, every
                            effort = torque applied)                   period
``joint_states/decimated``  the same messages, every ``decimation``-th  arm_sim
``effort_commands``         std_msgs/Float64MultiArray, 6 values [N m] servo_node
``dynamics_terms``          std_msgs/Float64MultiArray (:mod:`terms_msg`; dynamics_node
                            the task blocks of :mod:`task_terms` too
                            while task terms are requested)
``task_terms_request``      std_msgs/Bool, latched: whether the servo  servo_node
                            wants the task blocks (a Cartesian target
                            pending or active, or always)
``~/plan``                  std_msgs/Float64MultiArray                 servo_node
                            (:data:`PLAN_BLOCKS`), latched: the plan
                            swapped in last
``joint_trajectory``        trajectory_msgs/JointTrajectory            send_goal, clients
``target_pose``             geometry_msgs/PoseStamped: the tool frame  send_goal, clients
                            in ``base_link`` (frame 0 of Table A1)
``~/reference``, ``~/error`` sensor_msgs/JointState (servo_node's)     servo_node
``~/cartesian_error``       std_msgs/Float64MultiArray                 servo_node
                            (:data:`CARTESIAN_ERROR_BLOCKS`)
``/diagnostics``            diagnostic_msgs/DiagnosticArray, 1 Hz      every loop
``/clock``                  rosgraph_msgs/Clock (lockstep only)        arm_sim
``robot_description``       std_msgs/String (URDF), latched            arm_sim
``payload``                 geometry_msgs/Inertia, latched             identify, users
==========================  =========================================  ===================

QoS: every stream is *published* reliable, depth 1, which both reliable and best-effort
subscribers match. Subscribers choose (:func:`stream_qos`): ``best_effort`` (depth 1, the
newest sample; the sensor-data choice of robot_state_publisher and RViz for joint_states)
in real time, ``reliable`` (depth 10: every sample in order) in lockstep simulation, where
a lost sample would cost a timeout and a burst of bad messages must not push a valid one
out of the queue before it was checked. Goals are reliable, depth 10, so none is dropped.
``dynamics_terms`` is subscribed reliable whatever ``state_qos`` says (:func:`terms_qos`):
depth 1 in real time (``best_effort`` streams), since each set replaces the previous one and
only the newest matters, and depth 10 in lockstep (``reliable`` streams), for the reason
above. Never best effort: at 250 Hz against a 1 kHz loop a lost set leaves the servo on
terms four periods older, or past ``stale_terms_s`` on its local fallback, and reliable
delivery costs the servo no wait (it never blocks on terms). The task blocks ride in the
same message, so they share its QoS. ``task_terms_request`` and ``~/plan`` are latched (a
late subscriber gets the current value).
``target_pose`` is reliable, depth 1 (:data:`POSE_QOS`): each target replaces the previous
one, so of streamed targets only the newest matters.
"""

from __future__ import annotations

import re
import secrets
from typing import Protocol

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from puma560_control.wire.blocks import blocks_layout
from puma560_control.wire.cdr_layout import STAMP_SEC, joint_state_layout, multiarray_head
from puma560_control.wire.names import BASE_FRAME, JOINT_NAMES  # one home: names.py
from puma560_control.wire.terms_msg import (
    BLOCKS,
    TASK_BLOCKS,
    DynamicsTerms,
    TermsReader,
    check_terms,
    pack_terms,
    terms_data,
    unpack_terms,
)

__all__ = [
    'JOINT_NAMES', 'ARM_SIM', 'DYNAMICS_NODE', 'SERVO_NODE',
    'JOINT_STATES', 'JOINT_STATES_DECIMATED', 'EFFORT_COMMANDS', 'DYNAMICS_TERMS',
    'JOINT_TRAJECTORY', 'SERVO_REFERENCE', 'SERVO_ERROR', 'DIAGNOSTICS', 'CLOCK',
    'ROBOT_DESCRIPTION', 'PAYLOAD', 'TASK_TERMS_REQUEST', 'SERVO_PLAN', 'TARGET_POSE',
    'SERVO_CARTESIAN_ERROR',
    'BASE_FRAME',
    'STREAM_PUB_QOS', 'GOAL_QOS', 'POSE_QOS', 'LATCHED_QOS', 'DIAGNOSTICS_QOS',
    'STREAM_QOS_CHOICES', 'TASK_BLOCKS', 'CARTESIAN_ERROR_BLOCKS', 'PLAN_BLOCKS', 'IDENTITY_TOOL',
    'stream_qos', 'terms_qos', 'trajectory_msg', 'pose_msg', 'JointStateWire',
    'Float64ArrayWire', 'LabelledArrayWire', 'blocks_layout', 'loop_status',
    'ANONYMOUS', 'writer_label', 'writer_identity', 'command_prefix',
    'Controller', 'StateListener', 'TermsListener',
    'BLOCKS', 'DynamicsTerms', 'TermsReader', 'check_terms', 'pack_terms', 'terms_data',
    'unpack_terms',
]  # fmt: skip

ARM_SIM, DYNAMICS_NODE, SERVO_NODE = 'arm_sim', 'dynamics_node', 'servo_node'

JOINT_STATES = 'joint_states'
JOINT_STATES_DECIMATED = 'joint_states/decimated'
EFFORT_COMMANDS = 'effort_commands'
DYNAMICS_TERMS = 'dynamics_terms'
JOINT_TRAJECTORY = 'joint_trajectory'
SERVO_REFERENCE = '~/reference'
SERVO_ERROR = '~/error'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'
ROBOT_DESCRIPTION = 'robot_description'
PAYLOAD = 'payload'  # geometry_msgs/Inertia, latched: the load on link 6 (identify)
TASK_TERMS_REQUEST = 'task_terms_request'  # std_msgs/Bool, latched (servo -> dynamics)
SERVO_PLAN = '~/plan'
TARGET_POSE = 'target_pose'
SERVO_CARTESIAN_ERROR = '~/cartesian_error'
IDENTITY_TOOL = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # tool_offset: position [m], x y z w

# ~/cartesian_error: the servo's task-space error while a Cartesian reference is active.
# e = (p_d - p [m], e_o [rad]) and edot = xd_d - J qd [m/s, rad/s] per axis x y z rx ry rz in
# base_link; the singularity measures (wrist |sin q5|, elbow |cos(q3 + psi)|, shoulder |r| [m])
# and delta^2 of the task terms used.
CARTESIAN_ERROR_BLOCKS = (('e', 6), ('edot', 6), ('measures', 3), ('damping', 1))
# ~/plan: the reference swapped in last, published once per swap (latched). seq: how many
# plans were swapped in so far; cartesian: 1 for a target's plan, 0 for a joint one; start
# and end: the times [s] (joint-state stamps) the plan starts and reaches its end.
PLAN_BLOCKS = (('seq', 1), ('cartesian', 1), ('start', 1), ('end', 1))

STREAM_PUB_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
GOAL_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
POSE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
STREAM_QOS_CHOICES = ('best_effort', 'reliable')


def stream_qos(choice: str) -> QoSProfile:
    """A stream subscription's QoS (module docstring): 'best_effort' (depth 1) or
    'reliable' (depth 10)."""
    if choice == 'best_effort':
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    if choice == 'reliable':
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    raise ValueError(f'unknown stream QoS {choice!r}: expected one of {STREAM_QOS_CHOICES}')


def terms_qos(choice: str) -> QoSProfile:
    """The ``dynamics_terms`` subscription's QoS (its task blocks too) for the streams' choice
    (module docstring): reliable always; depth 1 with 'best_effort' (real time), depth 10
    with 'reliable' (lockstep)."""
    if choice not in STREAM_QOS_CHOICES:
        raise ValueError(f'unknown stream QoS {choice!r}: expected one of {STREAM_QOS_CHOICES}')
    return QoSProfile(depth=1 if choice == 'best_effort' else 10,
                      reliability=ReliabilityPolicy.RELIABLE)  # fmt: skip


def trajectory_msg(points, times, names=JOINT_NAMES, degrees: bool = False,
                   velocities=None, accelerations=None):  # fmt: skip
    """A trajectory_msgs/JointTrajectory through ``points`` (K, 6) [rad, or deg with
    ``degrees``] reached at ``times`` (K,) [s] from its start (to the nearest ns); optional
    ``velocities`` (K, 6) [rad/s] and ``accelerations`` (K, 6) [rad/s^2]. The one builder:
    send_goal, identify, the harness and the tests use it."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.joint_names = list(names)
    for k, (pos, t) in enumerate(zip(points, times, strict=True)):
        pos = np.deg2rad(pos) if degrees else np.asarray(pos, dtype=float)
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in pos]
        if velocities is not None:
            pt.velocities = [float(x) for x in velocities[k]]
        if accelerations is not None:
            pt.accelerations = [float(x) for x in accelerations[k]]
        sec, nanosec = divmod(int(round(float(t) * 1e9)), 1_000_000_000)  # nanosec < 1e9
        pt.time_from_start = Duration(sec=sec, nanosec=nanosec)
        msg.points.append(pt)
    return msg


def pose_msg(position, orientation, frame_id: str = BASE_FRAME):
    """A geometry_msgs/PoseStamped: position (3,) [m], orientation (4,) quaternion x y z w
    of the tool frame in ``frame_id`` (header.stamp left 0: the servo starts a target when
    it receives it)."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = frame_id
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(x) for x in position)
    o.x, o.y, o.z, o.w = (float(x) for x in orientation)
    return msg


def _cdr_layout_joint_state(raw: bytes, n: int) -> tuple[int, int, tuple[int, int, int]]:
    """(start, end) of the name sequence and the offsets of the position, velocity and
    effort doubles in a serialized JointState of n values each (:mod:`cdr_layout`)."""
    start, end, *arrays = joint_state_layout(np.frombuffer(raw, dtype=np.uint8), 3)
    if start < 0 or arrays[1::2] != [n, n, n]:
        raise ValueError(f'the template must hold {n} values per array, got {arrays[1::2]}')
    return start, end, tuple(arrays[0::2])


class JointStateWire:
    """
    sensor_msgs/JointState for fixed joint names, without building a message each period.

    ``encode(stamp_ns, q, qd, effort)`` fills a template serialized once (little-endian
    CDR, as rmw_fastrtps writes it) and returns the bytes to publish (rclpy publishes
    serialized messages as they are). ``names_blob`` is the serialized name sequence, what
    :func:`puma560_control.wire.cdr.read_joint_state`
    compares an incoming message with on its fast path.
    """

    def __init__(self, names=JOINT_NAMES):
        self.names = list(names)
        n = len(self.names)
        msg = JointState(name=self.names, position=[0.0] * n, velocity=[0.0] * n,
                         effort=[0.0] * n)  # fmt: skip
        raw = serialize_message(msg)
        if raw[:2] != b'\x00\x01':
            raise ValueError('the middleware does not serialize little-endian CDR')
        start, end, offsets = _cdr_layout_joint_state(raw, n)
        self.names_blob = np.frombuffer(raw[start:end], dtype=np.uint8).copy()
        self._buf = bytearray(raw)
        self._stamp = np.ndarray((2,), dtype='<u4', buffer=self._buf, offset=STAMP_SEC)
        self._arrays = [np.ndarray((n,), dtype='<f8', buffer=self._buf, offset=o)
                        for o in offsets]  # fmt: skip

    def encode(self, stamp_ns: int, q, qd, effort) -> bytes:
        """Serialized JointState stamped stamp_ns [ns] with q [rad], qd [rad/s], effort."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        self._stamp[0] = sec & 0xFFFFFFFF  # int32 two's complement
        self._stamp[1] = nsec
        self._arrays[0][:] = q
        self._arrays[1][:] = qd
        self._arrays[2][:] = effort
        return bytes(self._buf)


# -- the writer of effort_commands (one writer of the arm's commands, docs/OPERATIONS.md) ------
# Jazzy's rclpy gives a subscriber no publisher GID per message, so the writer names itself in
# the message: a command std_msgs/Float64MultiArray carries one layout dimension
#
#     layout.dim = [MultiArrayDimension(label='effort:<node fully-qualified name>:<token>',
#                                       size=n, stride=n)],  layout.data_offset = 0
#
# <token> 16 lowercase hex digits, a random 64-bit number drawn when the node starts (two
# nodes of one name, or one restarted, are different writers). That is still the layout of
# a flat array of n values. A command without that label (no dimension, as ``ros2 topic pub``
# sends, or a first label not starting with 'effort:') is the writer ANONYMOUS; a label
# starting with 'effort:' in any other form is a bad command. The identity is a claim, not
# authentication: it keeps an accidental second writer off the arm, not a malicious one.
ANONYMOUS = 'anonymous'
WRITER_PREFIX = 'effort:'
_WRITER_RE = re.compile(r'effort:(/[A-Za-z0-9_/~]*):([0-9a-f]{16})')


def writer_label(node_fqn: str, token: int | None = None) -> str:
    """The writer identity of node ``node_fqn`` ('/ns/name') with ``token`` (a 64-bit
    int; None: a random one), in the form above. ValueError if the name is not a node's."""
    if token is None:
        token = secrets.randbits(64)
    label = f'{WRITER_PREFIX}{node_fqn}:{int(token) & 0xFFFFFFFFFFFFFFFF:016x}'
    if not _WRITER_RE.fullmatch(label):
        raise ValueError(f'writer_label: {node_fqn!r} is not a fully-qualified node name')
    return label


def writer_identity(layout) -> str:
    """The writer of a command from its std_msgs/MultiArrayLayout: the first dimension's
    label when it is a writer label, else ANONYMOUS. ValueError (naming the field) for a
    label that starts with 'effort:' but is not in the form of :func:`writer_label`."""
    dims = layout.dim
    if not dims or not dims[0].label.startswith(WRITER_PREFIX):
        return ANONYMOUS
    label = dims[0].label
    if not _WRITER_RE.fullmatch(label):
        raise ValueError(f'layout.dim[0].label {label[:80]!r} is not a writer identity '
                         "('effort:<node fully-qualified name>:<16 hex digits>')")
    return label


def _command_template(n: int, label: str) -> Float64MultiArray:
    msg = Float64MultiArray(data=[0.0] * n)
    if label != ANONYMOUS:
        from std_msgs.msg import MultiArrayDimension

        msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
    return msg


def command_prefix(label: str = ANONYMOUS, n: int = 6) -> np.ndarray:
    """The serialized bytes (uint8) of a command of writer ``label`` up to its values,
    without the alignment padding before them (whose bytes the middleware leaves
    undefined): what :func:`puma560_control.wire.cdr.read_float64_array` compares with."""
    raw = serialize_message(_command_template(n, label))
    return np.frombuffer(raw[:_data_count_end(raw, n)], dtype=np.uint8).copy()


def _data_count_end(raw: bytes, n: int) -> int:
    """The offset just after the data sequence's length in a serialized Float64MultiArray
    (:func:`cdr_layout.multiarray_head`)."""
    _, count, _ = multiarray_head(raw)
    if int.from_bytes(raw[count:count + 4], 'little') != n:
        raise ValueError(f'not a Float64MultiArray of {n} values')
    return count + 4


class Float64ArrayWire:
    """std_msgs/Float64MultiArray of n values (the forward_command_controller convention)
    serialized into a template: ``encode(data)``. With ``label`` (:func:`writer_label`) the
    layout names the writer (above); without, the layout is empty (ANONYMOUS)."""

    def __init__(self, n: int = 6, label: str = ANONYMOUS):
        raw = serialize_message(_command_template(n, label))
        self.label = label
        self.prefix = command_prefix(label, n)
        self._buf = bytearray(raw)
        self._data = np.ndarray((n,), dtype='<f8', buffer=self._buf, offset=len(raw) - 8 * n)

    def encode(self, data) -> bytes:
        self._data[:] = data
        return bytes(self._buf)


class LabelledArrayWire:
    """
    std_msgs/Float64MultiArray with labelled blocks (layout.dim: label, size, stride = offset;
    data_offset 0), serialized once: ``encode(data)`` fills the values and returns the bytes
    to publish (the layout is built once, not every period).
    """

    def __init__(self, blocks):
        from std_msgs.msg import MultiArrayDimension

        self.layout = blocks_layout(blocks)
        n = sum(size for _, size, _ in self.layout)
        msg = Float64MultiArray(data=[0.0] * n)
        msg.layout.dim = [MultiArrayDimension(label=lb, size=sz, stride=st)
                          for lb, sz, st in self.layout]  # fmt: skip
        raw = serialize_message(msg)
        self.size = n
        self._buf = bytearray(raw)
        self._data = np.ndarray((n,), dtype='<f8', buffer=self._buf, offset=len(raw) - 8 * n)

    def encode(self, data) -> bytes:
        self._data[:] = data
        return bytes(self._buf)


# -- in-process links (container): what a node offers the others in one process -------------
class Controller(Protocol):
    """What arm_sim calls each period when a controller shares its process (ros2_control's
    read -> update -> write): the measured state in, the command (6,) [N m] or None out."""

    def update_in_process(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int
                          ) -> np.ndarray | None: ...  # fmt: skip


class StateListener(Protocol):
    """What arm_sim calls with each decimated state when the configuration node shares its
    process (the in-process ``joint_states/decimated``)."""

    def on_state_in_process(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int) -> None: ...


class TermsListener(Protocol):
    """What the configuration node calls with each new set of terms when the servo shares
    its process (the in-process ``dynamics_terms``, with the ``task_terms`` of the same
    configuration in ``terms.task`` when the node computes them)."""

    def take_terms(self, terms: DynamicsTerms) -> None: ...


# -- /diagnostics ----------------------------------------------------------------------------
def loop_status(name: str, summary: dict, nominal_hz: float, values: dict | None = None,
                hardware_id: str = 'puma560'):  # fmt: skip
    """
    A diagnostic_msgs/DiagnosticStatus for one loop from :meth:`LoopStats.summary`: level
    OK, or WARN when more than 1 % of the periods were missed (longer than 1.5 x nominal) or
    the rate fell below 99 % of nominal; the key values in µs (``*_us``) and Hz, ``dropped``
    (periods counted but beyond the window's capacity for the percentiles), plus ``values``
    (name -> number or text) as given.
    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    periods, missed, rate = summary['periods'], summary['missed'], summary['rate_hz']
    idle = periods == 0
    late = not idle and (missed > 0.01 * periods or not rate >= 0.99 * nominal_hz)
    status = DiagnosticStatus(name=name, hardware_id=hardware_id)
    status.level = DiagnosticStatus.WARN if late else DiagnosticStatus.OK
    status.message = ('idle (no periods)' if idle else
                      f'{rate:.1f} Hz of {nominal_hz:g}, {missed} missed')  # fmt: skip
    kv = [('nominal_hz', nominal_hz), ('rate_hz', rate), ('periods', periods),
          ('missed', missed), ('missed_total', summary['missed_total']),
          ('dropped', summary['dropped']), ('window_s', summary['window_s'])]  # fmt: skip
    for key, v in summary.items():
        if key.endswith('_s') and key != 'window_s':
            kv.append((key[:-2] + '_us', v * 1e6))
    kv.extend((values or {}).items())
    status.values = [KeyValue(key=k, value=(f'{v:.6g}' if isinstance(v, float) else str(v)))
                     for k, v in kv]  # fmt: skip
    return status
