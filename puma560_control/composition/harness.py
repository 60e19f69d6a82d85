"""
The closed loop in one process, in lockstep simulated time: ``arm_sim``, ``dynamics_node``
and ``servo_node`` on one executor with a private rclpy Context, for tests and benchmarks.

    with LockstepLoop(servo={'mode': 'pd'}, plant='mujoco') as loop:   # plant: explicit | mujoco
        loop.send_goal([[45, -30, 60, 30, 45, 60]], [2.0], degrees=True)
        loop.run_until(3.0)
        rec = loop.record()          # per servo period: t, q, qd, q_ref, qd_ref, command
        loop.send_pose([0.5, 0.3, 0.4], [0, 0, 0, 1])   # target_pose: 'accepted' or 'rejected'

The nodes talk over DDS exactly as in separate processes; only the executor is shared.
The arm advances one period when the servo's command arrives, so results do not depend on
the machine's speed or load. The loop starts as soon as the nodes have discovered each
other: the arm joins the executor only then and re-sends its first state, so that however
long the nodes took to build, the first period is t = 0. Wall time enters only through
the arm's ``lockstep_timeout_s`` (1 s here): a command that takes longer is not waited
for (the arm advances with the held one, and the run is another run). Nothing in the
nodes compiles after they are built (each loads its numba code at start-up, or compiles
it on a cold cache), so only the caller can cause that: between building the loop and
spinning it, or between two spins, compute nothing that takes that long.

Fault injection (test/test_robustness.py): :meth:`LockstepLoop.publish` sends any message
on any topic from the ``client`` node, :meth:`LockstepLoop.messages` records a topic,
:attr:`LockstepLoop.logs` collects every node's log lines from ``/rosout``;
:meth:`stop_servo` / :meth:`start_servo` destroy and re-create the servo,
:meth:`remove_dynamics` / :meth:`add_dynamics` the dynamics node, and :meth:`pause_arm` /
:meth:`resume_arm` freeze the arm (taken off the executor: no state, no time) and bring it
back, re-sending its current state.
"""

from __future__ import annotations

import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Log
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Empty
from trajectory_msgs.msg import JointTrajectory

from puma560_control.nodes.arm_sim import ArmSim
from puma560_control.nodes.dynamics_node import DynamicsNode
from puma560_control.nodes.node_params import check_must_equal
from puma560_control.nodes.servo_node import ServoNode
from puma560_control.wire.contract import (
    BASE_FRAME,
    GOAL_QOS,
    JOINT_TRAJECTORY,
    POSE_QOS,
    TARGET_POSE,
    pose_msg,
    stream_qos,
    trajectory_msg,
)

__all__ = ['LockstepLoop', 'trajectory_msg', 'pose_msg', 'STANDARD_TARGET_DEG',
           'run_standard_motion', 'tracking_stats']


# The standard motion (control issue): from the zero pose to this configuration in 2 s, hold,
# and back to zero in 2 s.
STANDARD_TARGET_DEG = (45.0, -30.0, 60.0, 30.0, 45.0, 60.0)
STANDARD_SCHEDULE = ((0.1, STANDARD_TARGET_DEG, 2.0), (3.0, (0.0,) * 6, 2.0))
STANDARD_END = 6.0  # [s] simulated


def _overrides(d: dict | None) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in (d or {}).items()]


class LockstepLoop:
    """The three nodes in lockstep (module docstring). ``dynamics=False`` leaves the
    dynamics node out (for ``local_model`` servos or fault tests), ``servo=False`` the
    servo (the test then commands the arm itself). ``plant`` ('explicit' | 'mujoco') is
    arm_sim's ``plant`` parameter; None leaves it to ``arm`` (the node's default,
    explicit)."""

    def __init__(self, arm: dict | None = None, servo: dict | None | bool = None,
                 dynamics: dict | None | bool = None, plant: str | None = None,
                 check_shared: bool = True):  # fmt: skip
        # check_shared=False: skip the start-up check of the parameters the servo and the
        # dynamics node must share, to test the servo's own defence against terms from a
        # node configured otherwise (separate processes, where no one checks at start-up)
        self.check_shared = check_shared
        self.context = Context()
        rclpy.init(context=self.context)
        try:
            arm_p = {'clock_mode': 'lockstep', 'lockstep_timeout_s': 1.0,
                     'command_qos': 'reliable', 'diagnostics_period_s': 0.0, **(arm or {})}
            if plant is not None:
                arm_p['plant'] = plant
            # In lockstep a wall-time gap between states is the machine being slow, not a
            # lost sensor: the servo's state timeout is as long as the arm's.
            self.servo_params = {'trigger': 'joint_state', 'log_period_s': 0.0,
                                 'state_timeout_s': 1.0, 'state_qos': 'reliable',
                                 # task terms from the start: lockstep results do not depend
                                 # on when a late subscription matches
                                 'task_terms_on_demand': False,
                                 # targets planned in the callback, taken at once: lockstep
                                 # results do not depend on a thread's timing
                                 'planning': 'inline',
                                 'diagnostics_period_s': 0.0,
                                 **(servo if isinstance(servo, dict) else {})}  # fmt: skip
            self.logs: list[tuple[str, int, str]] = []  # (node, level, text) from /rosout
            self.servo_records: list[list] = []  # records of servos stopped by stop_servo
            self._publishers = {}
            self.executor = EventsExecutor(context=self.context)
            self.client = Node('goal_sender', context=self.context)
            rosout_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            self.client.create_subscription(Log, '/rosout', self._on_log, rosout_qos)
            self.goal_pub = self.client.create_publisher(JointTrajectory, JOINT_TRAJECTORY,
                                                         GOAL_QOS)  # fmt: skip
            self.pose_pub = self.client.create_publisher(PoseStamped, TARGET_POSE, POSE_QOS)
            self._drained = 0
            self._drain_pub = self.client.create_publisher(Empty, '~/drain', 10)
            self.client.create_subscription(Empty, '~/drain', self._on_drain, 10)
            self.executor.add_node(self.client)
            # The arm joins the executor only when the loop starts (_start): building the
            # other nodes takes wall time (seconds when numba compiles them on a cold
            # cache), and its lockstep timeout must not run out meanwhile.
            self.arm = ArmSim(context=self.context, parameter_overrides=_overrides(arm_p))
            self.servo = None
            if servo is not False:
                self.start_servo(wait=False)
            self.dynamics = None
            if dynamics is not False:
                self.add_dynamics(dynamics if isinstance(dynamics, dict) else None)
            self._start()
        except BaseException:
            self.close()
            raise

    def _on_drain(self, _msg) -> None:
        self._drained += 1

    def _on_log(self, msg: Log) -> None:
        self.logs.append((msg.name, int(msg.level), msg.msg))

    def log_lines(self, node: str, contains: str = '') -> list[str]:
        """Log lines of ``node`` (its name, e.g. 'servo_node') containing ``contains``."""
        return [text for name, _, text in self.logs if name == node and contains in text]

    def _start(self, wall_timeout: float = 10.0) -> None:
        """Check the parameters the servo and the dynamics node must share, wait until the
        nodes are matched, then put the arm on the executor and have it (re-)send its first
        state: the loop's first period is t = 0 however long the nodes took to build."""
        if self.check_shared and self.servo is not None and self.dynamics is not None:
            check_must_equal(self.servo, self.dynamics)

        def matched():
            ok = self.arm.state_pub.get_subscription_count() >= (self.servo is not None)
            if self.dynamics is not None:
                ok = ok and self.arm.decimated_pub.get_subscription_count() >= 1
            if self.servo is not None:
                ok = ok and self.servo.cmd_pub.get_subscription_count() >= 1
                if self.dynamics is not None:
                    ok = ok and self.dynamics.pub.get_subscription_count() >= 1
                    if self.dynamics.with_task_terms and self.servo.task_always:
                        ok = ok and self.dynamics.task_requested
            return ok

        self.spin_until(matched, wall_timeout)
        self.executor.add_node(self.arm)
        self.arm.publish_state()

    def _take_off(self, node: Node) -> None:
        """Take a node off the executor for good. Events it had queued still run (on the
        live node): spin until a marker published now has come through, after them."""
        self.executor.remove_node(node)
        n = self._drained
        self._drain_pub.publish(Empty())
        self.spin_until(lambda: self._drained > n, 10.0)

    def add_dynamics(self, params: dict | None = None) -> DynamicsNode:
        p = {'trigger': 'joint_state', 'state_qos': 'reliable', 'diagnostics_period_s': 0.0,
             **(params or {})}
        self.dynamics = DynamicsNode(context=self.context, parameter_overrides=_overrides(p))
        self.executor.add_node(self.dynamics)
        return self.dynamics

    def remove_dynamics(self) -> None:
        if self.dynamics is not None:
            self._take_off(self.dynamics)
            self.dynamics.destroy_node()
            self.dynamics = None

    def start_servo(self, params: dict | None = None, wait: bool = True) -> ServoNode:
        """Create a servo (the loop's parameters, updated by ``params``) and spin until it
        is matched with the arm. The arm is not re-sent its state: the new servo takes over
        at the arm's next state (its lockstep timeout, if nobody else commands it)."""
        if self.servo is not None:
            raise RuntimeError('a servo is running: stop_servo() first')
        self.servo_params.update(params or {})
        self.servo = ServoNode(context=self.context,
                               parameter_overrides=_overrides(self.servo_params))  # fmt: skip
        self.servo.core.record = []
        self.executor.add_node(self.servo)
        if wait:
            self.spin_until(lambda: self.servo.cmd_pub.get_subscription_count() >= 1, 10.0)
        return self.servo

    def stop_servo(self) -> None:
        """Destroy the servo (as if its process died); its record goes to servo_records."""
        if self.servo is not None:
            self._take_off(self.servo)
            self.servo_records.append(self.servo.core.record)
            self.servo.destroy_node()
            self.servo = None

    def pause_arm(self) -> None:
        """Freeze the arm: off the executor, it neither receives nor publishes, and
        simulated time stands still (its joint_states stop). Taken off right after one of
        its periods, when no event of its own is queued."""
        steps = self.arm.steps
        self.spin_until(lambda: self.arm.steps != steps, 10.0)
        self._take_off(self.arm)

    def resume_arm(self) -> None:
        """Put the arm back and have it re-send its current state. The commands queued for
        it meanwhile are dropped: they were sent while its simulated time stood still, so
        none can be applied in its own period (a real arm applies each as it comes), and
        its first command is the servo's first after the return."""
        sub = self.arm.command_sub
        with sub.handle:
            while sub.handle.take_message(sub.msg_type, sub.raw) is not None:
                pass
        self.executor.add_node(self.arm)
        self.arm.publish_state()

    def publish(self, topic: str, msg, wall_timeout: float = 10.0) -> None:
        """Publish ``msg`` on ``topic`` from the client node (reliable, depth 10), once a
        subscriber is matched (the first time, this spins the loop until then)."""
        key = (topic, type(msg))
        pub = self._publishers.get(key)
        if pub is None:
            pub = self.client.create_publisher(type(msg), topic, stream_qos('reliable'))
            self._publishers[key] = pub
            self.spin_until(lambda: pub.get_subscription_count() > 0, wall_timeout)
        pub.publish(msg)

    def messages(self, topic: str, msg_type) -> list:
        """A list that fills with (steady time [s], message) of every message on topic."""
        out = []
        self.client.create_subscription(msg_type, topic,
                                        lambda m: out.append((time.monotonic(), m)),
                                        QoSProfile(depth=1000,
                                                   reliability=ReliabilityPolicy.RELIABLE))
        return out

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.arm.plant.time

    def spin_until(self, predicate, wall_timeout: float = 60.0) -> None:
        deadline = time.monotonic() + wall_timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f'condition not met within {wall_timeout} s of wall time '
                                   f'(simulated time {self.time:.3f} s)')  # fmt: skip
            self.executor.spin_once(timeout_sec=0.05)

    def spin_for(self, wall_s: float) -> None:
        """Spin for wall_s [s] of wall time (for steady-clock behaviour, e.g. timeouts)."""
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(end - time.monotonic(), 0.0)))

    def run_until(self, t: float, wall_timeout: float = 120.0) -> None:
        """Spin until the simulated time reaches t [s]."""
        self.spin_until(lambda: self.time >= t - 1e-12, wall_timeout)

    def send(self, msg) -> str:
        """Publish a goal (JointTrajectory) or a target (PoseStamped) and spin until the
        servo decided: 'accepted' or 'rejected'."""
        stats = self.servo.core.stats
        before = (stats['goals'], stats['rejected_goals'])
        pub = self.pose_pub if isinstance(msg, PoseStamped) else self.goal_pub
        self.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(msg)
        self.spin_until(lambda: (stats['goals'], stats['rejected_goals']) != before, 10.0)
        return 'accepted' if stats['goals'] != before[0] else 'rejected'

    def send_goal(self, points, times, degrees: bool = False) -> str:
        return self.send(trajectory_msg(points, times, degrees=degrees))

    def send_pose(self, position, orientation, frame_id: str = BASE_FRAME) -> str:
        """A Cartesian target on ``target_pose``: the tool frame's position (3,) [m] and
        orientation (x, y, z, w) in frame_id; 'accepted' or 'rejected' (the reason is in
        ``servo.core.rejections.last_reason['target_pose']`` and the servo's log)."""
        return self.send(pose_msg(position, orientation, frame_id))

    def standard_motion(self) -> dict[str, np.ndarray]:
        """Run the standard motion (``STANDARD_SCHEDULE`` to ``STANDARD_END``) on this loop;
        returns :meth:`record`. RuntimeError if the servo rejects a goal."""
        for t, target, duration in STANDARD_SCHEDULE:
            self.run_until(t)
            if self.send_goal([target], [duration], degrees=True) != 'accepted':
                raise RuntimeError('the standard goal was rejected')
        self.run_until(STANDARD_END)
        return self.record()

    def record(self, rows: list | None = None) -> dict[str, np.ndarray]:
        """Per servo period: t (N,), q, qd, q_ref, qd_ref, qdd_ref, command (N, 6); of the
        running servo, or of ``rows`` (e.g. one of ``servo_records``)."""
        if rows is None:
            rows = self.servo.core.record if self.servo is not None else []
        keys = ('t', 'q', 'qd', 'q_ref', 'qd_ref', 'qdd_ref', 'command')
        if not rows:
            return {k: np.empty((0,) if k == 't' else (0, 6)) for k in keys}
        return {k: np.array([r[i] for r in rows]) for i, k in enumerate(keys)}

    def close(self) -> None:
        ex = getattr(self, 'executor', None)
        if ex is not None:
            ex.shutdown()
        for name in ('dynamics', 'servo', 'arm', 'client'):
            node = getattr(self, name, None)
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_standard_motion(arm: dict | None = None, servo: dict | None = None,
                        dynamics: dict | None | bool = None,
                        plant: str | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """The standard motion in lockstep on ``plant`` (None: the arm's default); returns
    :meth:`LockstepLoop.record`."""
    with LockstepLoop(arm=arm, servo=servo, dynamics=dynamics, plant=plant) as loop:
        return loop.standard_motion()


def tracking_stats(rec: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per joint: max |e| and RMS e [rad] over the record (e = q_ref - q)."""
    e = rec['q_ref'] - rec['q']
    return {'max': np.abs(e).max(axis=0), 'rms': np.sqrt(np.mean(e**2, axis=0))}
