"""
What-if for the loop benchmarks: run one of the nodes exactly as its console script does
(:func:`puma560_control.runner.run`), but spun by rclpy's ``SingleThreadedExecutor``
instead of the shipped ``EventsExecutor``.

    .venv/bin/python bench/single_runner.py servo_node --ros-args --params-file ...

An idle ``SingleThreadedExecutor.spin_once`` of servo_node costs ~270 us here (it rebuilds
the wait set of every subscription, timer and parameter service on each call) against ~70 us
for the ``EventsExecutor``; ``bench_servo_loop.py --executor single`` measures what that
does to the whole loop. Run without arguments it prints this line and exits 0 (``make
bench`` runs every bench/*.py).
"""

from __future__ import annotations

import importlib
import sys

NODES = {'arm_sim': 'ArmSim', 'dynamics_node': 'DynamicsNode', 'servo_node': 'ServoNode'}


def main(argv: list[str]) -> int:
    from rclpy.executors import SingleThreadedExecutor

    from puma560_control.runner import run

    name, args = argv[0], argv[1:]
    node_class = getattr(importlib.import_module(f'puma560_control.{name}'), NODES[name])
    return run(node_class, [name, *args], executor_class=SingleThreadedExecutor)


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] in NODES:
        sys.exit(main(sys.argv[1:]))
    print(__doc__.strip().split('\n\n')[0].replace('\n', ' '))
