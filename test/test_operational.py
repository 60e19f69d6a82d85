"""
Task-space terms and the operational-space law (puma560_dynamics.operational).

Tolerances: the operational-space identities invert J A^-1 J^T, so their rounding grows
with its condition number kappa: they are checked to 1e-13 kappa times the size of the
terms involved (the worst seen over these states is 1e-15 kappa). Symmetry of Lambda: 1e-9
relative (it is symmetrised, so exact up to rounding). The law with zero errors equals the
joint-space torque of the same acceleration to the same conditioning bound.
"""

import math

import numpy as np
import pytest

from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import (
    DAMPING_ONSET,
    MAX_DAMPING,
    TaskTerms,
    damping_schedule,
    damping_weights,
    lambda_inverse,
    lambda_matrix,
    mu_p,
    osc_torque,
    robust_lambda,
    singularity_level,
    task_terms,
)
from puma560_dynamics.parameters import MAX_TORQUE
from puma560_dynamics.rotations import exp_so3, quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

KIN = ToolKinematics()
MODELS = [ExplicitModel('full', 'measured'), ExplicitModel('full', 'table_a3'),
          ExplicitModel('abbreviated', 'table_a3')]  # fmt: skip


def regular_states(n, seed):
    """Random states at least the damping onset away from every singularity."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = rng.uniform(-np.pi, np.pi, 6)
        if singularity_level(KIN.singularity(q)) >= 1.0:
            out.append((q, rng.uniform(-2.0, 2.0, 6), rng.uniform(-2.0, 2.0, 6)))
    return out


def bound(A, J, *terms):
    """1e-13 kappa(J A^-1 J^T) times the largest term."""
    kappa = np.linalg.cond(lambda_inverse(A, J))
    return 1e-13 * kappa * max(float(np.abs(t).max()) for t in terms)


@pytest.mark.parametrize('model', MODELS, ids=repr)
def test_lambda_symmetric_positive_definite(model):
    for q, _, _ in regular_states(50, seed=1):
        Lam = lambda_matrix(model.A(q), KIN.jacobian(q))
        assert np.abs(Lam - Lam.T).max() <= 1e-9 * np.abs(Lam).max()
        assert np.linalg.eigvalsh(Lam).min() > 0.0


@pytest.mark.parametrize('model', MODELS, ids=repr)
def test_task_space_force_maps_to_joint_torque(model):
    """J^T (Lambda xdd + mu + p) = A qdd + b + g for qdd = J^-1 (xdd - Jd qd)."""
    for q, qd, xdd in regular_states(60, seed=2):
        A, B, C, g = model.terms(q)
        _, J, D, E = KIN.jacobian_terms(q)
        Lam = lambda_matrix(A, J)
        mu, p = mu_p(A, B, C, g, J, D, E, qd)
        F = Lam @ xdd + mu + p
        qdd = np.linalg.solve(J, xdd - KIN.jdot_qd(q, qd))
        tau = model.torque(q, qd, qdd)
        np.testing.assert_allclose(J.T @ F, tau, rtol=0, atol=bound(A, J, tau, J.T @ F))


def test_sign_conventions_of_mu_and_p():
    """p holds the tool still (J^T p = g, forward dynamics gives qdd = 0); mu + p with
    xdd = Jd qd (i.e. qdd = 0) reproduces b + g: both are forces the joints must exert."""
    model = MODELS[0]
    for q, qd, _ in regular_states(20, seed=3):
        A, B, C, g = model.terms(q)
        _, J, D, E = KIN.jacobian_terms(q)
        mu0, p = mu_p(A, B, C, g, J, D, E, np.zeros(6))
        np.testing.assert_allclose(mu0, 0.0, atol=1e-12)
        np.testing.assert_allclose(J.T @ p, g, rtol=0, atol=bound(A, J, g))
        mu, _ = mu_p(A, B, C, g, J, D, E, qd)
        Lam = lambda_matrix(A, J)
        lhs = J.T @ (Lam @ KIN.jdot_qd(q, qd) + mu + p)
        np.testing.assert_allclose(lhs, model.torque(q, qd, np.zeros(6)), rtol=0,
                                   atol=bound(A, J, lhs, g))  # fmt: skip


def test_robust_lambda_without_damping_is_exact():
    model = MODELS[1]
    for q, _, _ in regular_states(20, seed=4):
        A = model.A(q)
        J = KIN.jacobian(q)
        Lam, Jbar = robust_lambda(A, J, 0.0)
        exact = lambda_matrix(A, J)
        np.testing.assert_allclose(Lam, exact, rtol=0, atol=bound(A, J, exact))
        np.testing.assert_allclose(J @ Jbar, np.eye(6), rtol=0, atol=bound(A, J, np.eye(6)))
        tt = task_terms(KIN, A, q)
        assert tt.damping == 0.0
        np.testing.assert_allclose(tt.Lambda, Lam, rtol=0, atol=bound(A, J, exact))


def _numpy_task_terms(A, q):
    """task_terms by the module's numpy functions (jacobian_terms, singularity,
    damping_schedule, robust_lambda): the path task_terms' compiled kernel replaced."""
    _, J, D, E = KIN.jacobian_terms(q)
    s = KIN.singularity(q)
    measures = np.array([s.wrist, s.elbow, s.shoulder])
    delta2 = damping_schedule(measures)
    return (J, D, E, measures, delta2, *robust_lambda(A, J, delta2))


def test_compiled_task_terms_equal_the_numpy_path():
    """task_terms (one compiled call) against the same terms from the numpy functions: J,
    D, E, the measures and delta^2 to the bit; Lambda_delta and Jbar to the conditioning
    bound, at regular states, inside the damping onset and at the singularities."""
    rng = np.random.default_rng(7)
    states = [q for q, _, _ in regular_states(30, seed=5)]
    states += [np.concatenate([rng.uniform(-2.0, 2.0, 4), [rng.uniform(-0.15, 0.15)],
                               rng.uniform(-2.0, 2.0, 1)]) for _ in range(60)]  # fmt: skip
    states += [SINGULAR[k] + eps for k in SINGULAR for eps in (0.0, 1e-9, 1e-4)]
    damped = 0
    for model in MODELS:
        for q in states:
            A = model.A(q)
            J, D, E, measures, delta2, Lam, Jbar = _numpy_task_terms(A, q)
            tt = task_terms(KIN, A, q)
            for got, want in ((tt.J, J), (tt.D, D), (tt.E, E), (tt.measures, measures)):
                assert np.array_equal(got, want)
            assert tt.damping == delta2
            damped += delta2 > 0.0
            n = damping_weights(lambda_inverse(A, J))
            kappa = np.linalg.cond(lambda_inverse(A, J) + delta2 * np.diag(n))
            tol = 1e-13 * kappa
            np.testing.assert_allclose(tt.Lambda, Lam, rtol=0, atol=tol * np.abs(Lam).max())
            np.testing.assert_allclose(tt.Jbar, Jbar, rtol=0, atol=tol * np.abs(Jbar).max())
            np.testing.assert_array_equal(tt.Lambda, tt.Lambda.T)
    assert damped > 100  # the damped branch is exercised, not only delta = 0


def test_task_terms_bad_input():
    q = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
    A = MODELS[0].A(q)
    with pytest.raises(ValueError, match='q contains NaN'):
        task_terms(KIN, A, np.full(6, np.nan))
    with pytest.raises(ValueError, match='A contains NaN'):
        task_terms(KIN, np.full((6, 6), np.inf), q)
    with pytest.raises(ValueError, match=r'q must have shape \(6,\)'):
        task_terms(KIN, A, np.zeros(5))
    with pytest.raises(ValueError, match='A is not positive definite'):
        task_terms(KIN, -A, q)
    with pytest.raises(ValueError, match='damping > 0'):
        task_terms(KIN, A, np.zeros(6), max_damping=0.0)
    with pytest.raises(ValueError, match='onset'):
        task_terms(KIN, A, q, onset=(0.0, 1.0, 1.0))
    # lists and non-contiguous rows are taken as arrays
    Q = np.tile(q, (2, 1)).T.copy().T  # (2, 6) in Fortran order: rows not contiguous
    assert not Q[0].flags.c_contiguous
    np.testing.assert_array_equal(task_terms(KIN, A, Q[0]).Lambda, task_terms(KIN, A, q).Lambda)
    np.testing.assert_array_equal(task_terms(KIN, A.tolist(), list(q)).Jbar,
                                  task_terms(KIN, A, q).Jbar)


def test_damping_schedule():
    onset = np.asarray(DAMPING_ONSET)
    assert damping_schedule(onset * 1.5) == 0.0
    assert damping_schedule(onset) == 0.0
    assert damping_schedule([0.0, 1.0, 1.0]) == pytest.approx(MAX_DAMPING**2)
    # the smallest normalised measure decides, monotonically and continuously
    levels = np.linspace(0.0, 1.0, 101)
    d = [damping_schedule([lv * onset[0], 1.0, 1.0]) for lv in levels]
    assert np.all(np.diff(d) <= 0.0)
    np.testing.assert_allclose(d, MAX_DAMPING**2 * (1 - levels**2), atol=1e-15)
    assert damping_schedule([1.0, 0.5 * onset[1], 0.9 * onset[2]]) == pytest.approx(
        MAX_DAMPING**2 * 0.75)
    with pytest.raises(ValueError, match='onset'):
        singularity_level([0.1, 0.1, 0.1], (0.0, 1.0, 1.0))


SINGULAR = {
    'wrist': np.deg2rad([0.0, -30.0, 60.0, 20.0, 0.0, 0.0]),
    'zero pose': np.zeros(6),
    'elbow': np.array([0.0, -0.5, math.pi / 2 - math.atan2(-0.0203, 0.4331), 0.3, 0.8, 0.0]),
    'all three': None,  # built below
}


def _all_three():
    a2, a3, _, _, d4 = KIN.geometry
    q3 = math.pi / 2 - math.atan2(a3, d4)  # stretched
    # r = 0 with the arm stretched: the wrist centre straight above the shoulder line
    q2 = math.atan2(a2 + a3 * math.cos(q3) + d4 * math.sin(q3),
                    a3 * math.sin(q3) - d4 * math.cos(q3))  # fmt: skip
    return np.array([0.4, q2, q3, 0.3, 0.0, 0.2])


SINGULAR['all three'] = _all_three()


@pytest.mark.parametrize('name', list(SINGULAR))
def test_bounded_and_finite_at_singularities(name):
    """At and near each singularity the task terms are finite and the law's torque for a
    1 mm / 1 deg error at rest stays finite and below Table 7's maximum torques."""
    model = MODELS[1]
    q_sing = SINGULAR[name]
    kp = np.array([625.0] * 3 + [1600.0] * 3)
    kv = np.array([50.0] * 3 + [80.0] * 3)
    for eps in (0.0, 1e-12, 1e-6, 1e-3, 0.02):
        q = q_sing + eps
        A, B, C, g = model.terms(q)
        tt = task_terms(KIN, A, q)
        assert tt.damping > 0.0
        for x in (tt.J, tt.Jbar, tt.Lambda, tt.D, tt.E):
            assert np.isfinite(x).all()
        # Lambda_delta <= N^-1 / delta^2: N^1/2 Lambda_delta N^1/2 <= 1 / delta^2
        n = np.sqrt(damping_weights(lambda_inverse(A, tt.J)))
        assert np.linalg.eigvalsh(n[:, None] * tt.Lambda * n).max() <= (1 + 1e-9) / tt.damping
        T = KIN.fk(q)
        pose = (T[:3, 3] + 1e-3 / math.sqrt(3), quat_from_matrix(
            exp_so3(np.full(3, math.radians(1.0) / math.sqrt(3))) @ T[:3, :3]))
        tau, e, _ = osc_torque(KIN, q, np.zeros(6), pose, np.zeros(6), np.zeros(6), kp, kv,
                               tt, B, C, g)  # fmt: skip
        assert np.isfinite(tau).all()
        assert np.all(np.abs(tau) < MAX_TORQUE), (name, eps, tau)


def test_law_with_zero_error_is_computed_torque():
    """With the reference on the measured state the law applies exactly the torque of the
    reference acceleration: A J^-1 (xdd_d - Jd qd) + b + g."""
    model = MODELS[1]
    kp, kv = np.full(6, 400.0), np.full(6, 40.0)
    for q, qd, xdd in regular_states(20, seed=5):
        A, B, C, g = model.terms(q)
        tt = task_terms(KIN, A, q)
        T, J = KIN.fk_jacobian(q)
        pose = (T[:3, 3], quat_from_matrix(T[:3, :3]))
        tau, e, edot = osc_torque(KIN, q, qd, pose, J @ qd, xdd, kp, kv, tt, B, C, g)
        np.testing.assert_allclose(e, 0.0, atol=1e-15)
        np.testing.assert_allclose(edot, 0.0, atol=1e-13)
        want = model.torque(q, qd, np.linalg.solve(J, xdd - KIN.jdot_qd(q, qd)))
        np.testing.assert_allclose(tau, want, rtol=0, atol=bound(A, J, want, tau))


def test_law_gains_act_per_task_axis():
    """A position error along x alone and an orientation error about z alone give
    J^T Lambda (kp e) on top of b + g, with e the base-frame errors."""
    model = MODELS[1]
    q = np.deg2rad([10.0, -30.0, 60.0, 20.0, 45.0, 10.0])
    A, B, C, g = model.terms(q)
    tt = task_terms(KIN, A, q)
    T = KIN.fk(q)
    kp = np.array([100.0, 200.0, 300.0, 400.0, 500.0, 600.0])
    kv = np.full(6, 10.0)
    angle = 1e-3
    pose = (T[:3, 3] + [2e-3, 0.0, 0.0],
            quat_from_matrix(exp_so3([0.0, 0.0, angle]) @ T[:3, :3]))  # fmt: skip
    tau, e, _ = osc_torque(KIN, q, np.zeros(6), pose, np.zeros(6), np.zeros(6), kp, kv, tt, B,
                           C, g)  # fmt: skip
    want_e = np.array([2e-3, 0.0, 0.0, 0.0, 0.0, 2 * math.sin(angle / 2)])
    np.testing.assert_allclose(e, want_e, atol=1e-15)
    np.testing.assert_allclose(tau, tt.J.T @ tt.Lambda @ (kp * want_e) + g, rtol=1e-12,
                               atol=1e-12)  # fmt: skip


def test_bad_input():
    A = MODELS[0].A(np.zeros(6))
    with pytest.raises(ValueError, match='singular'):
        lambda_matrix(A, KIN.jacobian(np.zeros(6)))
    with pytest.raises(ValueError, match='damping > 0'):
        robust_lambda(A, KIN.jacobian(np.zeros(6)), 0.0)
    with pytest.raises(ValueError, match='positive definite'):
        lambda_inverse(-A, np.eye(6))
    with pytest.raises(ValueError, match='shape'):
        robust_lambda(A, np.eye(5), 0.1)
    with pytest.raises(ValueError, match='damping'):
        robust_lambda(A, np.eye(6), -1.0)
    q = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
    tt = task_terms(KIN, MODELS[0].A(q), q)
    assert isinstance(tt, TaskTerms)
    args = (np.zeros(6), np.zeros(6), np.ones(6), np.ones(6), tt, np.zeros((6, 15)),
            np.zeros((6, 6)), np.zeros(6))  # fmt: skip
    with pytest.raises(ValueError, match='unit'):
        osc_torque(KIN, q, np.zeros(6), (np.zeros(3), [0.0, 0.0, 0.0, 2.0]), *args)
    with pytest.raises(ValueError, match='NaN'):
        osc_torque(KIN, q, np.full(6, np.nan), (np.zeros(3), [0.0, 0.0, 0.0, 1.0]), *args)
