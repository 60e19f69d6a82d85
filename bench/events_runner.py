"""
What-if for the loop benchmarks: run one of the nodes exactly as its console script does
(:func:`puma560_control.runner.run`), but spun by rclpy's ``EventsExecutor`` instead of the
``SingleThreadedExecutor``.

    .venv/bin/python bench/events_runner.py servo_node --ros-args --params-file ...

On this machine an idle ``SingleThreadedExecutor.spin_once`` of servo_node costs ~270 us
(it rebuilds the wait set of every subscription, timer and parameter service on each call),
so each callback of a 1 kHz node pays it; ``EventsExecutor`` (already used by the lockstep
harness) dispatches from C++ at ~70 us per callback. ``bench_servo_loop.py --executor
events`` measures the difference on the whole loop; this file only exists for that. Run
without arguments it prints this line and exits 0 (``make bench`` runs every bench/*.py).
"""

from __future__ import annotations

import importlib
import signal
import sys

NODES = {'arm_sim': 'ArmSim', 'dynamics_node': 'DynamicsNode', 'servo_node': 'ServoNode'}


def main(argv: list[str]) -> int:
    name, args = argv[0], argv[1:]
    node_class = getattr(importlib.import_module(f'puma560_control.{name}'), NODES[name])

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    rclpy.init(args=[name, *args], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class()
    except ValueError as exc:
        print(f'{node_class.__name__}: bad parameter: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = EventsExecutor()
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


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] in NODES:
        sys.exit(main(sys.argv[1:]))
    print(__doc__.strip().split('\n\n')[0].replace('\n', ' '))
