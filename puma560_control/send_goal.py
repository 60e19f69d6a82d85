"""
``send_goal``: publish a joint-space goal (trajectory_msgs/JointTrajectory) to the servo,
and optionally wait until the arm has settled.

    send_goal --deg 45 -30 60 30 45 60 --time 2            # one point, reached at 2 s
    send_goal --deg 45 -30 60 30 45 60 --time 2 \\
              --deg 0 0 0 0 0 0 --time 4 --wait            # two points, then wait
    send_goal --rad 0.1 0 0 0 0 0 --time 1 --wait --tolerance-deg 0.2

Each ``--deg``/``--rad`` adds a point (six joint values) and each ``--time`` gives the
time_from_start [s] of the point before it. With ``--wait`` it follows the arm's
``joint_states/decimated`` (250 Hz; ``--state-topic joint_states`` for an arm without it)
until the goal's last time has passed and every joint is within ``--tolerance-deg`` of the
goal's last point and slower than ``--settle-speed-deg`` per second, then prints the final
error against that point per joint; it exits 1 if that does not happen within ``--timeout``
seconds. Before publishing it waits until the servo subscribes and runs its loop (its first
``~/error`` message), so a goal is neither lost nor rejected for want of a joint state.
It imports only the shared contract (no node, no model): a CLI that starts quickly.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .contract import (
    GOAL_QOS,
    JOINT_NAMES,
    JOINT_STATES_DECIMATED,
    JOINT_TRAJECTORY,
    stream_qos,
    trajectory_msg,
)
from .state_input import JointStateInput

__all__ = ['main', 'parse_args']


class _Points(argparse.Action):
    def __call__(self, parser, ns, values, option_string=None):
        vals = np.asarray(values, dtype=float)
        if option_string == '--deg':
            vals = np.deg2rad(vals)
        ns.points.append(vals)


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='send_goal', description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--deg', nargs=6, type=float, action=_Points, metavar='Q',
                    help='a point, six joint angles [deg]')  # fmt: skip
    ap.add_argument('--rad', nargs=6, type=float, action=_Points, metavar='Q',
                    help='a point, six joint angles [rad]')  # fmt: skip
    ap.add_argument('--time', type=float, action='append', default=[], dest='times',
                    help='time_from_start of the preceding point [s]')  # fmt: skip
    ap.add_argument('--wait', action='store_true', help='wait until settled, print the error')
    ap.add_argument('--tolerance-deg', type=float, default=0.5)
    ap.add_argument('--settle-speed-deg', type=float, default=1.0)
    ap.add_argument('--timeout', type=float, default=60.0, help='[s] of wall time')
    ap.add_argument('--servo', default='servo_node', help='name of the servo node')
    ap.add_argument('--state-topic', default=JOINT_STATES_DECIMATED,
                    help='joint states to follow with --wait')
    ap.add_argument('--subscribers', type=int, default=1,
                    help='wait until this many subscribers of joint_trajectory are matched '
                    '(e.g. 2: the servo and a recorder; a goal is not resent to a late one)')
    ap.set_defaults(points=[])
    args, ros_args = ap.parse_known_args(argv)
    if not args.points:
        ap.error('give at least one point (--deg or --rad)')
    if len(args.times) != len(args.points):
        ap.error(f'{len(args.points)} point(s) but {len(args.times)} --time value(s)')
    return args, ros_args


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init(args=['send_goal', *ros_args])
    node = Node('send_goal')
    log = node.get_logger()
    try:
        pub = node.create_publisher(JointTrajectory, JOINT_TRAJECTORY, GOAL_QOS)
        state = JointStateInput(JOINT_NAMES)
        running = []
        qos = stream_qos('best_effort')
        error_sub = node.create_subscription(JointState, f'/{args.servo}/error',
                                             running.append, qos)  # fmt: skip
        deadline = time.monotonic() + args.timeout
        # The servo rejects a goal before it has a joint state: wait until it subscribes
        # and runs its loop (it publishes ~/error only then).
        # every subscriber asked for, and every one discovered so far (a recorder, say),
        # matched: a volatile goal is not resent to a reader matched after it was published
        want = max(args.subscribers, 1)
        while (pub.get_subscription_count() < max(want, node.count_subscribers(JOINT_TRAJECTORY))
               or not running):  # fmt: skip
            if time.monotonic() > deadline:
                log.error(f'timed out waiting for {args.servo} to subscribe and run its '
                          'loop (are arm_sim and servo_node running?)')
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_subscription(error_sub)
        pub.publish(trajectory_msg(args.points, args.times))
        log.info(f'sent a goal of {len(args.points)} point(s) over {args.times[-1]:g} s')
        if not args.wait:
            time.sleep(0.2)  # let the reliable writer deliver before the process ends
            return 0
        node.create_subscription(JointState, args.state_topic, state.accept, qos)
        t_sent = time.monotonic()
        goal = np.asarray(args.points[-1], dtype=float)
        tol = np.deg2rad(args.tolerance_deg)
        speed = np.deg2rad(args.settle_speed_deg)
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() - t_sent < args.times[-1] or not state.valid:
                continue
            err = goal - state.q
            if np.all(np.abs(err) < tol) and np.all(np.abs(state.qd) < speed):
                print('settled: error to the goal [deg] '
                      + ' '.join(f'{x:+.4f}' for x in np.rad2deg(err)) + '; position [deg] '
                      + ' '.join(f'{x:.3f}' for x in np.rad2deg(state.q)))  # fmt: skip
                return 0
        log.error('the arm did not settle within the timeout')
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
