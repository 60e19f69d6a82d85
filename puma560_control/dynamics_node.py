"""
``dynamics_node``: the configuration-dependent terms A(q), B(q), C(q), g(q) at a slow rate.

The decomposition of the paper's section 3 and Table 2: configuration changes more slowly
than velocity and acceleration, so the terms that depend only on q are computed at
``rate_hz`` (default 250, once per four servo periods) while the servo multiplies them by the
velocities and accelerations at its own, faster rate.

Subscribes ``joint_states`` (sensor_msgs/JointState; names in any order, mapped; reliable,
depth 1 with the timer trigger, 10 with the joint_state trigger: :mod:`arm_sim`'s QoS). A
bad state (NaN/inf, wrong lengths, missing, duplicate or unknown names, a stamp going
backwards) is rejected with a log throttled per reason and changes nothing: the terms keep
being computed at the last valid state.
Publishes ``dynamics_terms`` (std_msgs/Float64MultiArray, layout in
:mod:`puma560_control.terms_msg`: the terms with the configuration and the stamp of the
joint state they were computed at), reliable, depth 1: the servo needs only the newest.

Triggers (parameter ``trigger``): ``timer`` evaluates on a timer at ``rate_hz`` (ROS time,
so simulated time with ``use_sim_time``); ``joint_state`` evaluates on the arrival of the
first joint state whose stamp reaches the next multiple of 1 / ``rate_hz``, so in lockstep
simulation the configurations used are exactly determined by the simulated time.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from puma560_dynamics import ExplicitModel

from .arm_sim import INPUT_QOS, JOINT_NAMES, STATE_QOS
from .node_params import Param, declare_parameters, length, one_of, positive
from .runner import run
from .state_input import Decimator, JointStateInput
from .terms_msg import pack_terms
from .validation import RejectionLog

__all__ = ['DynamicsNode', 'main', 'PARAMS']

PARAMS = [
    Param('rate_hz', 250.0, 'evaluation rate of A, B, C, g [Hz]', 'float', positive),
    Param('variant', 'full', "model: 'full' or 'abbreviated' (Tables A4-A7)", 'str',
          one_of('full', 'abbreviated')),
    Param('constants', 'table_a3', "'table_a3' (printed) or 'measured' (Table A2 on the "
          'measured parameters)', 'str', one_of('table_a3', 'measured')),
    Param('trigger', 'timer', "'timer' or 'joint_state' (module docstring)", 'str',
          one_of('timer', 'joint_state')),
    Param('joint_names', JOINT_NAMES, 'expected joint names, in model order', 'strs',
          length(6)),
]  # fmt: skip


class DynamicsNode(Node):
    """Publishes the configuration-dependent terms (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('dynamics_node', **kwargs)
        p = declare_parameters(self, PARAMS)
        self.model = ExplicitModel(p['variant'], p['constants'])
        self.period = 1.0 / p['rate_hz']
        self.state = JointStateInput(p['joint_names'])
        self.rejections = RejectionLog(self.get_logger().warn)
        self.published = 0
        self.schedule = Decimator(self.period)
        self.pub = self.create_publisher(Float64MultiArray, 'dynamics_terms', STATE_QOS)
        self.by_state = p['trigger'] == 'joint_state'
        self.create_subscription(JointState, 'joint_states', self._on_state,
                                 INPUT_QOS if self.by_state else STATE_QOS)  # fmt: skip
        if not self.by_state:
            self.create_timer(self.period, self._evaluate)
        self.model.terms(np.zeros(6))  # compile before the first period
        self.get_logger().info(f'dynamics_node: {self.model!r} at {p["rate_hz"]:g} Hz '
                               f'({p["trigger"]})')  # fmt: skip

    def _on_state(self, msg: JointState) -> None:
        restarts = self.state.restarts
        reason = self.state.accept(msg)
        if reason:
            self.rejections.reject('joint_states', reason)
            return
        if self.state.restarts != restarts:
            self.schedule.reset()
            self.get_logger().warn('joint_states: no valid state for '
                                   f'{self.state.restart_after_s:g} s, then an older stamp: '
                                   'taking the stream as restarted')  # fmt: skip
        if self.by_state and self.schedule.due(self.state.stamp):
            self._evaluate()

    def _evaluate(self) -> None:
        if not self.state.valid:
            return
        q = self.state.q
        A, B, C, g = self.model.terms(q)
        self.pub.publish(pack_terms(A, B, C, g, q, self.state.stamp))
        self.published += 1


def main(args=None) -> int:
    return run(DynamicsNode, args)


if __name__ == '__main__':
    sys.exit(main())
