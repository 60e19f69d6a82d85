"""
The fast PoseStamped reader of servo_node's target_pose (wire.cdr.read_pose_stamped) against
rclpy's serialiser, and the forms it leaves to the complete deserialisation.
"""

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import serialize_message

from puma560_control.wire.cdr import read_pose_stamped


def _pose_bytes(frame: str, p=(0.1, -0.2, 0.3), o=(0.0, 0.6, 0.0, 0.8)) -> bytes:
    m = PoseStamped()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    (m.pose.position.x, m.pose.position.y, m.pose.position.z) = p
    (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
     m.pose.orientation.w) = o  # fmt: skip
    return serialize_message(m)


@pytest.mark.parametrize('frame', ['', 'b', 'base_link', 'base_link2', 'a' * 7, 'a' * 8,
                                   'ünïcode_frame'])
def test_pose_reader_reads_what_rclpy_writes(frame):
    """Every frame length (the pose's 8-alignment after the string moves with it)."""
    got = read_pose_stamped(_pose_bytes(frame, (1.5, 2.5, -3.5), (0.1, 0.2, 0.3, 0.9)))
    assert got == (frame, (1.5, 2.5, -3.5), (0.1, 0.2, 0.3, 0.9))


def test_pose_reader_leaves_other_forms_to_the_complete_path():
    b = _pose_bytes('base_link')
    assert read_pose_stamped(b'\x01' + b[1:]) is None  # big-endian CDR
    assert read_pose_stamped(b[:40]) is None  # truncated
    assert read_pose_stamped(b[:12] + (10**6).to_bytes(4, 'little') + b[16:]) is None
    no_nul = bytearray(b)
    no_nul[16 + len('base_link')] = ord('x')
    assert read_pose_stamped(bytes(no_nul)) is None
