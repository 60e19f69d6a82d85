"""The console-script entry shared by the nodes and the container (ros2/examples' main)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from puma560_control.nodes.heap_trace import HeapSnapshots
from puma560_control.nodes.scheduling import schedule_loop

__all__ = ['run', 'run_nodes']


def run(node_class, args=None, executor_class=EventsExecutor) -> int:
    """:func:`run_nodes` for one node class."""
    return run_nodes([node_class], args, executor_class=executor_class)


def run_nodes(factories: Sequence[Callable], args=None, executor_class=EventsExecutor,
              wire: Callable[[list], None] | None = None,
              loop: Callable[[list], object] | None = None) -> int:  # fmt: skip
    """
    Init rclpy, build the nodes (each factory called with no arguments, in order), hand them
    to ``wire`` (the container's in-process links), apply the ``thread_priority`` and
    ``cpu_affinity`` of the node ``loop(nodes)`` picks (default: the first) to this thread,
    the one that spins (:func:`scheduling.schedule_loop`: once, logged), spin them on one
    executor until SIGINT
    (Ctrl-C), SIGTERM or an external shutdown, clean up, exit 0. A bad parameter (ValueError
    from a constructor) is reported by name and exits with status 2.

    Signals only set a flag that the spin loop checks between callbacks (every 0.1 s at
    the latest): rclpy's own handler would shut the context down while a callback may still
    be publishing, and an exception raised from a handler can surface inside rclpy's C++
    layer as an unrelated RuntimeError. SIGINT is handled explicitly because a process
    started in the background by a shell inherits SIGINT ignored.

    The executor (``executor_class``) is rclpy's EventsExecutor, the cheapest here (an idle
    spin_once costs ~70 us against ~270 us for the SingleThreadedExecutor), driven by a
    spin_once loop because its spin() busy-loops at 100 % of a core and does not return on
    shutdown.

    ``PUMA560_TRACEMALLOC=DIR`` in the environment (opt-in, for finding what grows):
    tracemalloc snapshots of the process into DIR, periodically and at exit
    (:mod:`puma560_control.nodes.heap_trace`); a bad value of its variables exits 2.
    """
    prog = '+'.join(getattr(f, '__name__', 'node') for f in factories)
    try:
        heap = HeapSnapshots.from_env(prog)
    except ValueError as exc:
        print(f'{prog}: bad environment: {exc}', file=sys.stderr)
        return 2
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        for factory in factories:
            nodes.append(factory())
        if wire is not None:
            wire(nodes)
        schedule_loop(nodes, nodes[0] if loop is None else loop(nodes))
    except ValueError as exc:
        name = getattr(factories[len(nodes)] if len(nodes) < len(factories) else None,
                       '__name__', 'container')  # fmt: skip
        print(f'{name}: bad parameter: {exc}', file=sys.stderr)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = executor_class()
    for node in nodes:
        executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
            if heap is not None:
                heap.poll()
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        if heap is not None:
            heap.close()
    return 0
