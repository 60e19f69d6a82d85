"""
The servo's cost per configuration message, parse + check, before and after the task terms
moved into ``dynamics_terms`` (issue 17), in one run (ROS-free: no node, no executor; the
messages are serialized as dynamics_node serializes them).

    PYTHONPATH=$PWD python bench/bench_terms_parse.py [--rounds 7] [--number 2000]

before (the former path, reproduced here as it was): ``dynamics_terms`` deserialized and
unpacked (layout compared as a list, values copied per block, A checked SPD), and a second
message ``task_terms`` deserialized and unpacked likewise, its values checked, then J
re-computed at its q (the tool Jacobian) and the damping schedule re-evaluated to trust it.
after: one ``dynamics_terms`` with the task blocks, read by :class:`terms_msg.TermsReader`
(layout bytes compared, values copied once), values checked (:func:`terms_msg.parse`), and
the carried source (tool, damping schedule) compared with the servo's
(:func:`task_terms.source_mismatch`); its values checked by the Python checks alone
(:func:`terms_msg.check_terms`, :func:`task_terms.check`), as parse did before the compiled
check (reproduced here as it was). after, compiled check: the same through today's
:func:`terms_msg.parse`, whose compiled test (:func:`terms_check.terms_ok`) skips the
Python checks for a valid message. Rounds interleave the variants; each figure is the
median over rounds of the per-call mean [µs], and the ratios are taken within the run.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rclpy.serialization import deserialize_message  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from puma560_control.wire import task_terms as task_msg  # noqa: E402
from puma560_control.wire.blocks import (  # noqa: E402
    blocks_layout,
    check_layout,
    split,
)
from puma560_control.wire.contract import BLOCKS, TASK_BLOCKS, LabelledArrayWire  # noqa: E402
from puma560_control.wire.terms_msg import (  # noqa: E402
    LAYOUT,
    TASK_LAYOUT,
    TermsReader,
    check_terms,
    parse,
    terms_data,
)
from puma560_dynamics import ExplicitModel  # noqa: E402
from puma560_dynamics.operational import (  # noqa: E402
    DAMPING_ONSET,
    MAX_DAMPING,
    TaskTerms,
    damping_schedule,
    task_terms,
)
from puma560_dynamics.tool_kinematics import ToolKinematics  # noqa: E402

# the former task_terms message: its own stamp and q, then the task blocks without the source
FORMER_TASK_BLOCKS = (('stamp', 1), ('q', 6), ('J', 36), ('Jbar', 36), ('Lambda', 36),
                      ('D', 90), ('E', 36), ('measures', 3), ('damping', 1))  # fmt: skip
FORMER_TASK_LAYOUT = blocks_layout(FORMER_TASK_BLOCKS)


def former_dynamics(raw: bytes):
    msg = deserialize_message(raw, Float64MultiArray)
    check_layout([(d.label, d.size, d.stride) for d in msg.layout.dim], msg.layout.data_offset,
                 LAYOUT)  # fmt: skip
    p = split(np.asarray(msg.data, dtype=float), LAYOUT)
    A, B = p['A'].reshape(6, 6).copy(), p['B'].reshape(6, 15).copy()
    C, g, q = p['C'].reshape(6, 6).copy(), p['g'].copy(), p['q'].copy()
    check_terms(A, B, C, g, q, float(p['stamp'][0]))
    return A, B, C, g, q


def former_task(raw: bytes, kin: ToolKinematics):
    msg = deserialize_message(raw, Float64MultiArray)
    check_layout([(str(d.label), int(d.size), int(d.stride)) for d in msg.layout.dim],
                 msg.layout.data_offset, FORMER_TASK_LAYOUT)  # fmt: skip
    p = split(np.asarray(msg.data, dtype=np.float64), FORMER_TASK_LAYOUT)
    tt = TaskTerms(q=p['q'].copy(), J=p['J'].reshape(6, 6).copy(),
                   Jbar=p['Jbar'].reshape(6, 6).copy(), Lambda=p['Lambda'].reshape(6, 6).copy(),
                   D=p['D'].reshape(6, 15).copy(), E=p['E'].reshape(6, 6).copy(),
                   measures=p['measures'].copy(), damping=float(p['damping'][0]))  # fmt: skip
    task_msg.check(tt, float(p['stamp'][0]))
    if np.abs(tt.J - kin.jacobian(tt.q)).max() > 1e-9:  # the re-computation
        raise ValueError('tool')
    if abs(damping_schedule(tt.measures, DAMPING_ONSET, MAX_DAMPING) - tt.damping) > 1e-12:
        raise ValueError('damping')
    return tt


def python_checked(data: np.ndarray):
    """parse as it was before the compiled check: views by a dict of blocks, the source
    concatenated, every value through the Python checks."""
    layout = TASK_LAYOUT if data.shape == (429,) else LAYOUT
    p = split(data, layout)
    stamp, q = float(p['stamp'][0]), p['q']
    A, B, C, g = p['A'].reshape(6, 6), p['B'].reshape(6, 15), p['C'].reshape(6, 6), p['g']
    check_terms(A, B, C, g, q, stamp)
    if layout is LAYOUT:
        return None
    tt = TaskTerms(q=q, J=p['J'].reshape(6, 6), Jbar=p['Jbar'].reshape(6, 6),
                   Lambda=p['Lambda'].reshape(6, 6), D=p['D'].reshape(6, 15),
                   E=p['E'].reshape(6, 6), measures=p['measures'],
                   damping=float(p['damping'][0]))  # fmt: skip
    source = np.concatenate([p['tool'], p['damping_onset'], p['max_damping']])
    task_msg.check(tt, stamp)
    if not np.isfinite(source).all():
        raise ValueError('source')
    return source


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=7)
    ap.add_argument('--number', type=int, default=2000)
    args = ap.parse_args(argv)
    kin = ToolKinematics()
    q = np.deg2rad([10.0, -40.0, 70.0, 5.0, 30.0, -5.0])
    A, B, C, g = ExplicitModel('full', 'table_a3').terms(q)
    tt = task_terms(kin, A, q, DAMPING_ONSET, MAX_DAMPING)
    source = task_msg.TaskSource.of(kin.tool, DAMPING_ONSET, MAX_DAMPING)
    own = source.values()
    raw_dyn = LabelledArrayWire(BLOCKS).encode(terms_data(A, B, C, g, q, 1.0))
    former_data = np.concatenate([[1.0], q, np.ravel(tt.J), np.ravel(tt.Jbar),
                                  np.ravel(tt.Lambda), np.ravel(tt.D), np.ravel(tt.E),
                                  tt.measures, [tt.damping]])  # fmt: skip
    raw_task = LabelledArrayWire(FORMER_TASK_BLOCKS).encode(former_data)
    raw_both = LabelledArrayWire(TASK_BLOCKS).encode(terms_data(A, B, C, g, q, 1.0, tt, source))
    reader = TermsReader()

    def after_joint():
        python_checked(reader.read(raw_dyn))

    def after_cartesian():
        got = python_checked(reader.read(raw_both))
        if np.abs(got - own).max() > task_msg.SOURCE_TOLERANCE:  # source_mismatch as it was
            raise ValueError('source')

    def compiled_joint():
        parse(reader.read(raw_dyn))

    def compiled_cartesian():
        t = parse(reader.read(raw_both))
        if task_msg.source_mismatch(t.source, own) is not None:
            raise ValueError('source')

    variants = {
        'before, joint (dynamics_terms)': lambda: former_dynamics(raw_dyn),
        'after, joint (dynamics_terms)': after_joint,
        'after, compiled check, joint': compiled_joint,
        'before, Cartesian (dynamics_terms + task_terms)': lambda: (
            former_dynamics(raw_dyn), former_task(raw_task, kin)),
        'after, Cartesian (dynamics_terms with the task blocks)': after_cartesian,
        'after, compiled check, Cartesian': compiled_cartesian,
    }
    for fn in variants.values():  # warm (numba, caches)
        fn()
    samples = {k: [] for k in variants}
    for _ in range(args.rounds):
        for k, fn in variants.items():
            samples[k].append(timeit.timeit(fn, number=args.number) / args.number * 1e6)
    med = {k: statistics.median(v) for k, v in samples.items()}
    print(f'parse + check per message [µs], median of {args.rounds} interleaved rounds of '
          f'{args.number} calls')
    for k, v in med.items():
        print(f'  {k:58s} {v:8.1f}')
    bj, aj = med['before, joint (dynamics_terms)'], med['after, joint (dynamics_terms)']
    bc = med['before, Cartesian (dynamics_terms + task_terms)']
    ac = med['after, Cartesian (dynamics_terms with the task blocks)']
    cj, cc = med['after, compiled check, joint'], med['after, compiled check, Cartesian']
    print(f'  ratio after/before, joint: {aj / bj:.3f}; Cartesian: {ac / bc:.3f}')
    print(f'  ratio compiled check/after, joint: {cj / aj:.3f}; Cartesian: {cc / ac:.3f} '
          f'(compiled check/before: {cj / bj:.3f}; {cc / bc:.3f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
