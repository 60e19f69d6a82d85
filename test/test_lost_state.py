"""
The lost-state policy alone (puma560_control.servo.lost_state.LostStatePolicy), on a clock
the test moves: nothing while states come; after the timeout the gravity command at the last
measured q for the hold, then zero once, then silence; goals refused meanwhile. No ROS.
"""

import numpy as np
import pytest

from puma560_control.servo.lost_state import LostStatePolicy
from puma560_control.servo.state_input import JointStateInput
from puma560_control.servo.trajectory import GoalRejected

NAMES = [f'joint_{i}' for i in range(1, 7)]
Q = np.array([0.1, -0.5, 0.9, 0.0, 0.4, 0.0])


class Log:
    def __init__(self):
        self.lines = []
        self.info = self.warn = self.error = self.lines.append


def policy(timeout=0.5, hold=1.0):
    clock = [0.0]
    state = JointStateInput(NAMES, restart_after_s=timeout, clock=lambda: clock[0])
    stats = {'state_lost_events': 0, 'hold_commands': 0}
    log = Log()
    p = LostStatePolicy(state, timeout, hold, lambda q: 10.0 * q, log, stats,
                        clock=lambda: clock[0])  # fmt: skip
    return p, state, clock, stats, log


def test_nothing_before_the_first_state_and_while_states_come():
    p, state, clock, stats, _ = policy()
    clock[0] = 100.0
    assert p.watch() is None  # no state ever: nothing to hold
    with pytest.raises(GoalRejected, match='no joint state received yet'):
        p.gate()
    assert state.accept_values(Q.copy(), np.zeros(6), 1) is None
    clock[0] = 100.5  # exactly the timeout: not yet lost
    assert p.watch() is None and not p.lost
    p.gate()  # a goal may be taken
    assert stats == {'state_lost_events': 0, 'hold_commands': 0}


def test_gravity_hold_then_zero_once_then_silence():
    p, state, clock, stats, log = policy(timeout=0.5, hold=1.0)
    state.accept_values(Q.copy(), np.zeros(6), 1)
    clock[0] = 0.6
    hold = p.watch()
    np.testing.assert_array_equal(hold, 10.0 * Q)  # the gravity command at the last q
    assert p.lost and p.lost_since == 0.6 and stats['state_lost_events'] == 1
    assert 'holding the gravity torque' in log.lines[-1]
    with pytest.raises(GoalRejected, match='joint_states lost'):
        p.gate()
    clock[0] = 1.59  # still within the hold (1.0 s from 0.6)
    np.testing.assert_array_equal(p.watch(), 10.0 * Q)
    assert stats['hold_commands'] == 2
    clock[0] = 1.6
    np.testing.assert_array_equal(p.watch(), np.zeros(6))
    assert p.released and 'zero torque commanded' in log.lines[-1]
    clock[0] = 5.0
    assert p.watch() is None and p.watch() is None  # silent: the brakes engage
    assert stats == {'state_lost_events': 1, 'hold_commands': 2}


def test_clear_when_states_return():
    p, state, clock, stats, _ = policy()
    state.accept_values(Q.copy(), np.zeros(6), 1)
    clock[0] = 2.0
    p.watch()
    p.watch(3.0)  # an explicit steady time: released
    assert p.released
    p.clear()
    assert not p.lost and not p.released
    clock[0] = 3.05
    state.accept_values(Q.copy(), np.zeros(6), 2)
    assert p.watch(3.1) is None  # 0.05 s after the state: not lost
    p.gate()
