"""
Fast readers of the two stream messages, compiled: sensor_msgs/JointState and
std_msgs/Float64MultiArray (of one writer) straight from their serialized CDR bytes (``raw=True``
subscriptions), without building the Python message; and of a target,
geometry_msgs/PoseStamped (:func:`read_pose_stamped`, plain Python: 1 us where rclpy's
deserialisation takes 26 us of the servo loop's thread).
"""

from __future__ import annotations

import struct

import numpy as np
from numba import njit

import puma560_dynamics._jit  # noqa: F401  (sets the numba cache directory first)
from puma560_control.wire.cdr_layout import STAMP_NANOSEC, STAMP_SEC, joint_state_layout

__all__ = ['read_joint_state', 'read_float64_array', 'read_pose_stamped']


# -- CDR readers (XCDR1 little endian, what rmw_fastrtps writes) -------------------------------
# Alignment is relative to the payload, which starts after the 4-byte encapsulation header.
# The JointState layout is cdr_layout's (the one description), compiled here.
_joint_state_layout = njit(cache=True)(joint_state_layout)


@njit(cache=True)
def _u32(buf, pos):
    return (np.uint32(buf[pos]) | (np.uint32(buf[pos + 1]) << 8) | (np.uint32(buf[pos + 2]) << 16)
            | (np.uint32(buf[pos + 3]) << 24))  # fmt: skip


@njit(cache=True)
def _align(pos, n):
    r = (pos - 4) % n
    return pos if r == 0 else pos + n - r


@njit(cache=True)
def _doubles(buf, pos, count, out):
    """count little-endian float64 at pos into out; False if they leave the buffer."""
    if pos + 8 * count > buf.shape[0]:
        return False
    out[:count] = buf[pos:pos + 8 * count].copy().view(np.float64)  # copy: 8-byte aligned
    return True


@njit(cache=True)
def read_joint_state(buf, names_blob, q, qd):
    """
    Fast path for a sensor_msgs/JointState in the canonical form: little-endian CDR, the
    name sequence byte for byte ``names_blob`` (the expected names in the expected order,
    as :class:`contract.JointStateWire` serialises them), 6 positions and 6 velocities, all
    finite, any number of efforts. Writes q, qd (6,) and returns the stamp [ns], or -1 when
    the message is not in that form (the caller then takes the complete, slower path, which
    gives the reason if it is bad).
    """
    n = buf.shape[0]
    if n < 16 or buf[0] != 0 or buf[1] != 1:
        return -1
    sec = np.int64(np.int32(_u32(buf, STAMP_SEC)))
    nsec = np.int64(_u32(buf, STAMP_NANOSEC))
    start, end, q_at, nq, qd_at, nqd, _, _ = _joint_state_layout(buf, 2)
    m = names_blob.shape[0]
    if start < 0 or end - start != m or nq != 6 or nqd != 6:
        return -1
    for i in range(m):
        if buf[start + i] != names_blob[i]:
            return -1
    if not _doubles(buf, q_at, 6, q) or not _doubles(buf, qd_at, 6, qd):
        return -1
    for i in range(6):
        if not (np.isfinite(q[i]) and np.isfinite(qd[i])):
            return -1
    if nsec >= 1_000_000_000:
        return -1
    return sec * 1_000_000_000 + nsec


@njit(cache=True)
def read_float64_array(buf, prefix, out):
    """
    Fast path for a std_msgs/Float64MultiArray of 6 finite values from one writer: the
    message's bytes up to its values are ``prefix`` byte for byte
    (:func:`contract.command_prefix` of the writer's label: the encapsulation, the layout
    with the label, data_offset 0 and the length 6), then the values, 8-aligned. Writes
    them to out (6,) and returns True; False otherwise (another writer, another form, a
    non-finite value: the caller takes the complete path, which tells them apart).
    """
    m = prefix.shape[0]
    if m < 8 or buf.shape[0] < m:
        return False
    for i in range(m):
        if buf[i] != prefix[i]:
            return False
    if not _doubles(buf, _align(m, 8), 6, out):
        return False
    for i in range(6):
        if not np.isfinite(out[i]):
            return False
    return True


_U32 = struct.Struct('<I')
_POSE = struct.Struct('<7d')


def read_pose_stamped(buf: bytes) -> tuple[str, tuple, tuple] | None:
    """
    Fast path for a geometry_msgs/PoseStamped in little-endian CDR (header: stamp sec,
    nanosec, frame_id; pose: position x y z, orientation x y z w, 8-aligned): (frame_id,
    (x, y, z), (qx, qy, qz, qw)), or None when the bytes are not in that form (another
    encapsulation, a length that leaves the buffer, a frame_id that is not UTF-8 ending in
    NUL): the caller then deserialises them the complete way. Values are not checked here
    (the target's validation does, with the reason).
    """
    if len(buf) < 20 or buf[0] != 0 or buf[1] != 1:
        return None
    n = _U32.unpack_from(buf, 12)[0]  # the string's length, its NUL included
    end = 16 + n
    if n < 1 or end > len(buf) or buf[end - 1] != 0:
        return None
    at = end + (-(end - 4)) % 8
    if at + 56 > len(buf):
        return None
    try:
        frame = bytes(buf[16:end - 1]).decode('utf-8')
    except UnicodeDecodeError:
        return None
    v = _POSE.unpack_from(buf, at)
    return frame, v[:3], v[3:]
