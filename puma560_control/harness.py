"""
The closed loop in one process, in lockstep simulated time: ``arm_sim``, ``dynamics_node``
and ``servo_node`` on one executor with a private rclpy Context, for tests and benchmarks.

    with LockstepLoop(servo={'mode': 'pd'}) as loop:
        loop.send_goal([[45, -30, 60, 30, 45, 60]], [2.0], degrees=True)
        loop.run_until(3.0)
        rec = loop.record()          # per servo period: t, q, qd, q_ref, qd_ref, command

The nodes talk over DDS exactly as in separate processes; only the executor is shared.
The arm advances one period when the servo's command arrives, so results do not depend on
the machine's speed or load.
"""

from __future__ import annotations

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .arm_sim import JOINT_NAMES, ArmSim
from .dynamics_node import DynamicsNode
from .servo_node import ServoNode

__all__ = ['LockstepLoop', 'trajectory_msg', 'STANDARD_TARGET_DEG', 'run_standard_motion',
           'tracking_stats']


def trajectory_msg(points, times, names=JOINT_NAMES, degrees: bool = False,
                   velocities=None) -> JointTrajectory:  # fmt: skip
    """A JointTrajectory through ``points`` (K, 6) reached at ``times`` (K,) [s]."""
    msg = JointTrajectory()
    msg.joint_names = list(names)
    for k, (pos, t) in enumerate(zip(points, times, strict=True)):
        pos = np.deg2rad(pos) if degrees else np.asarray(pos, dtype=float)
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in pos]
        if velocities is not None:
            pt.velocities = [float(x) for x in velocities[k]]
        sec = int(np.floor(t))
        pt.time_from_start = Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))
        msg.points.append(pt)
    return msg


# The standard motion (control issue): from the zero pose to this configuration in 2 s, hold,
# and back to zero in 2 s.
STANDARD_TARGET_DEG = (45.0, -30.0, 60.0, 30.0, 45.0, 60.0)
STANDARD_SCHEDULE = ((0.1, STANDARD_TARGET_DEG, 2.0), (3.0, (0.0,) * 6, 2.0))
STANDARD_END = 6.0  # [s] simulated


def _overrides(d: dict | None) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in (d or {}).items()]


class LockstepLoop:
    """The three nodes in lockstep (module docstring). ``dynamics=False`` leaves the
    dynamics node out (for ``local_model`` servos or fault tests)."""

    def __init__(self, arm: dict | None = None, servo: dict | None = None,
                 dynamics: dict | None | bool = None):  # fmt: skip
        self.context = Context()
        rclpy.init(context=self.context)
        try:
            arm_p = {'clock_mode': 'lockstep', 'lockstep_timeout_s': 1.0, **(arm or {})}
            servo_p = {'trigger': 'joint_state', 'log_period_s': 0.0, **(servo or {})}
            self.arm = ArmSim(context=self.context, parameter_overrides=_overrides(arm_p))
            self.servo = ServoNode(context=self.context,
                                   parameter_overrides=_overrides(servo_p))  # fmt: skip
            self.servo.record = []
            self.dynamics = None
            self.executor = EventsExecutor(context=self.context)
            if dynamics is not False:
                self.add_dynamics(dynamics if isinstance(dynamics, dict) else None)
            self.client = Node('goal_sender', context=self.context)
            self.goal_pub = self.client.create_publisher(JointTrajectory, 'joint_trajectory', 10)
            for node in (self.arm, self.servo, self.client):
                self.executor.add_node(node)
        except BaseException:
            self.close()
            raise

    def add_dynamics(self, params: dict | None = None) -> DynamicsNode:
        p = {'trigger': 'joint_state', **(params or {})}
        self.dynamics = DynamicsNode(context=self.context, parameter_overrides=_overrides(p))
        self.executor.add_node(self.dynamics)
        return self.dynamics

    def remove_dynamics(self) -> None:
        if self.dynamics is not None:
            self.executor.remove_node(self.dynamics)
            self.dynamics.destroy_node()
            self.dynamics = None

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.arm.plant.time

    def spin_until(self, predicate, wall_timeout: float = 60.0) -> None:
        import time

        deadline = time.monotonic() + wall_timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f'condition not met within {wall_timeout} s of wall time '
                                   f'(simulated time {self.time:.3f} s)')  # fmt: skip
            self.executor.spin_once(timeout_sec=0.05)

    def run_until(self, t: float, wall_timeout: float = 120.0) -> None:
        """Spin until the simulated time reaches t [s]."""
        self.spin_until(lambda: self.time >= t - 1e-12, wall_timeout)

    def send(self, msg: JointTrajectory) -> str:
        """Publish a goal and spin until the servo decided: 'accepted' or 'rejected'."""
        stats = self.servo.stats
        before = (stats['goals'], stats['rejected_goals'])
        self.spin_until(lambda: self.goal_pub.get_subscription_count() > 0, 10.0)
        self.goal_pub.publish(msg)
        self.spin_until(lambda: (stats['goals'], stats['rejected_goals']) != before, 10.0)
        return 'accepted' if stats['goals'] != before[0] else 'rejected'

    def send_goal(self, points, times, degrees: bool = False) -> str:
        return self.send(trajectory_msg(points, times, degrees=degrees))

    def record(self) -> dict[str, np.ndarray]:
        """Per servo period: t (N,), q, qd, q_ref, qd_ref, qdd_ref, command (N, 6)."""
        rows = self.servo.record
        keys = ('t', 'q', 'qd', 'q_ref', 'qd_ref', 'qdd_ref', 'command')
        if not rows:
            return {k: np.empty((0,) if k == 't' else (0, 6)) for k in keys}
        return {k: np.array([r[i] for r in rows]) for i, k in enumerate(keys)}

    def close(self) -> None:
        ex = getattr(self, 'executor', None)
        if ex is not None:
            ex.shutdown()
        for name in ('client', 'dynamics', 'servo', 'arm'):
            node = getattr(self, name, None)
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_standard_motion(arm: dict | None = None, servo: dict | None = None,
                        dynamics: dict | None | bool = None) -> dict[str, np.ndarray]:  # fmt: skip
    """The standard motion in lockstep; returns :meth:`LockstepLoop.record`."""
    with LockstepLoop(arm=arm, servo=servo, dynamics=dynamics) as loop:
        for t, target, duration in STANDARD_SCHEDULE:
            loop.run_until(t)
            if loop.send_goal([target], [duration], degrees=True) != 'accepted':
                raise RuntimeError('the standard goal was rejected')
        loop.run_until(STANDARD_END)
        return loop.record()


def tracking_stats(rec: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per joint: max |e| and RMS e [rad] over the record (e = q_ref - q)."""
    e = rec['q_ref'] - rec['q']
    return {'max': np.abs(e).max(axis=0), 'rms': np.sqrt(np.mean(e**2, axis=0))}
