"""
The layouts of a serialized sensor_msgs/JointState and of the head of a
std_msgs/Float64MultiArray, each described once.

XCDR1 little endian, as rmw_fastrtps writes it: a 4-byte encapsulation header (``00 01 00
00``), then ``header.stamp`` (sec int32 at byte :data:`STAMP_SEC`, nanosec uint32 at
:data:`STAMP_NANOSEC`), ``header.frame_id`` (uint32 length with the NUL, the bytes), ``name``
(uint32 count, then each name aligned to 4: uint32 length, the bytes), then ``position``,
``velocity`` and ``effort`` (each aligned to 4: uint32 count, then aligned to 8, the float64
values). Alignment is relative to the payload, which starts after the encapsulation header.

:func:`joint_state_layout` is plain Python over a uint8 array and calls nothing outside
itself, so the same code serves twice: as it is, for the template the contract serializes
once (:class:`contract.JointStateWire`, which must not import numba), and compiled by numba,
for the fast reader of every incoming state (:func:`cdr.read_joint_state`).

A Float64MultiArray (:func:`multiarray_head`): the header, ``layout.dim`` (uint32 count,
then each dimension aligned to 4: ``label`` as a string, ``size`` and ``stride`` uint32),
``layout.data_offset`` (uint32), then ``data`` (uint32 count, then aligned to 8, the float64
values). The alignment padding is left undefined by the middleware, so a reader that
compares a head byte for byte must skip it: the one-writer prefix of ``effort_commands``
(:func:`contract.command_prefix`) and the servo's ``dynamics_terms`` reader
(:class:`terms_msg.TermsReader`) both take the layout from here.
"""

__all__ = ['STAMP_SEC', 'STAMP_NANOSEC', 'joint_state_layout', 'multiarray_head']

STAMP_SEC = 4  # [byte] header.stamp.sec, int32
STAMP_NANOSEC = 8  # [byte] header.stamp.nanosec, uint32


def joint_state_layout(buf, arrays):
    """
    Walk a serialized JointState ``buf`` (uint8 (N,)) through its name sequence and the
    first ``arrays`` (1..3) of position, velocity, effort. Returns (names_start, names_end,
    offset_1, count_1, offset_2, count_2, offset_3, count_3) in bytes and values: the name
    sequence (its count included) is buf[names_start:names_end], array k's float64 values
    start at offset_k; -1 for an array not walked. All -1 if the message ends early or an
    array leaves the buffer.
    """
    n = buf.shape[0]
    bad = (-1, -1, -1, -1, -1, -1, -1, -1)

    def u32(p):
        return (int(buf[p]) | (int(buf[p + 1]) << 8) | (int(buf[p + 2]) << 16)
                | (int(buf[p + 3]) << 24))  # fmt: skip

    def align(p, k):
        r = (p - 4) % k
        return p if r == 0 else p + k - r

    pos = 12
    if pos + 4 > n:
        return bad
    pos += 4 + u32(pos)  # frame_id, any
    pos = align(pos, 4)
    if pos + 4 > n:
        return bad
    names_start = pos
    count = u32(pos)
    pos += 4
    for _ in range(count):
        pos = align(pos, 4)
        if pos + 4 > n:
            return bad
        pos += 4 + u32(pos)
    if pos > n:
        return bad
    names_end = pos

    def doubles(p):  # (offset of the values, count, the position after them); -1 if out
        p = align(p, 4)
        if p + 4 > n:
            return -1, -1, -1
        size = u32(p)
        p = align(p + 4, 8)
        if p + 8 * size > n:
            return -1, -1, -1
        return p, size, p + 8 * size

    o1, c1, pos = doubles(pos)
    o2, c2, o3, c3 = -1, -1, -1, -1
    if arrays >= 2 and pos >= 0:
        o2, c2, pos = doubles(pos)
    if arrays >= 3 and pos >= 0:
        o3, c3, pos = doubles(pos)
    if pos < 0:
        return bad
    return names_start, names_end, o1, c1, o2, c2, o3, c3


def multiarray_head(raw: bytes) -> tuple[list[tuple[int, int]], int, int]:
    """
    The head of a serialized Float64MultiArray ``raw`` (module docstring): (the padding
    before ``data``'s values as (start, end) byte ranges, the offset of ``data``'s count
    (uint32), the offset of its first value). ValueError unless little-endian CDR.
    """
    if raw[:2] != b'\x00\x01':
        raise ValueError('the middleware does not serialize little-endian CDR')
    pads = []

    def u32(p):
        return int.from_bytes(raw[p:p + 4], 'little')

    def align(p, k):
        end = p + (-(p - 4)) % k
        if end > p:
            pads.append((p, end))
        return end

    pos = 8  # after the encapsulation header and the dim count
    for _ in range(u32(4)):
        pos = align(pos, 4)
        pos += 4 + u32(pos)  # label
        pos = align(pos, 4) + 8  # size, stride
    pos = align(pos, 4) + 4  # data_offset
    count = align(pos, 4)
    return pads, count, align(count + 4, 8)
