"""
``python -m puma560_control.record`` and the ``record`` console script: record (default),
or ``info FILE``. The package docstring says what a recording holds.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from puma560_control.tools.record.allocator import fix_mmap_threshold
from puma560_control.tools.record.mcap_sink import COMPRESSION
from puma560_control.tools.record.recorder import Recorder
from puma560_control.tools.record.stats import format_summary
from puma560_control.tools.record.topics import SERVO_NODE, declared_types, default_topics
from puma560_control.tools.recording import format_info, recording_info

__all__ = ['main']

PROG = 'python -m puma560_control.record'
_POLL_S = 0.2  # [s] how often the CLI looks at the recorder (stop, first messages)


def _info_main(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog=f'{PROG} info',
                                 description='Print what `ros2 bag info` prints for an MCAP '
                                             'recording.')  # fmt: skip
    ap.add_argument('file')
    args = ap.parse_args(argv)
    try:
        print(format_info(recording_info(args.file)))
    except ValueError as exc:
        print(f'{PROG} info: {exc}', file=sys.stderr)
        return 2
    return 0


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog=PROG,
        description='Record ROS 2 topics into an MCAP file (ROS 2 profile) that ros2 bag, '
                    'Foxglove and PlotJuggler open. Relative names resolve in the namespace '
                    'given by --ros-args -r __ns:=NS. Ctrl-C (SIGINT) or SIGTERM stops and '
                    "closes the file. 'info FILE' prints a recording's summary.")
    ap.add_argument('--out', required=True, help='the .mcap file to write')
    ap.add_argument('--duration', type=float, default=None,
                    help='stop after this many seconds [s] (default: until SIGINT/SIGTERM)')
    ap.add_argument('--topics', nargs='+', default=None,
                    help=f'topics to record (default: {" ".join(default_topics())}, the '
                         'servo_node/... ones those of --servo-node)')
    ap.add_argument('--servo-node', default=None,
                    help="the servo's node name, for its private topics ~/reference and "
                         f'~/error in the default topics (default: {SERVO_NODE})')
    ap.add_argument('--compression', choices=sorted(COMPRESSION), default='zstd')
    ap.add_argument('--executor', choices=('single', 'events'), default='single',
                    help="'single' (default): sequence numbers, so lost messages are "
                         "detected; 'events': rclpy's EventsExecutor, cheaper, no sequence "
                         'numbers')
    return ap


def _report_first_messages(rec: Recorder, seen: set[str]) -> None:
    """One stderr line per topic when its first message arrives (what a user, or a test,
    waits for before stopping the recorder)."""
    for s in rec.stats():
        if s.received and s.topic not in seen:
            seen.add(s.topic)
            print(f'{PROG}: recording {s.topic} ({s.type}): first message', file=sys.stderr,
                  flush=True)  # fmt: skip


def _record_main(argv: Sequence[str], rcl_args: Sequence[str]) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    if args.duration is not None and not args.duration > 0:
        ap.error(f'--duration must be > 0, got {args.duration}')
    if not Path(args.out).parent.resolve().is_dir():
        ap.error(f'--out: no directory {Path(args.out).parent}')
    if args.topics and args.servo_node is not None:
        ap.error('--servo-node names the servo in the default topics; with --topics, list '
                 "the servo's topics themselves (e.g. servo_2/error)")
    try:
        topics = args.topics or list(default_topics(args.servo_node or SERVO_NODE))
    except ValueError as exc:
        ap.error(f'--servo-node: {exc}')

    # The writer thread's chunk-sized buffers mmapped, not carved from its arena, whose
    # holes would stay (allocator.py): the process is the recorder's own.
    fix_mmap_threshold()
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set())
                for s in (signal.SIGINT, signal.SIGTERM)}  # fmt: skip
    context = Context()
    rclpy.init(args=list(rcl_args), context=context,
               signal_handler_options=SignalHandlerOptions.NO)  # fmt: skip
    rec = None
    try:
        rec = Recorder(args.out, topics, context=context, compression=args.compression,
                       executor=args.executor, types=declared_types(topics))  # fmt: skip
        rec.start()
        seen: set[str] = set()
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set() and not rec.errors:
            _report_first_messages(rec, seen)
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                break
            stop.wait(_POLL_S if left is None else min(_POLL_S, left))
        stats = rec.stop()
        print(format_summary(args.out, stats, rec.duration_s, rec.queue_high_water))
        if rec.errors:
            print(f'{PROG}: ' + '; '.join(rec.errors), file=sys.stderr)
            return 1
        return 0
    except ValueError as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    finally:
        if rec is not None:
            rec.close()
        rclpy.try_shutdown(context=context)
        for s, h in previous.items():
            signal.signal(s, h)


def main(args: Sequence[str] | None = None) -> int:
    """Console entry: record (default) or ``info FILE``. Exit 0 on success and on
    SIGINT/SIGTERM, 2 on bad arguments or an unreadable file, 1 if recording failed."""
    argv = list(sys.argv[1:] if args is None else args)
    plain = remove_ros_args(['prog', *argv])[1:]  # rclpy.init reads the --ros-args part
    if plain[:1] == ['info']:
        return _info_main(plain[1:])
    return _record_main(plain, ['prog', *argv])
