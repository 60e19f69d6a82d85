"""
Tool-frame kinematics (puma560_dynamics.tool_kinematics) and rotations.

Tolerances: FK against the generic chain of link_transforms and IK round trips are exact
rearrangements of the same trigonometry, rounding only: 1e-12 m / rad (arm ~1 m, angles
~pi). Finite differences are central, h = 1e-6: truncation ~h^2 |x'''| ~ 1e-12 and rounding
~1e-16 / h ~ 1e-10, bounded by 1e-8 (Jacobian, Jd qd, angular rates).
"""

import math

import numpy as np
import pytest

from puma560_dynamics import MEASURED
from puma560_dynamics.kinematics import link_transforms
from puma560_dynamics.rne import PAIRS
from puma560_dynamics.rotations import (
    angular_rates,
    exp_so3,
    left_jacobian,
    log_so3,
    matrix_from_quat,
    orientation_error,
    quat_angle,
    quat_from_matrix,
    quat_multiply,
    transforms_from_poses,
)
from puma560_dynamics.tool_kinematics import (
    BRANCHES,
    IK_UNREACHABLE_ELBOW,
    IK_UNREACHABLE_SHOULDER,
    Branch,
    ToolKinematics,
)

EXACT = 1e-12
FD = 1e-8
H = 1e-6


def tool_offset():
    """A tool 0.1 m out along z6, slightly off-axis and rotated 30 deg about x6."""
    T = np.eye(4)
    T[:3, :3] = exp_so3([math.radians(30.0), 0.0, 0.0])
    T[:3, 3] = (0.01, -0.02, 0.1)
    return T


@pytest.fixture(scope='module', params=['wrist', 'tool'])
def kin(request):
    return ToolKinematics() if request.param == 'wrist' else ToolKinematics(tool=tool_offset())


def random_q(n, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 6))


def pose_error(Ta, Tb):
    """(position [m], angle [rad]) between two poses."""
    return (float(np.linalg.norm(Ta[:3, 3] - Tb[:3, 3])),
            float(np.linalg.norm(log_so3(Ta[:3, :3] @ Tb[:3, :3].T))))  # fmt: skip


def test_fk_equals_link_transforms_chain(kin):
    Q = random_q(200, seed=1)
    want = link_transforms(Q)[:, 5] @ kin.tool
    np.testing.assert_allclose(kin.fk(Q), want, rtol=0, atol=EXACT)
    np.testing.assert_allclose(kin.wrist_centre(Q), link_transforms(Q)[:, 3, :3, 3], rtol=0,
                               atol=EXACT)  # fmt: skip


def test_zero_pose():
    """At q = 0 the wrist centre is at (a2 + a3, d2 + d3, d4) and frame 6 is aligned with
    frame 0 (Figure 2: forearm up, frames 4-6 aligned)."""
    T = ToolKinematics().fk(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.4318 - 0.0203, 0.2435 - 0.0934, 0.4331], atol=EXACT)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=EXACT)


def test_shapes_single_and_batch(kin):
    Q = random_q(5, seed=2)
    assert kin.fk(Q[0]).shape == (4, 4)
    assert kin.fk(Q).shape == (5, 4, 4)
    T, J = kin.fk_jacobian(Q[0])
    assert T.shape == (4, 4) and J.shape == (6, 6)
    T, J, D, E = kin.jacobian_terms(Q)
    assert (T.shape, J.shape, D.shape, E.shape) == ((5, 4, 4), (5, 6, 6), (5, 6, 15), (5, 6, 6))
    assert kin.jdot_qd(Q[0], Q[1]).shape == (6,)
    assert kin.jdot_qd(Q, Q).shape == (5, 6)
    assert kin.wrist_centre(Q).shape == (5, 3)
    s = kin.singularity(Q)
    assert all(np.shape(x) == (5,) for x in s)
    assert all(isinstance(x, float) for x in kin.singularity(Q[0]))
    for n in range(5):
        np.testing.assert_allclose(kin.fk_jacobian(Q[n])[1], J[n], rtol=0, atol=EXACT)


def test_jacobian_is_the_derivative_of_the_pose(kin):
    """Column i: (dp/dq_i, the rotation rate) by central differences."""
    for q in random_q(20, seed=3):
        J = kin.jacobian(q)
        for i in range(6):
            e = np.zeros(6)
            e[i] = H
            Tp, Tm = kin.fk(q + e), kin.fk(q - e)
            np.testing.assert_allclose(J[:3, i], (Tp[:3, 3] - Tm[:3, 3]) / (2 * H), atol=FD)
            np.testing.assert_allclose(J[3:, i], log_so3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * H),
                                       atol=FD)  # fmt: skip


def test_jdot_qd_is_the_derivative_of_the_jacobian(kin):
    rng = np.random.default_rng(4)
    for q in random_q(20, seed=4):
        qd = rng.uniform(-2.0, 2.0, 6)
        fd = (kin.jacobian(q + H * qd) - kin.jacobian(q - H * qd)) / (2 * H) @ qd
        np.testing.assert_allclose(kin.jdot_qd(q, qd), fd, atol=FD * 10)
        # and the quadratic form in the paper's product order
        _, _, D, E = kin.jacobian_terms(q)
        pp = np.array([qd[j] * qd[k] for j, k in PAIRS])
        np.testing.assert_allclose(D @ pp + E @ qd**2, kin.jdot_qd(q, qd), rtol=0, atol=EXACT)


def test_determinant_formula(kin):
    """det J = a2 (d4 c3 - a3 s3) r s5, whatever the tool offset."""
    Q = random_q(100, seed=5)
    a2, a3, _, _, d4 = kin.geometry
    r = a2 * np.cos(Q[:, 1]) + a3 * np.cos(Q[:, 1] + Q[:, 2]) + d4 * np.sin(Q[:, 1] + Q[:, 2])
    want = a2 * (d4 * np.cos(Q[:, 2]) - a3 * np.sin(Q[:, 2])) * r * np.sin(Q[:, 4])
    np.testing.assert_allclose(np.linalg.det(kin.jacobian(Q)), want, rtol=0, atol=1e-14)


def test_ik_of_fk_returns_q_on_its_branch(kin):
    for q in random_q(200, seed=6):
        b = kin.branch(q)
        np.testing.assert_allclose(kin.ik_branch(kin.fk(q), b, q_near=q), q, rtol=0, atol=1e-10)
        sol = kin.ik(kin.fk(q), q_near=q)
        np.testing.assert_allclose(sol.q[BRANCHES.index(b)], q, rtol=0, atol=1e-10)


def test_every_ik_branch_reaches_the_pose(kin):
    """FK(IK(x)) = x for all 8 branches, each solution carries its branch's flags, and the
    8 are distinct configurations."""
    for q in random_q(100, seed=7):
        T = kin.fk(q)
        sol = kin.ik(T)
        assert np.all(sol.status == 0)
        for qs, flags in zip(sol.q, sol.branches, strict=True):
            dp, da = pose_error(kin.fk(qs), T)
            assert dp < EXACT and da < 1e-11
            assert kin.branch(qs) == Branch(*flags)
        wrapped = np.angle(np.exp(1j * sol.q))
        dist = np.abs(wrapped[:, None] - wrapped[None]).max(axis=2)
        assert dist[~np.eye(8, dtype=bool)].min() > 1e-6


def test_ik_angles_nearest_q_near(kin):
    q = np.array([0.3, -2.9, 2.5, 2.0, 0.8, 3.5])  # q2, q6 outside [-pi, pi]
    sol = kin.ik_branch(kin.fk(q), kin.branch(q), q_near=q + 0.5)
    np.testing.assert_allclose(sol, q, atol=1e-10)
    sol0 = kin.ik_branch(kin.fk(q), kin.branch(q))  # default: nearest 0
    assert np.all(np.abs(sol0) <= np.pi + 1e-12)


def test_ik_at_the_wrist_singularity_keeps_q4():
    kin = ToolKinematics()
    q = np.array([0.2, -0.5, 0.9, 0.7, 0.0, -0.4])
    near = q.copy()
    near[3] = 1.5
    sol = kin.ik_branch(kin.fk(q), Branch(*kin.branch(q)), q_near=near)
    assert sol[3] == pytest.approx(1.5)
    assert sol[3] + sol[5] == pytest.approx(q[3] + q[5], abs=1e-10)
    dp, da = pose_error(kin.fk(sol), kin.fk(q))
    assert dp < EXACT and da < 1e-10


def test_ik_unreachable():
    kin = ToolKinematics()
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.0)
    assert set(kin.ik(far).status) == {IK_UNREACHABLE_ELBOW}
    inside = np.eye(4)
    inside[:3, 3] = (0.05, 0.05, 0.3)  # within |d2 + d3| = 0.15 m of the z1 axis
    assert set(kin.ik(inside).status) == {IK_UNREACHABLE_SHOULDER}
    assert np.isnan(kin.ik(inside).q).all()
    with pytest.raises(ValueError, match='out of reach'):
        kin.ik_branch(far, (1, 1, 1))


def test_ik_path_tracks_the_branch():
    kin = ToolKinematics()
    q0 = np.deg2rad([10.0, -40.0, 70.0, 100.0, 30.0, 170.0])
    Q = q0 + np.linspace(0.0, 1.0, 50)[:, None] * np.deg2rad([20, 10, -10, 60, 20, 60])
    out, bad = kin.ik_path(kin.fk(Q), kin.branch(q0), q0)
    assert bad == -1
    np.testing.assert_allclose(out, Q, atol=1e-10)  # q4, q6 beyond pi stay continuous


def test_branch_flags_geometry():
    """elbow +1 (up) iff the elbow lies above the shoulder-to-wrist line in the arm plane;
    shoulder +1 iff the wrist centre is at x1 > 0; wrist = sign(sin q5)."""
    kin = ToolKinematics()
    for q in random_q(200, seed=8):
        T = link_transforms(q)
        R1 = T[0, :3, :3]  # frame 1
        sh, el, wc = (R1.T @ T[i, :3, 3] for i in (1, 2, 3))  # frames 2, 3, 4 origins
        # arm plane coordinates (x1, z1) relative to the shoulder
        side = (wc[0] - sh[0]) * (el[2] - sh[2]) - (wc[2] - sh[2]) * (el[0] - sh[0])
        above = side > 0 if wc[0] > 0 else side < 0
        b = kin.branch(q)
        assert b.shoulder == (1 if wc[0] > 0 else -1)
        assert b.elbow == (1 if above else -1)
        assert b.wrist == (1 if math.sin(q[4]) > 0 else -1)


def test_singularity_measures():
    kin = ToolKinematics()
    s = kin.singularity(np.zeros(6))
    assert s.wrist == 0.0  # the zero pose is wrist-singular
    a2, a3, d2, d3, d4 = kin.geometry
    psi = math.atan2(a3, d4)
    stretched = np.array([0.0, 0.0, math.pi / 2 - psi, 0.0, 0.5, 0.0])
    assert kin.singularity(stretched).elbow == pytest.approx(0.0, abs=1e-15)
    # stretched: the wrist centre is a2 + rho from the shoulder line
    wc = kin.wrist_centre(stretched)
    r_plane = math.hypot(math.sqrt(wc[0] ** 2 + wc[1] ** 2 - (d2 + d3) ** 2), wc[2])
    assert r_plane == pytest.approx(a2 + kin.rho, abs=EXACT)
    # shoulder: q2 chosen so that r = 0 (wrist centre above the shoulder line)
    q3 = 0.4
    q2 = math.atan2(a2 + a3 * math.cos(q3) + d4 * math.sin(q3), a3 * math.sin(q3) -
                    d4 * math.cos(q3))  # fmt: skip
    q = np.array([0.3, q2, q3, 0.0, 0.7, 0.0])
    assert kin.singularity(q).shoulder == pytest.approx(0.0, abs=1e-15)
    wc = kin.wrist_centre(q)
    assert math.hypot(wc[0], wc[1]) == pytest.approx(abs(d2 + d3), abs=EXACT)
    for qs in (np.zeros(6), stretched, q):
        assert abs(np.linalg.det(kin.jacobian(qs))) < 1e-15


def test_bad_input():
    kin = ToolKinematics()
    with pytest.raises(ValueError, match='shape'):
        kin.fk(np.zeros(5))
    with pytest.raises(ValueError, match='NaN'):
        kin.fk_jacobian(np.full(6, np.nan))
    with pytest.raises(ValueError, match='NaN'):
        kin.fk(np.array([[0.0] * 6, [np.nan] * 6]))
    with pytest.raises(ValueError, match='orthonormal'):
        kin.ik(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match='branch'):
        kin.ik_branch(np.eye(4), (1, 0, 1))
    with pytest.raises(ValueError, match='tool'):
        ToolKinematics(tool=np.eye(3))
    with pytest.raises(ValueError, match='dh_alpha'):
        ToolKinematics(MEASURED.__class__(dh_alpha=(0.0,) * 6))
    with pytest.raises(ValueError, match='same shape'):
        kin.jdot_qd(np.zeros(6), np.zeros((2, 6)))


# -- rotations -----------------------------------------------------------------------------


def random_rotations(n, seed):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quaternion_matrix_round_trip():
    for q in random_rotations(200, seed=10):
        R = matrix_from_quat(q)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        back = quat_from_matrix(R)
        assert back[3] >= 0.0
        np.testing.assert_allclose(back, q * np.sign(q[3]), atol=1e-14)
    # near 180 deg, where the trace method would cancel
    for axis in np.eye(3):
        R = exp_so3(axis * (math.pi - 1e-9))
        np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(R)), R, atol=1e-14)


def test_transforms_from_poses_is_the_loop_of_matrix_from_quat():
    """The planner's batch of poses: each transform is matrix_from_quat's rotation (of the
    quaternion as given, not unit) and the position, to the last bits of the norm; a
    quaternion of zero norm is reported by its index."""
    rng = np.random.default_rng(12)
    quats = random_rotations(50, seed=12) * rng.uniform(0.5, 2.0, size=(50, 1))
    positions = rng.normal(size=(50, 3))
    Ts = np.full((50, 4, 4), np.nan)
    assert transforms_from_poses(positions, quats, Ts) == -1
    for k in range(50):
        np.testing.assert_allclose(Ts[k, :3, :3], matrix_from_quat(quats[k]), rtol=0,
                                   atol=4e-16)  # fmt: skip
        assert np.array_equal(Ts[k, :3, 3], positions[k])
        assert np.array_equal(Ts[k, 3], [0.0, 0.0, 0.0, 1.0])
    quats[7] = 0.0
    assert transforms_from_poses(positions, quats, Ts) == 7


def test_product_and_error_conventions():
    a, b = random_rotations(2, seed=11)
    np.testing.assert_allclose(matrix_from_quat(quat_multiply(a, b)),
                               matrix_from_quat(a) @ matrix_from_quat(b), atol=1e-15)  # fmt: skip
    # e_o is the base-frame rotation from actual to desired, 2 sin(theta/2) u
    phi = np.array([0.3, -0.2, 0.5])
    qa = a
    qd = quat_from_matrix(exp_so3(phi) @ matrix_from_quat(qa))
    t = np.linalg.norm(phi)
    np.testing.assert_allclose(orientation_error(qd, qa), 2 * math.sin(t / 2) * phi / t,
                               atol=1e-15)  # fmt: skip
    np.testing.assert_allclose(orientation_error(-qd, qa), orientation_error(qd, qa), atol=1e-15)
    assert quat_angle(qd, qa) == pytest.approx(t, abs=1e-12)


def test_exp_log():
    rng = np.random.default_rng(12)
    for phi in rng.uniform(-1.7, 1.7, (100, 3)):
        np.testing.assert_allclose(log_so3(exp_so3(phi)), phi, atol=1e-13)
    tiny = np.array([1e-9, -2e-9, 3e-10])
    np.testing.assert_allclose(log_so3(exp_so3(tiny)), tiny, atol=1e-20)


def test_angular_rates_are_the_derivatives():
    """R(t) = exp([phi(t)]x) R0: omega = J_l phid and omegad from central differences of
    the rotation, for phi near 0 (series branch) and away from it."""
    rng = np.random.default_rng(13)
    R0 = matrix_from_quat(random_rotations(1, seed=14)[0])
    for scale in (1e-3, 1.0, 2.5):
        p0, p1, p2 = rng.normal(size=(3, 3))
        p0 = p0 * scale

        def phi(t, p0=p0, p1=p1, p2=p2):
            return p0 + p1 * t + 0.5 * p2 * t * t

        def omega(t):
            Rp = exp_so3(phi(t + H)) @ R0
            Rm = exp_so3(phi(t - H)) @ R0
            return log_so3(Rp @ Rm.T) / (2 * H)

        w, wd = angular_rates(phi(0.0), p1, p2)
        np.testing.assert_allclose(w, omega(0.0), atol=FD)
        np.testing.assert_allclose(w, left_jacobian(phi(0.0)) @ p1, atol=EXACT)
        hh = 1e-4  # omega itself is a difference quotient: a wider step for its derivative
        np.testing.assert_allclose(wd, (omega(hh) - omega(-hh)) / (2 * hh), atol=1e-5)
