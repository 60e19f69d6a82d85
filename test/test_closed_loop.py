"""
The closed loop in lockstep simulated time, all three nodes in one process (one executor,
private Context, DDS between them): the standard motion (zero pose -> (45, -30, 60, 30, 45,
60) deg in 2 s, hold, back in 2 s; 6 s simulated) on the default plant (measured
parameters, friction on) with the default controller (printed Table A3 constants).

Measured on this machine (README, "Results"), in degrees, max / RMS over the 6 s:
computed torque 0.020 / 0.0060 (joint 1, the worst), all joints RMS 0.0025; pd 0.23 overall
RMS (gravity sag on joint 2); pd_gravity 0.054. Thresholds below leave a margin of ~5x.
"""

import numpy as np
import pytest

from puma560_control.dac import DAC
from puma560_control.harness import (
    STANDARD_TARGET_DEG,
    LockstepLoop,
    run_standard_motion,
    tracking_stats,
    trajectory_msg,
)

pytestmark = pytest.mark.closed_loop


def overall_rms(rec) -> float:
    return float(np.sqrt(np.mean(tracking_stats(rec)['rms'] ** 2)))


@pytest.fixture(scope='module')
def runs():
    return {
        'computed_torque': run_standard_motion(),
        'pd': run_standard_motion(servo={'mode': 'pd'}, dynamics=False),
        'pd_gravity': run_standard_motion(servo={'mode': 'pd_gravity'}, dynamics=False),
        'local_model': run_standard_motion(servo={'local_model': True}, dynamics=False),
    }


def test_computed_torque_tracks_and_settles(runs):
    rec = runs['computed_torque']
    assert rec['t'][-1] >= 5.99  # every period of the 6 s was controlled
    stats = tracking_stats(rec)
    assert np.rad2deg(stats['max']).max() < 0.1
    assert np.rad2deg(stats['rms']).max() < 0.03
    # at the target (hold phase, t in [2.5, 3.0] s) and back at zero at the end
    hold = (rec['t'] > 2.5) & (rec['t'] < 3.0)
    np.testing.assert_allclose(np.rad2deg(rec['q'][hold]), np.tile(STANDARD_TARGET_DEG,
                               (hold.sum(), 1)), atol=0.05)  # fmt: skip
    np.testing.assert_allclose(np.rad2deg(rec['q'][-1]), 0.0, atol=0.02)
    assert np.abs(rec['qd'][-1]).max() < 1e-3  # settled [rad/s]


@pytest.mark.parametrize('mode', ['computed_torque', 'pd', 'pd_gravity', 'local_model'])
def test_every_effort_is_a_dac_code(runs, mode):
    cmd = runs[mode]['command']
    dac = DAC()
    counts = cmd / dac.lsb
    np.testing.assert_allclose(counts, np.rint(counts), rtol=0, atol=1e-9)
    assert np.all(counts >= -2048) and np.all(counts <= 2047)
    assert np.all(np.abs(cmd) <= dac.max_torque)
    assert len(np.unique(cmd[:, 1])) > 100  # the D/A really moved through many codes


def test_baselines_are_worse(runs):
    ct, pd, pdg = (overall_rms(runs[m]) for m in ('computed_torque', 'pd', 'pd_gravity'))
    assert 10 * ct < pd, f'computed torque {ct:.2e} rad vs pd {pd:.2e} rad'
    assert ct < pdg, f'computed torque {ct:.2e} rad vs pd_gravity {pdg:.2e} rad'


def test_multirate_close_to_local_model(runs):
    """Terms at 250 Hz (one update per four servo periods, Table 2) against the full model
    every period: the tracking error changes by well under a factor of 2."""
    ratio = overall_rms(runs['computed_torque']) / overall_rms(runs['local_model'])
    assert 0.5 < ratio < 2.0, ratio


def _bad_goals():
    names = [f'joint_{i}' for i in range(1, 7)]
    ok = [np.deg2rad([10, -10, 10, 10, 10, 10])]

    def msg(**kw):
        m = trajectory_msg(kw.get('points', ok), kw.get('times', [1.0]),
                           names=kw.get('names', names))  # fmt: skip
        return m

    m_vel = msg()
    m_vel.points[0].velocities = [0.0] * 5
    m_nan = msg(points=[[0.1, np.nan, 0, 0, 0, 0]])
    m_len = msg()
    m_len.points[0].positions = [0.1] * 5
    return {
        'unknown joint': msg(names=names[:5] + ['elbow']),
        'missing joint': msg(names=names[:5], points=[[0.0] * 5]),
        'duplicate joint': msg(names=names[:5] + ['joint_1']),
        'no points': msg(points=[], times=[]),
        'time not increasing': msg(points=ok * 2, times=[1.0, 1.0]),
        'wrong position count': m_len,
        'wrong velocity count': m_vel,
        'NaN position': m_nan,
        'outside joint limits': msg(points=[np.deg2rad([0, 0, 0, 0, 120, 0])]),
        'too many points': msg(points=ok * 1001, times=list(np.arange(1, 1002) * 0.01)),
    }


def test_rejected_goals_change_nothing(runs):
    """Every invalid goal, sent during the standard motion, is rejected and the motion goes
    on exactly as without it."""
    bad = _bad_goals()
    with LockstepLoop() as loop:
        loop.run_until(0.1)
        assert loop.send_goal([STANDARD_TARGET_DEG], [2.0], degrees=True) == 'accepted'
        loop.run_until(0.5)
        active = loop.servo.core.traj
        for reason, msg in bad.items():
            assert loop.send(msg) == 'rejected', reason
            assert loop.servo.core.traj is active, reason
        loop.run_until(2.9)
        rec = loop.record()
    assert loop.servo.core.stats['rejected_goals'] == len(bad)
    ref = runs['computed_torque']
    n = len(rec['t'])
    np.testing.assert_allclose(rec['q_ref'], ref['q_ref'][:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.rad2deg(rec['q'][-1]), STANDARD_TARGET_DEG, atol=0.05)
