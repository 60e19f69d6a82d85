"""The console-script entry shared by the nodes (ros2/examples' main, once)."""

from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

__all__ = ['run']


def run(node_class, args=None, executor_class=EventsExecutor) -> int:
    """
    Init rclpy, build the node, spin until SIGINT (Ctrl-C), SIGTERM or an external
    shutdown, clean up, exit 0. A bad parameter (ValueError from the constructor) is
    reported by name and exits with status 2.

    Signals only set a flag that the spin loop checks between callbacks (every 0.1 s at
    the latest): rclpy's own handler would shut the context down while a callback may still
    be publishing, and an exception raised from a handler can surface inside rclpy's C++
    layer as an unrelated RuntimeError. SIGINT is handled explicitly because a process
    started in the background by a shell inherits SIGINT ignored.

    The executor (``executor_class``) is rclpy's EventsExecutor, the cheapest here (an idle
    spin_once costs ~70 us against ~270 us for the SingleThreadedExecutor;
    bench/bench_servo_loop.py), driven by a spin_once loop because its spin() does not return
    on shutdown.
    """
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class()
    except ValueError as exc:
        print(f'{node_class.__name__}: bad parameter: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = executor_class()
    executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
