"""
Our sampler of ruckig's profiles (servo.jerk_profile) against ruckig's own ``at_time``: the
same values to the bit, braking pre-phases included, and the planner's trajectories sampled
by it.
"""

import numpy as np
import pytest
import ruckig

from puma560_control.servo.jerk_profile import ROW, JerkProfile


def _profile(rng, brake: bool):
    inp = ruckig.InputParameter(6)
    vmax, amax, jmax = rng.uniform(0.1, 1, 6), rng.uniform(0.5, 3, 6), rng.uniform(2, 20, 6)
    inp.current_position = [0.0] * 6
    over = 1.6 if brake else 0.7  # a start beyond the limits: ruckig brakes first
    inp.current_velocity = list(rng.uniform(-1, 1, 6) * vmax * over)
    inp.current_acceleration = list(rng.uniform(-1, 1, 6) * amax * (1.3 if brake else 0.8))
    inp.target_position = list(rng.uniform(-0.5, 0.5, 6) * (rng.random(6) > 0.2))
    inp.target_velocity = [0.0] * 6
    inp.target_acceleration = [0.0] * 6
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
    inp.synchronization = ruckig.Synchronization.Phase
    traj = ruckig.Trajectory(6)
    ruckig.Ruckig(6).calculate(inp, traj)
    return traj


@pytest.mark.parametrize('brake', [False, True])
def test_samples_are_ruckigs_to_the_bit(brake):
    rng = np.random.default_rng(7 + brake)
    braked = 0
    for _ in range(40):
        traj = _profile(rng, brake)
        ours = JerkProfile.from_ruckig(traj)
        assert ours.table.shape == (6, ROW) and ours.duration == traj.duration
        braked += any(p.brake.duration > 0 for p in traj.profiles[0])
        d = traj.duration
        for t in [*np.linspace(0.0, d, 97, endpoint=False), 1e-15, d * (1 - 1e-12)]:
            want = np.array(traj.at_time(float(t)))
            got = np.array(ours.at_time(float(t)))
            assert np.array_equal(got, want), (t, got - want)
    if brake:
        assert braked >= 30  # the braking pre-phase was exercised


def test_bad_tables_are_refused():
    with pytest.raises(ValueError, match='table'):
        JerkProfile(np.zeros((6, ROW - 1)), 1.0)
    with pytest.raises(ValueError, match='table'):
        JerkProfile(np.full((6, ROW), np.nan), 1.0)
    with pytest.raises(ValueError, match='duration'):
        JerkProfile(np.zeros((6, ROW)), -1.0)
