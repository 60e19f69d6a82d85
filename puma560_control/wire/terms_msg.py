"""
The ``dynamics_terms`` message: A(q), B(q), C(q), g(q) and the configuration and time they
were computed at, in one std_msgs/Float64MultiArray with labelled blocks; while a Cartesian
target is active, the task-space terms at the same q follow in the same message
(:mod:`puma560_control.wire.task_terms`): one configuration message, one stamp.

Layout (``layout.data_offset = 0``; ``layout.dim`` lists the blocks in order, each with its
``label``, ``size`` = number of values and ``stride`` = offset of the block in ``data``):

    label   size  content
    stamp      1  time the configuration was measured [s] (the joint state's stamp)
    q          6  configuration [rad]
    A         36  kinetic energy matrix, row-major [kg m^2]
    B         90  Coriolis matrix 6 x 15, row-major, columns in the [qd qd] order [kg m^2]
    C         36  centrifugal matrix, row-major [kg m^2]
    g          6  gravity torques [N m]
    (J ... max_damping: the task blocks of :mod:`task_terms`, only with task terms)

175 values (1400 bytes), or 429 (3432 bytes) with the task blocks. dynamics_node publishes
:func:`terms_data` through a template serialized once per layout
(:class:`contract.LabelledArrayWire`); :class:`TermsReader` is the servo's fast path for
serialized messages (the layout compared as bytes with the two expected ones) and
:func:`parse` checks the values of either (:func:`check_terms`, pure numpy) before the servo
trusts them. :func:`pack_terms` and :func:`unpack_terms` are the pair for whole messages as
Python objects (a test keeps the serialized-once wire byte-identical to :func:`pack_terms`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from puma560_control.wire import task_terms as task_msg
from puma560_control.wire.blocks import (
    blocks_layout,
    check_arrays,
    check_layout,
    check_symmetric_pd,
)
from puma560_control.wire.cdr_layout import multiarray_head

__all__ = ['BLOCKS', 'TASK_BLOCKS', 'LAYOUT', 'TASK_LAYOUT', 'DynamicsTerms', 'TermsReader',
           'pack_terms', 'terms_data', 'unpack_terms', 'parse', 'check_terms']

BLOCKS = (('stamp', 1), ('q', 6), ('A', 36), ('B', 90), ('C', 36), ('g', 6))
TASK_BLOCKS = BLOCKS + task_msg.BLOCKS
LAYOUT = blocks_layout(BLOCKS)
TASK_LAYOUT = blocks_layout(TASK_BLOCKS)
_SIZE = sum(n for _, n in BLOCKS)
_STAMP, _Q, _A, _B, _C, _G = (stride for _, _, stride in LAYOUT)
_TASK_SIZE = _SIZE + task_msg.SIZE


@dataclass(frozen=True)
class DynamicsTerms:
    """Configuration-dependent terms: stamp [s], q (6,), A (6,6), B (6,15), C (6,6), g (6,);
    with task terms, ``task`` (:class:`puma560_dynamics.operational.TaskTerms` at the same q)
    and ``source`` (16,): what they were computed for (:meth:`task_terms.TaskSource.values`);
    None otherwise."""

    stamp: float
    q: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    g: np.ndarray
    task: object = None
    source: np.ndarray | None = None


def check_terms(A, B, C, g, q, stamp) -> None:
    """Raise ValueError unless the terms are finite, well shaped and A is symmetric PD."""
    A, B, C, g, q = (np.asarray(x, dtype=float) for x in (A, B, C, g, q))
    check_arrays((('A', A, (6, 6)), ('B', B, (6, 15)), ('C', C, (6, 6)), ('g', g, (6,)),
                  ('q', q, (6,))))  # fmt: skip
    if not np.isfinite(stamp):
        raise ValueError('stamp must be finite')
    check_symmetric_pd('A', A)


def terms_data(A, B, C, g, q, stamp: float, task=None,
               source: task_msg.TaskSource | None = None) -> np.ndarray:  # fmt: skip
    """The message's ``data`` (the layout's order) for terms computed at configuration q
    [rad] measured at ``stamp`` [s]; with ``task`` (TaskTerms) and its ``source``, the task
    blocks too."""
    parts = [[float(stamp)], np.ravel(q), np.ravel(A), np.ravel(B), np.ravel(C), np.ravel(g)]
    if task is not None:
        parts.append(task_msg.data(task, source))
    return np.concatenate(parts)


def pack_terms(A, B, C, g, q, stamp: float, task=None,
               source: task_msg.TaskSource | None = None) -> Float64MultiArray:  # fmt: skip
    """The message for terms computed at configuration q [rad] measured at ``stamp`` [s]
    (with the task blocks when ``task`` is given).

    Public, though no node calls it: it is how a Python client publishes terms of its own
    (another configuration node, a test's bad message), and the readable reference of the
    layout that dynamics_node's serialized-once wire is tested equal to."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                      for label, size, stride in (LAYOUT if task is None else TASK_LAYOUT)]
    msg.layout.data_offset = 0
    msg.data = terms_data(A, B, C, g, q, stamp, task, source).tolist()
    return msg


def parse(data: np.ndarray) -> DynamicsTerms:
    """
    The terms in ``data`` (175,) or (429,) float64 (the joint-space blocks, or all): views
    of ``data``, which the caller hands over (a fresh array: nothing else may write it).
    ValueError with the reason unless the values pass :func:`check_terms` and, for the task
    blocks, :func:`task_terms.check` and a finite source. Whether the task terms are the
    servo's own (their source) is the servo's check.

    The values are first tested in one compiled call (:func:`terms_check.terms_ok`), which
    accepts only what those checks accept; when it says ok they are skipped. When it says
    not ok they run, and raise with their reasons exactly as without it, or accept: the
    Python checks are the authority (the compiled test may be stricter, near a singular A
    or Lambda, never more permissive).
    """
    n = data.shape[0] if data.ndim == 1 else -1
    if n != _SIZE and n != _TASK_SIZE:
        raise ValueError(f'expected {_SIZE} or {_TASK_SIZE} values, got {data.shape[0]}')
    q = data[_Q:_Q + 6]
    stamp = float(data[_STAMP])
    task = source = None
    if n == _TASK_SIZE:
        task, source = task_msg.from_data(data[_SIZE:], q)
    t = DynamicsTerms(stamp=stamp, q=q, A=data[_A:_A + 36].reshape(6, 6),
                      B=data[_B:_B + 90].reshape(6, 15), C=data[_C:_C + 36].reshape(6, 6),
                      g=data[_G:_G + 6], task=task, source=source)  # fmt: skip
    if data.dtype == np.float64 and (_terms_ok or _load_terms_ok())(data):
        return t  # certainly what the checks below accept (terms_check)
    check_terms(t.A, t.B, t.C, t.g, t.q, t.stamp)
    if task is not None:
        task_msg.check(task, stamp)
        if not np.isfinite(source).all():
            raise ValueError('the task terms source (tool, damping_onset, max_damping) '
                             'contains NaN or infinite values')
    return t


_terms_ok = None  # terms_check.terms_ok, once loaded


def _load_terms_ok():
    """:func:`terms_check.terms_ok`, imported when first needed: it imports numba (and
    loads its compiled code), which every command-line tool importing the contract would
    otherwise pay for (send_goal, record)."""
    global _terms_ok
    from puma560_control.wire.terms_check import terms_ok

    _terms_ok = terms_ok
    return terms_ok


def unpack_terms(msg: Float64MultiArray) -> DynamicsTerms:
    """Parse and check a ``dynamics_terms`` message; ValueError with the reason if bad."""
    got = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    check_layout(got, msg.layout.data_offset, TASK_LAYOUT if len(got) > len(LAYOUT) else LAYOUT)
    return parse(np.array(msg.data, dtype=float))


def _significant(raw: bytes) -> np.ndarray:
    """Mask (bool per byte) of the bytes before ``data``'s values in a serialized
    Float64MultiArray that carry information: not the CDR alignment padding (which the
    middleware leaves uninitialized, :func:`cdr_layout.multiarray_head`) nor the
    encapsulation options."""
    pads, _, start = multiarray_head(raw)
    mask = np.ones(start, dtype=bool)
    mask[2:4] = False
    for a, b in pads:
        mask[a:b] = False
    return mask


class TermsReader:
    """
    The servo's fast path for a serialized ``dynamics_terms``: :meth:`read` compares the
    bytes before ``data`` (CDR header, layout, length; not the padding) with those of the
    two expected layouts, serialized once, and returns the values (a fresh (175,) or (429,)
    array), or None when they differ (the caller then deserializes and
    :func:`unpack_terms` gives the reason).
    """

    def __init__(self):
        self._heads = []
        for layout in (LAYOUT, TASK_LAYOUT):
            n = sum(size for _, size, _ in layout)
            msg = Float64MultiArray(data=[0.0] * n)
            msg.layout.dim = [MultiArrayDimension(label=lb, size=sz, stride=st)
                              for lb, sz, st in layout]  # fmt: skip
            raw = serialize_message(msg)
            mask = _significant(raw)
            if len(mask) != len(raw) - 8 * n:
                raise ValueError('dynamics_terms: unexpected serialized layout')
            head = np.frombuffer(raw, dtype=np.uint8, count=len(mask))
            self._heads.append((len(raw), len(mask), mask, head[mask].tobytes()))

    def read(self, raw: bytes) -> np.ndarray | None:
        """The values of a serialized message in one of the expected layouts, else None."""
        for size, offset, mask, head in self._heads:
            if len(raw) == size:
                got = np.frombuffer(raw, dtype=np.uint8, count=offset)[mask].tobytes()
                if got == head:
                    return np.frombuffer(raw, dtype='<f8', offset=offset).copy()
        return None
