"""
``send_goal``: publish a joint-space goal (trajectory_msgs/JointTrajectory) or a Cartesian
target (geometry_msgs/PoseStamped on ``target_pose``) to the servo, and optionally wait
until the arm has settled.

    send_goal --deg 45 -30 60 30 45 60 --time 2            # one point, reached at 2 s
    send_goal --deg 45 -30 60 30 45 60 --time 2 \\
              --deg 0 0 0 0 0 0 --time 4 --wait            # two points, then wait
    send_goal --rad 0.1 0 0 0 0 0 --time 1 --wait --tolerance-deg 0.2
    send_goal --pose 0.5729 0.4701 0.3611 -0.1576 0.588 0.2053 0.7663 --wait

Each ``--deg``/``--rad`` adds a point (six joint values) and each ``--time`` gives the
time_from_start [s] of the point before it. With ``--wait`` it follows the arm's
``joint_states/decimated`` (250 Hz; ``--state-topic joint_states`` for an arm without it)
until the goal's last time has passed and every joint is within ``--tolerance-deg`` of the
goal's last point and slower than ``--settle-speed-deg`` per second, then prints the final
error against that point per joint; it exits 1 if that does not happen within ``--timeout``
seconds. Before publishing it waits until the servo subscribes and runs its loop (its first
``~/error`` message), so a goal is neither lost nor rejected for want of a joint state.

``--pose X Y Z QX QY QZ QW [--frame base_link]`` sends one target: the pose of the tool
frame (position [m], quaternion x y z w) in ``--frame`` (``base_link``, frame 0 of Table A1,
the only frame the servo accepts by default). The servo plans the time-optimal straight
line itself, so there is no ``--time``. The zero pose is wrist-singular: from there the
servo refuses a target (reason ``start``); move away with a joint goal first. With
``--wait`` it judges settling against the servo's plan: it follows the servo's ``~/plan``
(latched: the plan swapped in last, its start and end time) and waits for the target's plan
(a newer Cartesian one than before sending), then until the joint states' stamp has passed
the plan's end and the tool pose, by forward kinematics (``--tool-offset X Y Z QX QY QZ
QW``, the servo's ``tool_offset``; default none), is within ``--tolerance-mm`` and
``--tolerance-deg`` of the target with every joint slower than ``--settle-speed-deg`` per
second, then prints the final position and orientation error; a pose passed on the way
along a long path is not taken for the end. It exits 1 at once if the servo logs that it
rejected the target (its reason is printed), or after ``--timeout`` seconds.

It imports only the shared contract (no node, no model; the kinematics only for
``--pose --wait``): a CLI that starts quickly.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from puma560_control.servo.state_input import JointStateInput
from puma560_control.wire.contract import (
    BASE_FRAME,
    GOAL_QOS,
    IDENTITY_TOOL,
    JOINT_NAMES,
    JOINT_STATES_DECIMATED,
    JOINT_TRAJECTORY,
    LATCHED_QOS,
    POSE_QOS,
    SERVO_PLAN,
    TARGET_POSE,
    pose_msg,
    stream_qos,
    trajectory_msg,
)

__all__ = ['main', 'parse_args', 'plan_of_target', 'settled_on_plan']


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
    ap.add_argument('--pose', nargs=7, type=float, metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ',
                                                            'QW'),
                    help='a Cartesian target: tool frame position [m] and quaternion')
    ap.add_argument('--frame', default=BASE_FRAME, help='frame_id of --pose')
    ap.add_argument('--tool-offset', nargs=7, type=float, default=list(IDENTITY_TOOL),
                    metavar='V', help="the servo's tool_offset, for --pose --wait")
    ap.add_argument('--tolerance-mm', type=float, default=1.0,
                    help='--pose --wait: position tolerance [mm]')
    ap.add_argument('--wait', action='store_true', help='wait until settled, print the error')
    ap.add_argument('--tolerance-deg', type=float, default=0.5,
                    help='joint tolerance [deg]; with --pose, the orientation tolerance')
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
    if args.pose is not None:
        if args.points or args.times:
            ap.error('--pose goes alone: no --deg, --rad or --time with it')
        if not np.isfinite(args.pose).all():
            ap.error('--pose values must be finite')
        return args, ros_args
    if not args.points:
        ap.error('give at least one point (--deg or --rad), or --pose')
    if len(args.times) != len(args.points):
        ap.error(f'{len(args.points)} point(s) but {len(args.times)} --time value(s)')
    return args, ros_args


_EXECUTORS: dict = {}


def _spin(node, timeout_sec: float = 0.05) -> None:
    """One event of ``node``, on an EventsExecutor of its own (about four times cheaper per
    spin than rclpy's global SingleThreadedExecutor: this CLI shares the machine with the
    loop it commands)."""
    ex = _EXECUTORS.get(node)
    if ex is None:
        from rclpy.experimental import EventsExecutor

        ex = _EXECUTORS[node] = EventsExecutor(context=node.context)
        ex.add_node(node)
    ex.spin_once(timeout_sec=timeout_sec)


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init(args=['send_goal', *ros_args])
    node = Node('send_goal')
    log = node.get_logger()
    try:
        pub = node.create_publisher(JointTrajectory, JOINT_TRAJECTORY, GOAL_QOS)
        pose_pub = node.create_publisher(PoseStamped, TARGET_POSE, POSE_QOS)
        if args.pose is not None:
            pub = pose_pub  # wait for the servo's target_pose subscription below
        state = JointStateInput(JOINT_NAMES)
        plans: list = []  # the servo's ~/plan messages (the latched one first)
        if args.pose is not None and args.wait:  # subscribed early: the latched plan arrives
            node.create_subscription(Float64MultiArray,
                                     f'/{args.servo}/{SERVO_PLAN.removeprefix("~/")}',
                                     lambda m: plans.append(tuple(m.data)), LATCHED_QOS)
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
            _spin(node)
        node.destroy_subscription(error_sub)
        if args.pose is not None:
            return _send_pose(node, pose_pub, args, state, deadline, plans)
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
            _spin(node)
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
        ex = _EXECUTORS.pop(node, None)
        if ex is not None:
            ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def plan_of_target(plans, seq_before: float) -> tuple | None:
    """The first ~/plan (seq, cartesian, start [s], end [s]) newer than ``seq_before`` that
    is Cartesian: the target's (the servo plans the newest target; a joint goal from
    another client would be joint), or None."""
    return next((p for p in plans if p[0] > seq_before and p[1] == 1.0), None)


def settled_on_plan(plan, stamp: float, dp: float, do: float, qd, tol_p: float, tol_o: float,
                    speed: float) -> bool:  # fmt: skip
    """Whether the arm holds the target: its plan known and over at the state's ``stamp``
    [s], the tool within tol_p [m] and tol_o [rad] (dp, do), every joint slower than speed."""
    return (plan is not None and stamp >= plan[3] and dp < tol_p and do < tol_o
            and bool(np.all(np.abs(qd) < speed)))  # fmt: skip


def _send_pose(node: Node, pub, args, state: JointStateInput, deadline: float,
               plans: list) -> int:  # fmt: skip
    """Publish the --pose target; with --wait, follow the arm until it holds the pose at
    the end of the servo's plan."""
    log = node.get_logger()
    verdicts: list[str] = []
    servo = args.servo
    sent_at: list[float] = []

    def on_log(msg) -> None:
        # /rosout keeps a history for late subscribers: only what was logged after sending
        if (sent_at and msg.name.endswith(servo) and msg.stamp.sec + 1e-9 * msg.stamp.nanosec
                >= sent_at[0] - 0.05 and msg.msg.startswith('target_pose ')):  # fmt: skip
            verdicts.append(msg.msg)

    if args.wait:
        rosout = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
        node.create_subscription(Log, '/rosout', on_log, rosout)
        node.create_subscription(JointState, args.state_topic, state.accept,
                                 stream_qos('best_effort'))  # fmt: skip
    position, orientation = args.pose[:3], args.pose[3:]
    if args.wait:  # the latched plan, if the servo has one, before sending
        settle = time.monotonic() + 0.5
        while not plans and time.monotonic() < settle:
            _spin(node, 0.05)
    seq_before = plans[-1][0] if plans else 0.0
    sent_at.append(time.time())  # the servo's log stamps are ROS time = wall time
    pub.publish(pose_msg(position, orientation, args.frame))
    log.info(f'sent a target: position {position} m, orientation {orientation} in '
             f'{args.frame}')  # fmt: skip
    if not args.wait:
        time.sleep(0.2)  # let the reliable writer deliver before the process ends
        return 0
    from puma560_dynamics.rotations import matrix_from_quat, quat_angle, quat_from_matrix
    from puma560_dynamics.tool_kinematics import ToolKinematics

    tool = np.eye(4)
    tool[:3, :3] = matrix_from_quat(args.tool_offset[3:])
    tool[:3, 3] = args.tool_offset[:3]
    kin = ToolKinematics(tool=tool)
    p_goal = np.asarray(position, dtype=float)
    o_goal = np.asarray(orientation, dtype=float) / np.linalg.norm(orientation)
    tol_p, tol_o = 1e-3 * args.tolerance_mm, np.deg2rad(args.tolerance_deg)
    speed = np.deg2rad(args.settle_speed_deg)
    while time.monotonic() < deadline:
        _spin(node)
        rejected = [v for v in verdicts if v.startswith('target_pose rejected')]
        if rejected:
            print(rejected[0])
            return 1
        if not state.valid:
            continue
        plan = plan_of_target(plans, seq_before)
        T = kin.fk(state.q)
        dp = float(np.linalg.norm(T[:3, 3] - p_goal))
        do = quat_angle(quat_from_matrix(T[:3, :3]), o_goal)
        if settled_on_plan(plan, state.stamp, dp, do, state.qd, tol_p, tol_o, speed):
            print(f'settled: tool pose error {1e3 * dp:.4f} mm, {np.rad2deg(do):.5f} deg; '
                  'position [m] ' + ' '.join(f'{x:.5f}' for x in T[:3, 3]) + '; joints [deg] '
                  + ' '.join(f'{x:.3f}' for x in np.rad2deg(state.q)))  # fmt: skip
            return 0
    seen = '' if verdicts else ' (no verdict of the servo seen)'
    if plan_of_target(plans, seq_before) is None:
        seen += f' (no plan of the target on /{servo}/plan)'
    log.error('the arm did not reach the target within the timeout' + seen)
    return 1


if __name__ == '__main__':
    sys.exit(main())
