"""
Recording (puma560_control.tools.record) and reading back (puma560_control.tools.recording).

The round trip: the lockstep loop runs a short motion (0.8 s simulated) while a Recorder on
the loop's Context records it and an independent "witness" node on the same Context
subscribes to the same topics. The witness is spun by its own executor only after the loop
has stopped (nothing publishes once the loop's executor stops spinning), so both sides end
with the same set of messages. The file is read back with the mcap reader and the ROS 2
decoder (mcap_ros2): counts equal, every message's fields equal and its bytes equal the
witness's message serialized. Everything is exact: CDR is lossless.
"""

import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
import zstandard
from geometry_msgs.msg import Inertia, PoseStamped
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from puma560_control.composition.harness import LockstepLoop
from puma560_control.tools import record as R
from puma560_control.tools.record import allocator
from puma560_control.tools.recording import (
    format_info,
    load_run,
    read_recording,
    recording_info,
)
from puma560_control.wire.contract import POSE_QOS
from puma560_control.wire.ros2msg import message_definition, msg_file, type_hash

ROOT = Path(__file__).resolve().parent.parent
LIVE = {  # topic: type, everything the loop publishes during a motion
    '/joint_states': JointState,
    '/effort_commands': Float64MultiArray,
    '/dynamics_terms': Float64MultiArray,
    '/joint_trajectory': JointTrajectory,
    '/servo_node/reference': JointState,
    '/servo_node/error': JointState,
}
TYPE_NAMES = {JointState: 'sensor_msgs/msg/JointState',
              Float64MultiArray: 'std_msgs/msg/Float64MultiArray',
              JointTrajectory: 'trajectory_msgs/msg/JointTrajectory'}  # fmt: skip
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
DESCRIPTION = '<robot name="test"/>'


def spin(executor, predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        executor.spin_once(timeout_sec=0.02)


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """Record the loop; returns the file, the witness's messages and the recorders' stats."""
    path = tmp_path_factory.mktemp('rec') / 'run.mcap'
    node_path = path.with_name('on_node.mcap')
    with LockstepLoop(arm={'robot_description': False}) as loop:  # the test publishes its own
        # robot_description is latched and published before any recorder exists.
        desc_pub = loop.client.create_publisher(String, 'robot_description', LATCHED)
        desc_pub.publish(String(data=DESCRIPTION))
        witness = Node('witness', context=loop.context)
        got = {t: [] for t in LIVE}
        subs = [witness.create_subscription(typ, t, got[t].append,
                                            QoSProfile(depth=5000,
                                                       reliability=ReliabilityPolicy.RELIABLE))
                for t, typ in LIVE.items()]  # fmt: skip
        rec = R.Recorder(path, context=loop.context)
        # A second recorder on a node spun by the loop's EventsExecutor (no message info).
        rec_node = Node('recorder_on_loop', context=loop.context)
        loop.executor.add_node(rec_node)
        on_node = R.Recorder(node_path, list(LIVE), node=rec_node)
        try:
            rec.start()
            on_node.start()
            rec.wait_until_recording([*LIVE, 'robot_description'], timeout=20.0)
            loop.spin_until(on_node.is_recording, 20.0)
            deadline = time.monotonic() + 20.0
            while not all(s.get_publisher_count() >= 1 for s in subs):
                assert time.monotonic() < deadline, 'witness not matched'
                time.sleep(0.01)
            loop.run_until(0.1)
            assert loop.send_goal([[20, -10, 15, 10, 20, 30]], [0.5], degrees=True) == 'accepted'
            loop.run_until(0.8)
            # The loop is stopped: drain the witness, and let the recorder catch up.
            wex = SingleThreadedExecutor(context=loop.context)
            wex.add_node(witness)

            # Both sides done: the witness has had nothing new for 0.5 s and the recorder
            # has as many. (A reliable sample whose first send missed a reader is repaired
            # at the writer's next heartbeat, so this may take a few seconds.)
            last = {'counts': None, 'since': time.monotonic()}

            def caught_up():
                counts = {t: len(got[t]) for t in LIVE}
                if counts != last['counts']:
                    last.update(counts=counts, since=time.monotonic())
                received = {s.topic: s.received for s in rec.stats()}
                return time.monotonic() - last['since'] > 0.5 and all(
                    received[t] == counts[t] > 0 for t in LIVE)

            spin(wex, caught_up, 30.0, 'recorder and witness do not agree')
            stats = {s.topic: s for s in rec.stop()}
            node_stats = {s.topic: s for s in on_node.stop()}
            wex.shutdown()
        finally:
            rec.close()
            on_node.close()
            loop.executor.remove_node(rec_node)
            rec_node.destroy_node()
            witness.destroy_node()
    return {'path': path, 'node_path': node_path, 'got': got, 'stats': stats,
            'node_stats': node_stats}  # fmt: skip


def fields_equal(ros_msg, decoded, where: str) -> None:
    """Every field of an rclpy message equals the mcap_ros2-decoded one, recursively."""
    for name in ros_msg.get_fields_and_field_types():
        a, b = getattr(ros_msg, name), getattr(decoded, name)
        if hasattr(a, 'get_fields_and_field_types'):
            fields_equal(a, b, f'{where}.{name}')
        elif isinstance(a, list | tuple) and a and hasattr(a[0], 'get_fields_and_field_types'):
            assert len(a) == len(b), f'{where}.{name}'
            for k, (x, y) in enumerate(zip(a, b, strict=True)):
                fields_equal(x, y, f'{where}.{name}[{k}]')
        else:
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=f'{where}.{name}')


def test_counts_equal_the_witness(run):
    for topic in LIVE:
        s = run['stats'][topic]
        assert s.received == s.written == len(run['got'][topic]) > 0, topic
        assert s.lost == 0, topic  # one reliable publisher each: nothing missed
    assert run['stats']['/joint_states'].written >= 700  # ~0.7 s at 1 kHz


def test_every_message_decodes_to_what_the_witness_received(run):
    rec = read_recording(run['path'])
    for topic, typ in LIVE.items():
        assert rec[topic].type == TYPE_NAMES[typ]
        got = run['got'][topic]
        assert len(rec[topic].messages) == len(got)
        for k, (want, decoded) in enumerate(zip(got, rec[topic].messages, strict=True)):
            fields_equal(want, decoded, f'{topic}[{k}]')
        # Source timestamp before reception (one machine, one clock); one publisher each,
        # so its sequence numbers run without a gap.
        assert np.all(rec[topic].publish_time_ns <= rec[topic].log_time_ns)
        assert np.all(np.diff(rec[topic].sequence) == 1)


def test_bytes_deserialize_to_the_witness_messages(run):
    """The file holds the CDR as published (raw subscriptions): rclpy's own deserializer
    gives back the witness's messages. (Bytes are not compared with a re-serialization:
    rmw leaves CDR alignment padding uninitialised.)"""
    with open(run['path'], 'rb') as f:
        reader = make_reader(f)
        data = {t: [] for t in LIVE}
        for _, channel, message in reader.iter_messages(topics=list(LIVE)):
            data[channel.topic].append(message.data)
    for topic, typ in LIVE.items():
        assert [deserialize_message(d, typ) for d in data[topic]] == run['got'][topic], topic
        assert all(d[:4] == b'\x00\x01\x00\x00' for d in data[topic])  # CDR little endian


def test_robot_description_published_before_the_recorder(run):
    rec = read_recording(run['path'], ['robot_description'])
    assert [m.data for m in rec['/robot_description'].messages] == [DESCRIPTION]
    offered = yaml.safe_load(rec['/robot_description'].metadata['offered_qos_profiles'])
    assert offered[0]['durability'] == 'transient_local'
    assert offered[0]['reliability'] == 'reliable'


def test_file_is_in_the_ros2_profile(run):
    with open(run['path'], 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert metadata['rosbag2'] == {'ROS_DISTRO': 'jazzy'}
    topics = {ch.topic: ch for ch in summary.channels.values()}
    # /diagnostics and /payload never published; /target_pose offered by the harness's
    # client (send_pose), never published here: a channel without messages
    assert set(topics) == {*LIVE, '/robot_description', '/target_pose'}
    factory = DecoderFactory()
    for ch in topics.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == 'cdr' and schema.encoding == 'ros2msg'
        assert schema.data.decode() == message_definition(schema.name)
        assert schema.data.decode().startswith(msg_file(schema.name).read_text())
        assert factory.decoder_for('cdr', schema) is not None
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
        offered = yaml.safe_load(ch.metadata['offered_qos_profiles'])
        assert isinstance(offered, list) and len(offered) >= 1
        assert offered[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}  # infinite
        assert set(offered[0]) == {'history', 'depth', 'reliability', 'durability', 'deadline',
                                   'lifespan', 'liveliness', 'liveliness_lease_duration',
                                   'avoid_ros_namespace_conventions'}  # fmt: skip
    assert len(summary.schemas) == 5  # one per type (JointState, Float64MultiArray, ...)


def test_joint_state_schema_has_its_dependencies_once():
    text = message_definition('sensor_msgs/msg/JointState')
    sep = '\n' + '=' * 80 + '\n'
    assert text.count(sep + 'MSG: std_msgs/Header\n') == 1
    assert text.count(sep + 'MSG: builtin_interfaces/Time\n') == 1
    assert text.index('MSG: std_msgs/Header') < text.index('MSG: builtin_interfaces/Time')
    with pytest.raises(ValueError, match='no installed'):
        message_definition('no_such_pkg/msg/Nothing')
    with pytest.raises(ValueError, match='not a message type'):
        msg_file('JointState')


def test_summary_and_info(run):
    info = recording_info(run['path'])
    text = format_info(info)
    n = run['stats']['/joint_states'].written
    assert f'Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: {n} | ' \
           'Serialization Format: cdr' in text
    assert info.message_count == sum(s.written for s in run['stats'].values())
    times = [t for topic in read_recording(run['path']).values() for t in topic.log_time_ns]
    assert times and info.duration_s == pytest.approx((max(times) - min(times)) * 1e-9,
                                                      abs=1e-9)  # fmt: skip
    summary = R.format_summary(run['path'], list(run['stats'].values()), 1.0)
    assert '/diagnostics' in summary and '/joint_states' in summary


def test_load_run_arrays(run):
    data = load_run(run['path'])
    js = data['/joint_states']
    got = run['got']['/joint_states']
    assert list(js['names']) == [f'joint_{i}' for i in range(1, 7)]
    np.testing.assert_array_equal(js['position'], [m.position for m in got])
    np.testing.assert_array_equal(js['effort'], [m.effort for m in got])
    np.testing.assert_array_equal(js['stamp'], [m.header.stamp.sec + m.header.stamp.nanosec
                                                * 1e-9 for m in got])  # fmt: skip
    assert js['position'].shape == (len(got), 6) and js['log_time'].shape == (len(got),)
    terms = data['/dynamics_terms']
    np.testing.assert_array_equal(terms['data'], [m.data for m in run['got']['/dynamics_terms']])
    assert '/robot_description' not in data and '/joint_trajectory' not in data


def test_recorder_on_a_callers_node(run):
    """On the loop's EventsExecutor: no sequence numbers (lost unknown), and what it has is
    exactly the witness's first messages (it was not spun after the loop stopped)."""
    rec = read_recording(run['node_path'])
    for topic in LIVE:
        s = run['node_stats'][topic]
        assert s.lost is None and s.received == s.written > 0
        got = run['got'][topic]
        assert len(rec[topic].messages) <= len(got)
        for k, decoded in enumerate(rec[topic].messages[:50]):
            fields_equal(got[k], decoded, f'{topic}[{k}]')


# -- bad files ---------------------------------------------------------------------------

@pytest.mark.parametrize('keep', [0.5, 0.9, 100, 8])
def test_truncated_file_is_a_clear_error(run, tmp_path, keep):
    data = run['path'].read_bytes()
    n = int(len(data) * keep) if keep < 1 else int(keep)
    bad = tmp_path / 'truncated.mcap'
    bad.write_bytes(data[:n])
    for fn in (read_recording, recording_info, load_run):
        with pytest.raises(ValueError, match='truncated') as exc:
            fn(bad)
        assert str(bad) in str(exc.value)


def _chunk_records(data: bytes, start: int) -> tuple[int, bytes]:
    """The offset of a Chunk record's compressed records and their decompressed bytes, read
    by the MCAP spec's layout (opcode, length, start and end time, uncompressed size, CRC,
    compression string, records length), with zstandard itself, not through the reader."""
    size, = struct.unpack_from('<Q', data, start + 25)
    n_comp, = struct.unpack_from('<I', data, start + 37)
    compression = data[start + 41:start + 41 + n_comp]
    assert compression == b'zstd', compression  # the recorder's default
    n_records, = struct.unpack_from('<Q', data, start + 41 + n_comp)
    at = start + 49 + n_comp
    try:
        out = zstandard.ZstdDecompressor().decompress(data[at:at + n_records],
                                                      max_output_size=size)
    except zstandard.ZstdError:
        out = b''
    return at, out


def test_corrupted_chunks_are_a_clear_error(run, tmp_path):
    """A flipped byte in a chunk's compressed records is an error whenever it changes what
    the chunk holds (or makes it undecodable). zstd can decode a flipped byte of an entropy
    table to the very same records; then the file is intact and reads as the original."""
    with open(run['path'], 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = run['path'].read_bytes()
    original = read_recording(run['path'])
    rng = np.random.default_rng(11)
    changed = 0
    for k in range(12):
        ci = chunks[k % len(chunks)]
        at, records = _chunk_records(data, ci.chunk_start_offset)
        pos = int(rng.integers(at, ci.chunk_start_offset + ci.chunk_length))
        bad = bytearray(data)
        bad[pos] ^= 0xFF
        path = tmp_path / f'corrupt{k}.mcap'
        path.write_bytes(bytes(bad))
        if _chunk_records(bytes(bad), ci.chunk_start_offset)[1] != records:
            changed += 1
            with pytest.raises(ValueError, match='corrupted') as exc:
                read_recording(path)
            assert str(path) in str(exc.value)
        else:
            same = read_recording(path)
            assert {t: len(r.messages) for t, r in same.items()} == \
                {t: len(r.messages) for t, r in original.items()}
    assert changed >= 8, changed  # the flips are mostly real damage
    # The chunk's own CRC damaged: the records are intact, the check must still fail.
    bad = bytearray(data)
    bad[chunks[0].chunk_start_offset + 33] ^= 0x01
    path = tmp_path / 'bad_crc.mcap'
    path.write_bytes(bytes(bad))
    with pytest.raises(ValueError, match='corrupted'):
        read_recording(path)


def test_not_a_recording(tmp_path):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    text = tmp_path / 'text.mcap'
    text.write_text('hello')
    for path, match in ((empty, 'not an MCAP'), (text, 'not an MCAP'),
                        (tmp_path / 'missing.mcap', 'cannot open')):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            read_recording(path)
    other = tmp_path / 'other.mcap'
    with open(other, 'wb') as f:
        w = McapWriter(f)
        w.start(profile='', library='test')
        w.finish()
    with pytest.raises(ValueError, match='not a ROS 2 recording'):
        recording_info(other)


def test_unknown_topic_is_a_clear_error(run):
    with pytest.raises(ValueError, match='no topic'):
        read_recording(run['path'], ['/nothing_here'])


def test_load_run_reorders_and_skips_joint_names(tmp_path):
    path = tmp_path / 'names.mcap'
    with open(path, 'wb') as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef('sensor_msgs/msg/JointState',
                                   message_definition('sensor_msgs/msg/JointState'))
        header = {'stamp': {'sec': 1, 'nanosec': 500_000_000}, 'frame_id': ''}
        msgs = [
            {'name': ['a', 'b'], 'position': [1.0, 2.0], 'velocity': [3.0, 4.0], 'effort': []},
            {'name': ['b', 'a'], 'position': [20.0, 10.0], 'velocity': [], 'effort': [6., 5.]},
            {'name': ['a', 'c'], 'position': [0.0, 0.0], 'velocity': [], 'effort': []},
        ]
        for k, m in enumerate(msgs):
            w.write_message('/js', schema, {'header': header, **m}, log_time=k + 1)
        w.finish()
    js = load_run(path)['/js']
    assert list(js['names']) == ['a', 'b'] and int(js['skipped']) == 1
    np.testing.assert_array_equal(js['position'], [[1.0, 2.0], [10.0, 20.0]])
    np.testing.assert_array_equal(js['velocity'], [[3.0, 4.0], [np.nan, np.nan]])
    np.testing.assert_array_equal(js['effort'], [[np.nan, np.nan], [5.0, 6.0]])
    np.testing.assert_array_equal(js['stamp'], [1.5, 1.5])
    np.testing.assert_array_equal(js['log_time'], [1e-9, 2e-9])


# -- pure helpers ------------------------------------------------------------------------

def test_sequence_tracker():
    t = R.SequenceTracker()
    for s in (5, 6, 7, 9, 10, 14):
        t.feed(s)
    assert t.lost == 1 + 3 and t.restarts == 0
    t.feed(1)  # another publisher: a new run, not a loss
    t.feed(2)
    assert t.lost == 4 and t.restarts == 1
    t.counting = False  # several publishers: their numbers interleave
    t.feed(10)
    assert t.lost == 4


def test_subscription_qos_follows_the_offers():
    rel = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    best = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = LATCHED
    q = R.subscription_qos([rel])
    assert q.reliability == ReliabilityPolicy.RELIABLE and q.depth == R.DEPTH
    assert q.durability == DurabilityPolicy.VOLATILE
    assert R.subscription_qos([rel, best]).reliability == ReliabilityPolicy.BEST_EFFORT
    assert R.subscription_qos([latched]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert R.subscription_qos([latched, rel]).durability == DurabilityPolicy.VOLATILE
    with pytest.raises(ValueError, match='depth'):
        R.subscription_qos([rel], depth=0)


def test_qos_yaml_is_rosbag2s_format():
    """A locally made profile: rclpy's unset durations are 0 (the graph reports infinite,
    9223372036 s 854775807 ns, as in test_file_is_in_the_ros2_profile's files)."""
    unset = {'sec': 0, 'nsec': 0}
    assert yaml.safe_load(R.qos_profiles_yaml([LATCHED, LATCHED])) == [{
        'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
        'durability': 'transient_local', 'deadline': unset, 'lifespan': unset,
        'liveliness': 'system_default', 'liveliness_lease_duration': unset,
        'avoid_ros_namespace_conventions': False,
    }] * 2
    assert R.qos_profiles_yaml([]) == '[]'


@pytest.mark.parametrize('kwargs, match', [
    ({'compression': 'gzip'}, 'compression'),
    ({'depth': 0}, 'depth'),
    ({'topics': []}, 'topics'),
    ({'discovery_period_s': 0.0}, 'discovery_period_s'),
    ({'executor': 'multi'}, 'executor'),
    ({'executor': 'events', 'message_info': True}, 'message info'),
])  # fmt: skip
def test_recorder_bad_arguments(tmp_path, kwargs, match):
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(ValueError, match=match):
            R.Recorder(tmp_path / 'x.mcap', context=context, **kwargs)
    finally:
        rclpy.try_shutdown(context=context)


# -- command line ------------------------------------------------------------------------

def cli(*args, **kw):
    return subprocess.run([sys.executable, '-m', 'puma560_control.record', *args],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, **kw)


def test_cli_info(run, tmp_path):
    r = cli('info', str(run['path']))
    assert r.returncode == 0, r.stderr
    assert 'Topic: /servo_node/error | Type: sensor_msgs/msg/JointState' in r.stdout
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(run['path'].read_bytes()[:1000])
    r = cli('info', str(bad))
    assert r.returncode == 2 and 'truncated' in r.stderr and 'Traceback' not in r.stderr


def test_cli_bad_arguments(tmp_path):
    r = cli('--out', str(tmp_path / 'no' / 'dir' / 'x.mcap'))
    assert r.returncode == 2 and 'no directory' in r.stderr and 'Traceback' not in r.stderr
    r = cli('--out', str(tmp_path / 'x.mcap'), '--duration', '-1')
    assert r.returncode == 2 and '--duration' in r.stderr


class Lines:
    """The lines a child writes to a pipe, read in a thread, so that a test can wait for one
    while the child runs."""

    def __init__(self, pipe):
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(pipe,), daemon=True)
        self._thread.start()

    def _read(self, pipe) -> None:
        for line in pipe:
            self.lines.append(line)

    def wait_for(self, text: str, proc, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            assert proc.poll() is None, f'exited {proc.returncode}:\n{self.text()}'
            assert time.monotonic() < deadline, f'no {text!r} in {timeout:g} s:\n{self.text()}'
            time.sleep(0.02)

    def text(self, timeout: float = 0.0) -> str:
        self._thread.join(timeout)
        return ''.join(self.lines)


def start_cli(*args):
    return subprocess.Popen([sys.executable, '-m', 'puma560_control.record', *args],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip


def wait_subscribed(pub, proc, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while pub.get_subscription_count() < 1:  # the recorder subscribed
        assert time.monotonic() < deadline and proc.poll() is None, 'recorder not up'
        time.sleep(0.05)


DURATION_S = 12.0


@pytest.mark.parametrize('stop', ['duration', 'SIGINT', 'SIGTERM'])
def test_cli_records_and_exits_0(tmp_path, stop):
    """A latched String published here is recorded by the recorder process; it exits 0 at
    --duration or on a signal, with a summary and a closed, readable file."""
    out = tmp_path / f'{stop}.mcap'
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node('cli_test_publisher', context=context)
    proc = None
    try:
        pub = node.create_publisher(String, 'robot_description', LATCHED)
        pub.publish(String(data=DESCRIPTION))
        args = ['--out', str(out), '--topics', 'robot_description', 'joint_states']
        if stop == 'duration':  # long enough for discovery on a loaded machine (CI took
            args += ['--duration', str(DURATION_S)]  # over 3 s once)
        started = time.monotonic()
        proc = start_cli(*args)
        stdout, stderr = Lines(proc.stdout), Lines(proc.stderr)
        wait_subscribed(pub, proc)
        # once the recorder counts the latched message
        stderr.wait_for('recording /robot_description (std_msgs/msg/String): first message',
                        proc)  # fmt: skip
        if stop != 'duration':
            proc.send_signal(getattr(signal, stop))
        proc.wait(timeout=60)
        if stop == 'duration':  # it ran its duration, then stopped by itself
            assert time.monotonic() - started >= DURATION_S
        assert proc.returncode == 0, stderr.text(10)
        assert 'Traceback' not in stderr.text(10)
        assert '/robot_description' in stdout.text(10) and 'std_msgs/msg/String' in stdout.text()
        assert 'writer queue: at most ' in stdout.text()  # its high-water mark
        rec = read_recording(out)
        assert [m.data for m in rec['/robot_description'].messages] == [DESCRIPTION]
    finally:
        if proc is not None and proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_cli_default_topics_under_a_namespace(tmp_path):
    """``record --servo-node servo_2 --ros-args -r __ns:=/arm1`` with its default topics
    records the goals (target_pose, a declared type: from a publisher that appears after the
    recorder), the latched payload (published before it) and the renamed servo's ~/error,
    all under /arm1."""
    out = tmp_path / 'ns.mcap'
    ns = ['--ros-args', '-r', '__ns:=/arm1']
    context = rclpy.context.Context()
    rclpy.init(args=ns, context=context)  # the loop's nodes in the same namespace
    servo = Node('servo_2', context=context)
    user = Node('user', context=context)
    proc = None
    try:
        payload = user.create_publisher(Inertia, 'payload', LATCHED)
        payload.publish(Inertia(m=2.5))
        proc = start_cli('--out', str(out), '--servo-node', 'servo_2', *ns)
        stdout, stderr = Lines(proc.stdout), Lines(proc.stderr)
        err = servo.create_publisher(JointState, '~/error', 10)
        pose = user.create_publisher(PoseStamped, 'target_pose', POSE_QOS)
        for pub in (payload, err, pose):
            wait_subscribed(pub, proc)
        err.publish(JointState(name=['joint_1'], position=[0.25]))
        target = PoseStamped()
        target.header.frame_id = 'base_link'
        target.pose.position.x = 0.4
        pose.publish(target)
        for topic in ('/arm1/payload', '/arm1/servo_2/error', '/arm1/target_pose'):
            stderr.wait_for(f'recording {topic} (', proc)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        assert proc.returncode == 0, stderr.text(10)
        assert '/arm1/joint_states' in stdout.text(10)  # the defaults, in the namespace
        rec = read_recording(out)
        assert [m.m for m in rec['/arm1/payload'].messages] == [2.5]
        assert [list(m.position) for m in rec['/arm1/servo_2/error'].messages] == [[0.25]]
        got = rec['/arm1/target_pose'].messages
        assert [(m.header.frame_id, m.pose.position.x) for m in got] == [('base_link', 0.4)]
        assert not any(t.startswith('/servo_node') or t == '/payload' for t in rec)
    finally:
        if proc is not None and proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        servo.destroy_node()
        user.destroy_node()
        rclpy.try_shutdown(context=context)


def test_cli_servo_node_is_a_name_for_the_default_topics(tmp_path):
    r = cli('--out', str(tmp_path / 'x.mcap'), '--servo-node', 'servo/2')
    assert r.returncode == 2 and '--servo-node' in r.stderr and 'not a node name' in r.stderr
    r = cli('--out', str(tmp_path / 'x.mcap'), '--servo-node', 's2', '--topics', 'a')
    assert r.returncode == 2 and 'with --topics' in r.stderr and 'Traceback' not in r.stderr


def test_recorder_unwritable_file_and_close_without_start(tmp_path):
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        rec = R.Recorder(tmp_path / 'no' / 'dir' / 'x.mcap', context=context)
        with pytest.raises(ValueError, match='cannot write'):
            rec.start()
        rec.close()  # releases its node; nothing was opened
        assert rec.stop() == rec.stats() and all(s.written == 0 for s in rec.stats())
    finally:
        rclpy.try_shutdown(context=context)


def test_declared_type_is_subscribed_before_any_publisher(run, tmp_path):
    """types={topic: type}: subscribed at start, so the first message of a publisher that
    appears later is recorded; the type hash then comes from the installed description."""
    path = tmp_path / 'declared.mcap'
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node('late_publisher', context=context)
    try:
        types = {'joint_trajectory': R.DEFAULT_TYPES['joint_trajectory']}
        with R.Recorder(path, ['joint_trajectory'], context=context, types=types) as rec:
            rec.start()
            assert rec.stats()[0].type == 'trajectory_msgs/msg/JointTrajectory'
            pub = node.create_publisher(JointTrajectory, 'joint_trajectory', 10)
            deadline = time.monotonic() + 20.0
            while pub.get_subscription_count() < 1:
                assert time.monotonic() < deadline
                time.sleep(0.01)
            pub.publish(JointTrajectory(joint_names=['a']))
            while rec.stats()[0].received < 1:
                assert time.monotonic() < deadline
                time.sleep(0.01)
        rec_file = read_recording(path)['/joint_trajectory']
        assert [list(m.joint_names) for m in rec_file.messages] == [['a']]
        want = read_recording(run['path'], ['joint_trajectory'])['/joint_trajectory']
        assert rec_file.metadata['topic_type_hash'] == want.metadata['topic_type_hash'] \
            == type_hash('trajectory_msgs/msg/JointTrajectory') != ''
        assert rec_file.metadata['offered_qos_profiles'] == '[]'  # no publisher at start
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    with pytest.raises(ValueError, match='types'):
        context = rclpy.context.Context()
        rclpy.init(context=context)
        try:
            R.Recorder(path, ['joint_states'], context=context, types=dict(R.DEFAULT_TYPES))
        finally:
            rclpy.try_shutdown(context=context)


def _write_chunks(writer, n_chunks: int) -> None:
    """Messages on three channels until ``n_chunks`` 64 kB chunks are written (deterministic
    bytes: two writers given the same calls write the same file)."""
    writer.start(profile='ros2', library='test')
    schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
    channels = [writer.register_channel(f'/t{i}', 'cdr', schema, {}) for i in range(3)]
    rng = np.random.default_rng(18)
    payload = rng.integers(0, 256, 1500, dtype=np.uint8).tobytes()
    k = 0
    while writer._Writer__statistics.chunk_count < n_chunks:
        k += 1
        writer.add_message(channels[k % 3], k * 1000, payload[k % 500:], k * 1000, k)


def test_chunk_indexes_are_spooled_byte_for_byte(tmp_path):
    """The spooled chunk indexes give the file the library's Writer gives (so every reader
    reads it as before), and every chunk is found through them."""
    from io import BytesIO

    from puma560_control.tools.record.mcap_sink import spool_chunk_indexes

    files = []
    for spooled in (False, True):
        out = BytesIO()
        w = McapWriter(out, chunk_size=64 * 1024)
        spool = spool_chunk_indexes(w, tmp_path) if spooled else None
        _write_chunks(w, 30)
        w.finish()
        if spool is not None:
            assert spool.count == 30
            spool.close()
        files.append(out.getvalue())
    assert files[0] == files[1]
    summary = make_reader(BytesIO(files[1])).get_summary()
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count == 30


def test_recorder_keeps_no_chunk_index_per_chunk(tmp_path, monkeypatch):
    """Issue 18: the recorder's memory must not grow with the chunks written. mcap's Writer
    keeps a ChunkIndex object per chunk (~0.9 kB each) until finish(); the sink spools them
    to a file instead, so writing 40 chunks leaves no more ChunkIndex objects alive than
    before. The recording then reads back whole, with our reader and with rosbags (16 kB
    chunks: the same code path as the 1 MB ones, in fewer messages)."""
    import gc

    from mcap.records import ChunkIndex

    from puma560_control.tools.record import mcap_sink
    from puma560_control.tools.record.stats import TopicStats

    class Sent:  # the two fields of a subscribed Topic that the sink uses
        def __init__(self, channel: int):
            self.channel, self.stats = channel, TopicStats('/joint_states')

    def alive() -> int:
        gc.collect()
        return sum(isinstance(o, ChunkIndex) for o in gc.get_objects())

    monkeypatch.setattr(mcap_sink, 'CHUNK_SIZE', 16 * 1024)
    path = tmp_path / 'chunks.mcap'
    sink = mcap_sink.McapSink(path, 'zstd', [])
    sink.open()
    assert sink.spool is not None, 'mcap no longer keeps its chunk indexes where 1.6.0 does'
    name = TYPE_NAMES[JointState]
    topic = Sent(sink.channel('/joint_states', name, message_definition(name), {}))
    js = JointState(name=[f'j{i}' for i in range(6)])
    rng = np.random.default_rng(18)
    before, n = alive(), 0
    while sink._writer._Writer__statistics.chunk_count < 40:  # the Writer's own count
        for _ in range(200):
            n += 1
            js.position = rng.random(6).tolist()
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(n * 10**6, 10**9)
            sink.put((topic, n * 10**6, n * 10**6, n, serialize_message(js)))
        deadline = time.monotonic() + 20.0
        while topic.stats.written < n:
            assert time.monotonic() < deadline
            time.sleep(0.01)
    assert alive() - before <= 1
    assert sink.spool.count >= 40
    sink.close()
    assert sink.errors == []
    got = read_recording(path)['/joint_states'].messages
    assert len(got) == n
    np.testing.assert_array_equal(got[-1].position, js.position)
    with open(path, 'rb') as f:
        assert len(make_reader(f).get_summary().chunk_indexes) > 40
    from rosbags.rosbag2 import Reader  # the independent reader: through the chunk index

    with Reader(path) as bag:
        raw = [data for _, _, data in bag.messages()]
    assert len(raw) == n
    np.testing.assert_array_equal(deserialize_message(raw[-1], JointState).position, js.position)


# A writer thread fed as the live one is (bytes made on another thread), 1 MB zstd chunks;
# prints what glibc holds free in its arenas after close. argv[1]: '1' fixes the threshold.
_CHUNKED_WRITE = """
import sys, threading, time
import numpy as np
from puma560_control.tools.record import allocator, mcap_sink
from puma560_control.tools.record.stats import TopicStats
if sys.argv[1] == '1':
    assert allocator.fix_mmap_threshold()
class Sent:
    def __init__(self, channel):
        self.channel, self.stats = channel, TopicStats('/t')
sink = mcap_sink.McapSink(sys.argv[2], 'zstd', [])
sink.open()
topics = [Sent(sink.channel(f'/t{k}', 'std_msgs/msg/String', 'string data', {}))
          for k in range(4)]
pool = [np.random.default_rng(k).integers(0, 16, 200 + k % 7, np.uint8).tobytes()
        for k in range(500)]
stats = sink._writer._Writer__statistics
def feed():
    n = 0
    while stats.chunk_count < 60:
        for _ in range(300):
            n += 1
            sink.put((topics[n % 4], n, n, n, bytes(pool[n % 500])))
        while sum(t.stats.written for t in topics) < n - 2000:
            time.sleep(0.001)
thread = threading.Thread(target=feed)
thread.start()
thread.join()
sink.close()
print(allocator.malloc_info()['free'])
"""


@pytest.mark.skipif(allocator.malloc_info() is None, reason='glibc >= 2.33 only')
def test_writer_thread_leaves_no_free_holes_with_a_fixed_threshold(tmp_path):
    """The recorder's RSS rose in steps over its first minutes (issue 18's soak): the
    writer thread's chunk-sized buffers, served from its arena once glibc's dynamic mmap
    threshold has risen, leave holes the arena keeps (3.7 MB free after 60 chunks here,
    9 MB in a live recorder). With the threshold held (what ``record`` does at start) they
    are mmapped and returned: 0.5 MB free."""
    free = int(subprocess.run([sys.executable, '-c', _CHUNKED_WRITE, '1',
                               str(tmp_path / 'x.mcap')], cwd=ROOT, check=True,
                              capture_output=True, text=True, timeout=120).stdout)  # fmt: skip
    assert free < 2 * 1024 * 1024, f'{free / 1024:.0f} kB free in the arenas'


def test_fix_mmap_threshold_calls_mallopt():
    class Libc:
        def __init__(self):
            self.calls = []

            def mallopt(param, value):
                self.calls.append((param, value))
                return 1

            self.mallopt = mallopt

    libc = Libc()
    assert allocator.fix_mmap_threshold(libc=libc)
    assert libc.calls == [(-3, 128 * 1024)]  # M_MMAP_THRESHOLD, glibc's default value
    assert not allocator.fix_mmap_threshold(libc=object())  # no mallopt: unchanged
    assert allocator.malloc_info(libc=object()) is None
    for bad in (0, 4095, 33554433, 1.5e5, '131072'):
        with pytest.raises(ValueError, match='nbytes'):
            allocator.fix_mmap_threshold(bad, libc=libc)


def test_cli_fixes_the_mmap_threshold(tmp_path, monkeypatch):
    """``record`` holds the threshold before it starts recording (the process is its own)."""
    from puma560_control.tools.record import cli

    calls = []
    monkeypatch.setattr(cli, 'fix_mmap_threshold', lambda: calls.append(1) or True)
    assert cli.main(['--out', str(tmp_path / 'x.mcap'), '--duration', '0.2',
                     '--topics', 'nothing_here']) == 0  # fmt: skip
    assert calls == [1]


def test_sink_reports_its_queue_high_water(tmp_path):
    """The queue to the writer thread has no bound (nothing is dropped); how far the writer
    fell behind is its high-water mark, in the summary. With the Writer held, 500 messages
    pile up: the mark says so, and every one is written once it is released."""
    from puma560_control.tools.record import mcap_sink
    from puma560_control.tools.record.stats import TopicStats

    class Sent:
        def __init__(self, channel: int):
            self.channel, self.stats = channel, TopicStats('/joint_states')

    sink = mcap_sink.McapSink(tmp_path / 'q.mcap', 'none', [])
    sink.open()
    name = TYPE_NAMES[JointState]
    topic = Sent(sink.channel('/joint_states', name, message_definition(name), {}))
    data = serialize_message(JointState(name=['j1']))
    assert sink.high_water == 0 and sink.queued == 0
    with sink._lock:  # the writer thread waits for the Writer after its first message
        for n in range(1, 501):
            sink.put((topic, n, n, n, data))
        deadline = time.monotonic() + 10.0
        while sink.queued > 499:
            assert time.monotonic() < deadline
            time.sleep(0.001)
        assert sink.queued == 499
    deadline = time.monotonic() + 10.0
    while topic.stats.written < 500:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert 499 <= sink.high_water <= 500 and sink.queued == 0
    sink.close()
    assert len(read_recording(tmp_path / 'q.mcap')['/joint_states'].messages) == 500
    text = R.format_summary('q.mcap', [topic.stats], 1.0, sink.high_water)
    assert text.splitlines()[-1] == f'writer queue: at most {sink.high_water} messages waiting'
    assert 'writer queue' not in R.format_summary('q.mcap', [topic.stats], 1.0)
