"""
Our sampler of ruckig's profiles (servo.jerk_profile) against ruckig's own ``at_time``: the
same values to the bit, braking pre-phases included, and the planner's trajectories sampled
by it (against ruckig's sampling of the profile the planner computed).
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


def test_planner_trajectories_sample_as_ruckigs_profile(monkeypatch):
    """A planned Cartesian path (from rest and from a moving start) sampled through its
    JerkProfile: the same states to the bit as ruckig's own ``at_time`` of the profile the
    planner computed, turned into the tool frame's state the same way."""
    from puma560_control.servo import jerk_profile
    from puma560_control.servo.cartesian_trajectory import (
        CartesianPlanner,
        joint_to_cartesian,
        validate_pose,
    )
    from puma560_control.servo.reference import reference_start
    from puma560_dynamics.rotations import exp_so3, path_state_into, quat_from_matrix
    from puma560_dynamics.tool_kinematics import ToolKinematics

    seen = []
    original = jerk_profile.JerkProfile.from_ruckig.__func__

    def keep(cls, trajectory):  # the planner's own call, recorded
        seen.append(trajectory)
        return original(cls, trajectory)

    monkeypatch.setattr(jerk_profile.JerkProfile, 'from_ruckig', classmethod(keep))
    kin = ToolKinematics()
    q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
    T = kin.fk(q0)
    planner = CartesianPlanner(kin)
    first = planner.plan(validate_pose(T[:3, 3] + (0.0, 0.2, -0.15),
                                       quat_from_matrix(exp_so3((0.0, 0.0, 0.4)) @ T[:3, :3])),
                         1.0, joint_to_cartesian(kin, q0, np.zeros(6), np.zeros(6)), q0)
    t_mid = first.start_time + 0.4 * first.duration
    moving, q_mid = reference_start(kin, first, t_mid, q0)
    assert np.linalg.norm(moving.velocity[:3]) > 0.01
    second = planner.plan(validate_pose(T[:3, 3] + (0.05, -0.1, 0.0),
                                        quat_from_matrix(T[:3, :3])), t_mid, moving, q_mid)
    for traj in (first, second):
        ruckig_traj = next(r for r in seen if r.duration == traj.duration)
        for t in np.linspace(traj.start_time, traj.end_time, 203)[1:-1]:
            got = traj.sample(float(t))
            y, yd, ydd = (np.array(v) for v in ruckig_traj.at_time(float(t - traj.start_time)))
            want = np.empty(19)
            path_state_into(y, yd, ydd, traj.start.position, traj.start.orientation,
                            traj._Qp, traj._Qo, want)  # fmt: skip
            assert np.array_equal(np.concatenate([got.position, got.orientation, got.velocity,
                                                  got.acceleration]), want), t
