"""
Record live topics into an MCAP file in the ROS 2 profile, as ``ros2 bag record -s mcap``
would, so that ``ros2 bag info``, Foxglove and PlotJuggler open it.

    python -m puma560_control.record --out run.mcap [--duration S] [--topics T ...]
        [--compression zstd|lz4|none] [--ros-args ...]
    python -m puma560_control.record info run.mcap

In a program (the demo, the tests):

    rec = Recorder('run.mcap', context=ctx)      # its own node and thread on a Context
    rec.start(); rec.wait_until_recording(); ...; stats = rec.stop()
    rec = Recorder('run.mcap', node=my_node)     # or on a node that the caller spins

The file (what rosbag2's MCAP storage writes): profile ``ros2``; per type a schema named
like ``sensor_msgs/msg/JointState`` with encoding ``ros2msg`` and the full definition text
(:mod:`puma560_control.wire.ros2msg`, from the installed .msg files); per topic a channel with
message encoding ``cdr`` and the metadata ``offered_qos_profiles`` (the publishers' QoS as
the graph reports them, YAML as rosbag2 Jazzy writes it) and ``topic_type_hash``; a
metadata record ``rosbag2`` with ``ROS_DISTRO``. Messages are the serialized CDR as
received (raw subscriptions, never deserialized here), log time = reception time, publish
time = the publisher's source timestamp, sequence = the publication sequence number.
Chunks are zstd-compressed by default (rosbag2's default is none; every reader named
above reads zstd, lz4 and none) and CRC-checked.

Topics. Names are resolved in the recorder node's namespace (the defaults are relative,
:mod:`.topics`: under ``-r __ns:=/arm1`` they are ``/arm1/...``; ``--servo-node`` names the
servo whose ``~/reference`` and ``~/error`` are recorded). A discovery timer looks the
wanted topics up in the graph; a topic is subscribed once it has a publisher, with the
type the publisher announces (so a topic listed but not yet published is picked up when it
appears). A topic whose type is given in advance (``types``; the CLI does it for
``joint_trajectory`` and ``target_pose``, :data:`DEFAULT_TYPES`) is subscribed at once,
reliable and volatile, so that a goal from a short-lived publisher such as send_goal is not
missed while the graph is being read (a best-effort publisher would not match it).
Otherwise QoS follows rosbag2's rule: reliable if every publisher is, else best effort;
transient local if every publisher is (robot_description, payload: the latched message is
recorded even if it was published before the recorder started), else volatile; keep last
``depth`` (1000: a second of a 1 kHz stream may wait in the queue without loss).

Counting. Per topic: received (callbacks), written (to the file) and, where the topic has
a single reliable publisher, messages lost before the recorder (gaps in the publication
sequence numbers, :class:`SequenceTracker`). A recorder on its own Context spins its own
SingleThreadedExecutor in a thread (which passes message info); one put on a caller's node
records no sequence numbers unless ``message_info=True`` (rclpy's EventsExecutor cannot
pass message info to a callback: it fails with SystemError). The callbacks only queue
bytes; a writer thread writes the file, so the file's work is off the subscription path.

The package: :mod:`.topics` (the default topics and declared types), :mod:`.qos`
(rosbag2's QoS rule and its metadata YAML), :mod:`.stats` (the counts and the summary
table), :mod:`.mcap_sink` (the file, its writer thread and its chunk indexes),
:mod:`.subscriptions` (discovery and the raw callbacks), :mod:`.recorder`
(:class:`Recorder`, their composition), :mod:`.cli` (the command line).
"""

from puma560_control.tools.record.cli import main
from puma560_control.tools.record.qos import DEPTH, qos_profiles_yaml, subscription_qos
from puma560_control.tools.record.recorder import Recorder
from puma560_control.tools.record.stats import SequenceTracker, TopicStats, format_summary
from puma560_control.tools.record.topics import DEFAULT_TOPICS, DEFAULT_TYPES, default_topics

__all__ = [
    'DEFAULT_TOPICS',
    'DEFAULT_TYPES',
    'DEPTH',
    'default_topics',
    'Recorder',
    'TopicStats',
    'SequenceTracker',
    'subscription_qos',
    'qos_profiles_yaml',
    'format_summary',
    'main',
]
