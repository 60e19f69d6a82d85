"""
The terms' freshness policy alone (puma560_control.servo.terms_policy): received terms
while fresh, the local model's otherwise; each stale episode logged once with its return,
short flapping episodes only counted; received terms checked on arrival and refused with
their reason. No ROS.
"""

import dataclasses

import numpy as np

from puma560_control.servo.servo_stats import ServoStats
from puma560_control.servo.terms_policy import FLAP_S, Freshness, TermsPolicy
from puma560_control.servo.validation import RejectionLog
from puma560_control.wire.task_terms import TaskSource
from puma560_control.wire.terms_msg import DynamicsTerms
from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import DAMPING_ONSET, MAX_DAMPING, task_terms
from puma560_dynamics.tool_kinematics import ToolKinematics

MODEL = ExplicitModel('full', 'table_a3')
KIN = ToolKinematics()
Q = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
STALE = 0.02  # [s]


class Log:
    def __init__(self):
        self.lines = []
        self.info = lambda m: self.lines.append(('info', m))
        self.warn = lambda m: self.lines.append(('warn', m))
        self.error = lambda m: self.lines.append(('error', m))


def policy(local_model=False, kin=KIN):
    log, stats = Log(), ServoStats()
    rejections = RejectionLog(log.warn, clock=lambda: 0.0)
    p = TermsPolicy(MODEL, kin, DAMPING_ONSET, MAX_DAMPING, local_model, STALE, log, stats,
                    rejections)  # fmt: skip
    return p, log, stats, rejections


def received(stamp, q=Q, with_task=False):
    """Terms that are not the local model's at the state's q (another q), to tell them."""
    A, B, C, g = MODEL.terms(q)
    task = task_terms(KIN, A, q, DAMPING_ONSET, MAX_DAMPING) if with_task else None
    source = TaskSource.of(KIN.tool, DAMPING_ONSET, MAX_DAMPING).values() if with_task else None
    return DynamicsTerms(stamp, q, A, B, C, g, task, source)


def test_fresh_terms_are_used_stale_ones_replaced_by_the_local_model():
    p, log, stats, _ = policy()
    q_other = Q + 0.2
    assert p.take_terms(received(1.0, q_other))
    A, *_ = p.current(Q, 1.0 + 0.5 * STALE)  # within the margin: fresh
    np.testing.assert_array_equal(A, p.terms.A)
    A, *_ = p.current(Q, 1.0 + STALE + 1e-3)
    np.testing.assert_array_equal(A, MODEL.A(Q))  # the model at the state's q
    assert stats['local_evaluations'] == 1 and stats['stale_events'] == 1
    assert log.lines[-1][0] == 'warn' and '0.021 s old' in log.lines[-1][1]
    A, *_ = p.current(Q, 0.99)  # a stamp ahead of the state within the margin is fresh
    np.testing.assert_array_equal(A, p.terms.A)
    assert log.lines[-1] == ('info', 'fresh dynamics_terms again: using them')


def test_terms_ahead_of_the_state_and_none_at_all_are_stale():
    p, log, stats, _ = policy()
    p.current(Q, 0.5)
    assert 'none received' in log.lines[-1][1]
    p, log, stats, _ = policy()
    p.take_terms(received(2.0))
    p.current(Q, 1.0)  # the terms are 1 s ahead of this state
    assert 'stamped 1.000 s ahead of the joint state' in log.lines[-1][1]
    assert stats['stale_events'] == 1 and stats['local_evaluations'] == 1


def test_local_model_always_evaluates_here():
    p, log, stats, _ = policy(local_model=True)
    p.take_terms(received(1.0, Q + 0.2))
    A, *_ = p.current(Q, 1.0)
    np.testing.assert_array_equal(A, MODEL.A(Q))
    tt = p.current_task(Q, 1.0)
    np.testing.assert_array_equal(tt.J, KIN.jacobian(Q))
    assert stats['local_evaluations'] == 1 and stats['task_local_evaluations'] == 1
    assert stats['stale_events'] == 0 and not log.lines  # not an episode: the configuration


def test_flapping_episodes_are_counted_not_logged():
    fr_log, stats = Log(), {'stale_events': 0}
    f = Freshness('dynamics_terms', 'evaluating locally', fr_log, stats, 'stale_events')
    assert not f.fresh(None, 0.0, STALE)  # the first episode is logged
    assert f.fresh(1.0, 1.0, STALE)
    t = 1.0
    for _ in range(3):  # stale again after a fresh spell shorter than FLAP_S
        t += 0.5 * FLAP_S
        assert not f.fresh(t - 1.0, t, STALE)
        assert f.fresh(t, t, STALE)
    assert stats['stale_events'] == 4
    warns = [m for lv, m in fr_log.lines if lv == 'warn']
    assert len(warns) == 1
    t += 2.0 * FLAP_S  # a long fresh spell: the next episode is logged with the count
    assert not f.fresh(t - 1.0, t, STALE)
    assert '(3 short episodes since the last report)' in fr_log.lines[-1][1]


def test_bad_terms_are_refused_with_their_reason_and_the_previous_kept():
    p, _, stats, rejections = policy()
    good = received(1.0)
    assert p.take_terms(good)
    bad = dataclasses.replace(received(2.0), A=np.full((6, 6), np.nan))
    assert not p.take_terms(bad)
    assert p.terms is good and stats['rejected_terms'] == 1
    assert 'dynamics_terms' in rejections.last_reason


def test_task_terms_of_another_tool_are_refused():
    """The source the terms carry is compared, not J re-computed: terms marked with another
    tool are refused, and the same terms marked with the servo's tool are taken."""
    T = np.eye(4)
    T[2, 3] = 0.1  # the configuration node's tool 0.1 m out along z6; the servo has none
    other = ToolKinematics(tool=T)
    A, B, C, g = MODEL.terms(Q)
    tt = task_terms(other, A, Q, DAMPING_ONSET, MAX_DAMPING)
    p, _, stats, rejections = policy()
    theirs = TaskSource.of(T, DAMPING_ONSET, MAX_DAMPING).values()
    assert not p.take_terms(DynamicsTerms(1.0, Q, A, B, C, g, tt, theirs))
    assert p.task is None and stats['rejected_task_terms'] == 1
    assert 'tool_offset' in rejections.last_reason['task_terms']
    assert p.terms is not None  # the joint-space terms of the message are still good
    mine = received(1.0, with_task=True)
    assert p.take_terms(mine)
    assert p.task_stamp == 1.0 and p.current_task(Q, 1.0) is p.task
