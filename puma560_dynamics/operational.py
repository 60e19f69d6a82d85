"""
Operational-space (task-space) dynamics of the PUMA 560's tool frame from the explicit
model (Khatib 1987, "A unified approach for motion and force control of robot manipulators:
the operational space formulation"), and the operational-space control law.

Joint space (eq. 1): A(q) qdd + b(q, qd) + g(q) = Gamma, b = B(q) [qd qd] + C(q) [qd^2].
Task space: x = the tool frame's pose, xd = (v, omega) = J(q) qd (the geometric Jacobian of
:mod:`puma560_dynamics.tool_kinematics`, frame 0), xdd = J qdd + Jd qd. With Gamma = J^T F:

    F = Lambda(q) xdd + mu(q, qd) + p(q)
    Lambda = (J A^-1 J^T)^-1                      (6, 6) kinetic energy matrix of the tool
    mu     = Lambda (J A^-1 b - Jd qd)            (6,)  centrifugal and Coriolis forces
    p      = Lambda J A^-1 g                      (6,)  gravity forces

Signs: F is the force/moment the joints exert *on* the tool through J^T, b and g are the
torques eq. 1 needs to overcome the velocity terms and gravity (g holds the arm still), so
p is the force that holds the tool still and mu the one that cancels the velocity terms. The
derivation: qdd = A^-1 (J^T F - b - g), so xdd = J A^-1 J^T F - J A^-1 (b + g) + Jd qd, which
solved for F is the line above. With J invertible, J^T (Lambda xdd + mu + p) = A J^-1 (xdd -
Jd qd) + b + g (tested), so J^T (mu + p) = b + g - J^T Lambda Jd qd.

Singularity-robust Lambda. Lambda^-1 = J A^-1 J^T loses rank at a singularity; Lambda
grows as 1/sigma^2 along the lost direction and J^T Lambda as 1/sigma. The robust variant
damps the inverse relative to its own size, block by block:

    Lambda_delta = (Lambda^-1 + delta^2 N)^-1,   N = diag(n_v, n_v, n_v, n_w, n_w, n_w)
    n_v = trace(J_v A^-1 J_v^T) / 3 [1/kg],   n_w = trace(J_w A^-1 J_w^T) / 3 [1/(kg m^2)]

(J_v, J_w the linear and angular rows): the mean inverse inertia of the position and of the
orientation axes. So the damping is unit-consistent, delta is dimensionless, N does not
depend on how base_link is turned, and N > 0 always (a diagonal damping such as
diag(Lambda^-1) would fail at the zero pose, where no joint turns the tool about x0 and that
diagonal element is 0). Lambda_delta <= N^-1 / delta^2, so J^T Lambda_delta is bounded for
any J. The schedule: with the three measures m_i (wrist |sin q5|, elbow |cos(q3 + psi)|,
shoulder |r|) and their onset thresholds o_i (:data:`DAMPING_ONSET`), the level
l = min_i m_i / o_i and

    delta^2 = max_damping^2 (1 - l^2)   for l < 1,   0 otherwise

so it is zero (the exact Lambda) away from the singularities, grows smoothly (C1 in l^2)
inside the onset region and reaches max_damping^2 at the singularity.

The control law (:func:`osc_torque`): F = Lambda (xdd_d + Kv edot + Kp e) + mu + p,
Gamma = J^T F. It is evaluated in the equal form

    Gamma = J^T Lambda_delta (xdd* - Jd qd) + B [qd qd] + C [qd^2] + g
    xdd*  = xdd_d + Kv edot + Kp e

which is identical for an invertible J and delta = 0 (the identity above), and at or near a
singularity keeps the full joint-space compensation of gravity and velocity terms: with the
damped mu and p, J^T (mu + p) would lose their component along the lost direction, and the
arm would sag along its self-motion (q4 against q6 at q5 = 0). It is also cheaper: the servo
reuses B, C, g of the ``dynamics_terms`` and needs from the task terms only J, Lambda_delta,
and D, E (Jd qd = D [qd qd] + E [qd^2]).

Rates (the paper's decomposition, section 3): J, Lambda_delta, D, E (and A, B, C, g) depend on
q alone and are computed at the configuration rate (250 Hz) by :func:`task_terms`; the servo
forms the products with qd, the pose x = FK(q) (fresh: the position error is the one thing a
4 ms old configuration would get wrong by millimetres) and the errors every period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from ._inputs import finite_array
from ._jit import kernel
from .rotations import orientation_error_k, quat_from_matrix_k
from .tool_kinematics import (
    ToolKinematics,
    _chain,
    _jacobian_into,
    _jdot_terms_into,
    _measures_into,
    _tool_point,
)

__all__ = [
    'SingularityThresholds',
    'REJECT_THRESHOLDS',
    'DAMPING_ONSET',
    'MAX_DAMPING',
    'TaskTerms',
    'singularity_level',
    'damping_schedule',
    'lambda_inverse',
    'lambda_matrix',
    'damping_weights',
    'robust_lambda',
    'task_terms',
    'mu_p',
    'velocity_products',
    'osc_torque',
    'osc_torque_raw',
]


class SingularityThresholds(NamedTuple):
    """Values of the three singularity measures (:class:`~.tool_kinematics.Singularity`):
    wrist |sin q5| [-], elbow |cos(q3 + psi)| [-], shoulder |r| [m]."""

    wrist: float
    elbow: float
    shoulder: float


# A path is refused where a measure falls below these (5 deg of q5, 5.7 deg from full
# stretch, 5 cm from the shoulder line); damping starts below twice these, so an accepted
# path near a singularity is tracked with some damping and one that is refused would need it.
REJECT_THRESHOLDS = SingularityThresholds(math.sin(math.radians(5.0)), 0.1, 0.05)
DAMPING_ONSET = SingularityThresholds(math.sin(math.radians(10.0)), 0.2, 0.10)
# delta at the singularity itself: Lambda_delta <= N^-1 / delta^2, 100 x the mean inertia of
# the position (orientation) axes.
MAX_DAMPING = 0.1


@dataclass(frozen=True, eq=False)
class TaskTerms:
    """
    The configuration-only task-space terms (computed at q, at the configuration rate):

    q (6,) [rad]; J (6, 6) geometric Jacobian [m/rad; 1]; Jbar (6, 6) = A^-1 J^T Lambda_delta,
    the dynamically consistent inverse (= J^-1 when delta = 0) [rad/m; 1]; Lambda (6, 6)
    Lambda_delta [kg, kg m, kg m^2] (:func:`robust_lambda`); D (6, 15), E (6, 6):
    Jd qd = D [qd qd] + E [qd^2]; measures (3,) wrist, elbow, shoulder; damping: delta^2 [-]
    used in Lambda.
    """

    q: np.ndarray
    J: np.ndarray
    Jbar: np.ndarray
    Lambda: np.ndarray
    D: np.ndarray
    E: np.ndarray
    measures: np.ndarray
    damping: float


def singularity_level(measures, onset: SingularityThresholds = DAMPING_ONSET) -> float:
    """min_i measures_i / onset_i, clipped to [0, 1] (1: no singularity within the onset).
    measures: (3,) wrist, elbow, shoulder; onset: positive thresholds."""
    m = np.asarray(measures, dtype=np.float64)
    o = np.asarray(onset, dtype=np.float64)
    if m.shape != (3,) or o.shape != (3,):
        raise ValueError('measures and onset must have 3 values (wrist, elbow, shoulder)')
    if not (np.isfinite(m).all() and np.isfinite(o).all()) or np.any(o <= 0.0):
        raise ValueError(f'measures must be finite and onset > 0, got {m}, {o}')
    return float(min(1.0, max(0.0, np.min(m / o))))


def damping_schedule(measures, onset: SingularityThresholds = DAMPING_ONSET,
                     max_damping: float = MAX_DAMPING) -> float:  # fmt: skip
    """delta^2 [-] = max_damping^2 (1 - l^2) for l = :func:`singularity_level` < 1, else 0."""
    if not math.isfinite(max_damping) or max_damping < 0.0:
        raise ValueError(f'max_damping must be >= 0, got {max_damping}')
    level = singularity_level(measures, onset)
    return max_damping * max_damping * (1.0 - level * level)


def _cholesky_terms(A, J) -> tuple[np.ndarray, np.ndarray]:
    """(L, M): A = L L^T (A (6, 6) symmetric positive definite, else ValueError) and
    M = L^-1 J^T, so that J A^-1 J^T = M^T M."""
    A = finite_array(A, 'A', (6, 6))
    J = finite_array(J, 'J', (6, 6))
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        raise ValueError('A is not positive definite') from None
    return L, np.linalg.solve(L, J.T)


def lambda_inverse(A, J) -> np.ndarray:
    """J A^-1 J^T (6, 6) [1/kg, ...]: A (6, 6) [kg m^2] symmetric positive definite, J (6, 6)."""
    _, M = _cholesky_terms(A, J)
    return M.T @ M


def lambda_matrix(A, J, max_condition: float = 1e10) -> np.ndarray:
    """The exact Lambda = (J A^-1 J^T)^-1 (6, 6); ValueError at (or within a condition
    number ``max_condition`` of) a singularity: use :func:`robust_lambda` there."""
    Li = lambda_inverse(A, J)
    cond = np.linalg.cond(Li)
    if not np.isfinite(cond) or cond > max_condition:
        raise ValueError(f'J A^-1 J^T is singular (condition number {cond:.3g}): the '
                         'configuration is at a singularity')  # fmt: skip
    Lam = np.linalg.inv(Li)
    return 0.5 * (Lam + Lam.T)


def damping_weights(Lambda_inv) -> np.ndarray:
    """The diagonal of N (6,) (module docstring) for Lambda^-1 = J A^-1 J^T (6, 6):
    (n_v, n_v, n_v, n_w, n_w, n_w), n_v [1/kg] and n_w [1/(kg m^2)] the mean diagonal of the
    position and orientation blocks."""
    Li = finite_array(Lambda_inv, 'Lambda_inv', (6, 6))
    nv = float(np.trace(Li[:3, :3])) / 3.0
    nw = float(np.trace(Li[3:, 3:])) / 3.0
    return np.array([nv, nv, nv, nw, nw, nw])


def robust_lambda(A, J, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """
    (Lambda_delta (6, 6), Jbar (6, 6)) with delta^2 = ``damping`` >= 0 (module docstring) and
    Jbar = A^-1 J^T Lambda_delta. With damping = 0, J must be invertible (ValueError if
    Lambda^-1 is not positive definite).
    """
    if not math.isfinite(damping) or damping < 0.0:
        raise ValueError(f'damping must be >= 0, got {damping}')
    L, M = _cholesky_terms(A, J)
    Li = M.T @ M
    if damping > 0.0:
        Li[np.diag_indices(6)] += damping * damping_weights(Li)
    try:
        Lc = np.linalg.cholesky(Li)
    except np.linalg.LinAlgError:
        raise ValueError('J A^-1 J^T is singular: damping > 0 is needed here') from None
    Linv = np.linalg.inv(Lc)
    Lam = Linv.T @ Linv
    Jbar = np.linalg.solve(L.T, M) @ Lam  # A^-1 J^T Lambda
    return Lam, Jbar


def task_terms(kin: ToolKinematics, A, q, onset: SingularityThresholds = DAMPING_ONSET,
               max_damping: float = MAX_DAMPING) -> TaskTerms:  # fmt: skip
    """
    The configuration-only task-space terms at q (6,) [rad] from the model's A(q) (6, 6)
    [kg m^2] (full or abbreviated, any constants), with the damping schedule of the module
    docstring.
    """
    if not isinstance(kin, ToolKinematics):
        raise ValueError(f'kin must be a ToolKinematics, got {type(kin).__name__}')
    q, A = _f64(q, 'q', (6,)), _f64(A, 'A', (6, 6))
    o = np.asarray(onset, dtype=np.float64)
    if o.shape != (3,) or not np.isfinite(o).all() or np.any(o <= 0.0):
        raise ValueError(f'onset must be 3 finite values > 0, got {onset}')
    if not math.isfinite(max_damping) or max_damping < 0.0:
        raise ValueError(f'max_damping must be >= 0, got {max_damping}')
    J, Jbar, Lam = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    D, E, measures = np.empty((6, 15)), np.empty((6, 6)), np.empty(3)
    status, delta2 = _task_terms_into(kin.geometry, kin.tool, A, q, o, float(max_damping),
                                      J, D, E, Lam, Jbar, measures)  # fmt: skip
    if status == 3:  # not finite: the message of finite_array
        finite_array(q, 'q', (6,))
        finite_array(A, 'A', (6, 6))
    if status == 1:
        raise ValueError('A is not positive definite')
    if status == 2:
        raise ValueError('J A^-1 J^T is singular: damping > 0 is needed here')
    return TaskTerms(q.copy(), J, Jbar, Lam, D, E, measures, delta2)


def _f64(x, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """x as a C-contiguous float64 array of ``shape`` (its values checked by the caller's
    kernel), or ValueError naming ``name`` (:func:`finite_array`)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == shape \
            and x.flags.c_contiguous:  # fmt: skip
        return x
    return np.ascontiguousarray(finite_array(x, name, shape))


# -- task_terms compiled (one call: 109 -> 20 us; J, D, E and the measures by the kinematics'
# own kernels, to the bit; the level and delta^2 as damping_schedule computes them; Lambda and
# Jbar as robust_lambda does, with the 6 x 6 Cholesky factors and triangular solves written
# out, so they agree with it to rounding, not to the bit: test_operational) ------------------


@kernel
def _cholesky6(S, L):
    """L (6, 6) <- the lower Cholesky factor of S (6, 6) symmetric; False if S is not
    positive definite (a pivot <= 0 or not finite)."""
    for j in range(6):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        ljj = math.sqrt(d)
        L[j, j] = ljj
        for i in range(j + 1, 6):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / ljj
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _task_terms_into(g, tool, A, q, onset, max_damping, J, D, E, Lam, Jbar, meas):
    """J, D, E (:meth:`ToolKinematics.jacobian_terms`), measures (wrist, elbow, shoulder),
    delta^2 (:func:`damping_schedule`), Lambda_delta and Jbar (:func:`robust_lambda`) at q.
    Returns (status, delta^2): 0, 1 (A not positive definite), 2 (J A^-1 J^T singular and
    delta = 0), 3 (A or q not finite)."""
    for i in range(6):
        if not np.isfinite(q[i]):
            return 3, 0.0
        for j in range(6):
            if not np.isfinite(A[i, j]):
                return 3, 0.0
    x6, y6, z6, zs, o3, o4, signed = _chain(g, q)
    p = _tool_point(x6, y6, z6, o4, tool)
    _jacobian_into(zs, o3, o4, p, J)
    _jdot_terms_into(zs, o3, o4, p, D, E)
    _measures_into(g, signed, meas)
    level = min(meas[0] / onset[0], meas[1] / onset[1], meas[2] / onset[2])
    level = min(1.0, max(0.0, level))
    delta2 = max_damping * max_damping * (1.0 - level * level)
    L = np.empty((6, 6))
    if not _cholesky6(A, L):
        return 1, delta2
    M = np.empty((6, 6))  # L^-1 J^T (forward substitution, column by column)
    for c in range(6):
        for i in range(6):
            v = J[c, i]
            for k in range(i):
                v -= L[i, k] * M[k, c]
            M[i, c] = v / L[i, i]
    Li = np.empty((6, 6))  # J A^-1 J^T = M^T M
    for i in range(6):
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += M[k, i] * M[k, j]
            Li[i, j] = v
    if delta2 > 0.0:  # damping_weights: the mean diagonal of each block, before the damping
        nv = (Li[0, 0] + Li[1, 1] + Li[2, 2]) / 3.0
        nw = (Li[3, 3] + Li[4, 4] + Li[5, 5]) / 3.0
        for i in range(3):
            Li[i, i] += delta2 * nv
            Li[i + 3, i + 3] += delta2 * nw
    Lc = np.empty((6, 6))
    if not _cholesky6(Li, Lc):
        return 2, delta2
    W = np.zeros((6, 6))  # Lc^-1 (lower triangular)
    for c in range(6):
        W[c, c] = 1.0 / Lc[c, c]
        for i in range(c + 1, 6):
            v = 0.0
            for k in range(c, i):
                v -= Lc[i, k] * W[k, c]
            W[i, c] = v / Lc[i, i]
    for i in range(6):  # Lambda = Lc^-T Lc^-1 = W^T W
        for j in range(6):
            v = 0.0
            for k in range(max(i, j), 6):
                v += W[k, i] * W[k, j]
            Lam[i, j] = v
    X = np.empty((6, 6))  # L^-T M = A^-1 J^T (back substitution)
    for c in range(6):
        for i in range(5, -1, -1):
            v = M[i, c]
            for k in range(i + 1, 6):
                v -= L[k, i] * X[k, c]
            X[i, c] = v / L[i, i]
    for i in range(6):  # Jbar = A^-1 J^T Lambda
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += X[i, k] * Lam[k, j]
            Jbar[i, j] = v
    return 0, delta2


_PJ = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 3, 3, 4])
_PK = np.array([1, 2, 3, 4, 5, 2, 3, 4, 5, 3, 4, 5, 4, 5, 5])


def velocity_products(qd) -> np.ndarray:
    """[qd qd] of eq. 1 (15,): qd_j qd_k, j < k, in the order 12, 13, ..., 56."""
    qd = finite_array(qd, 'qd', (6,))
    return qd[_PJ] * qd[_PK]


def mu_p(A, B, C, g, J, D, E, qd, Lambda=None) -> tuple[np.ndarray, np.ndarray]:
    """
    Khatib's mu (6,) and p (6,) [N, N m] at one state: A (6, 6), B (6, 15), C (6, 6), g (6,)
    of eq. 1 at q; J (6, 6), D (6, 15), E (6, 6) at q (:meth:`ToolKinematics.jacobian_terms`);
    qd (6,) [rad/s]. Lambda (6, 6): default the exact one (:func:`lambda_matrix`).
    """
    A = finite_array(A, 'A', (6, 6))
    B = finite_array(B, 'B', (6, 15))
    C = finite_array(C, 'C', (6, 6))
    g = finite_array(g, 'g', (6,))
    J = finite_array(J, 'J', (6, 6))
    D = finite_array(D, 'D', (6, 15))
    E = finite_array(E, 'E', (6, 6))
    qd = finite_array(qd, 'qd', (6,))
    Lam = lambda_matrix(A, J) if Lambda is None else finite_array(Lambda, 'Lambda', (6, 6))
    pp = velocity_products(qd)
    b = B @ pp + C @ (qd * qd)
    jdqd = D @ pp + E @ (qd * qd)
    JAinv = np.linalg.solve(A, J.T).T  # J A^-1 (A symmetric)
    return Lam @ (JAinv @ b - jdqd), Lam @ (JAinv @ g)


# -- the control law -----------------------------------------------------------------------


@kernel
def _osc_into(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, B, C, gv, tau, err):
    """
    tau (6,) <- J^T Lambda (xdd* - Jd qd) + B [qd qd] + C [qd^2] + g (module docstring);
    err (12,) <- e (6,: position [m], orientation [rad]) and edot (6,). FK at q is computed
    here (fresh every period).
    """
    x6, y6, z6, zs, o3, o4, meas = _chain(geom, q)
    p = _tool_point(x6, y6, z6, o4, tool)
    # R0t = R06 R6t
    r = np.empty(9)
    for i in range(3):
        for j in range(3):
            r[3 * i + j] = x6[i] * tool[0, j] + y6[i] * tool[1, j] + z6[i] * tool[2, j]
    qa = quat_from_matrix_k(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])
    eo = orientation_error_k(quatd[0], quatd[1], quatd[2], quatd[3], qa[0], qa[1], qa[2], qa[3])
    e = (pd[0] - p[0], pd[1] - p[1], pd[2] - p[2], eo[0], eo[1], eo[2])
    pp = np.empty(15)
    m = 0
    for j in range(6):
        for k in range(j + 1, 6):
            pp[m] = qd[j] * qd[k]
            m += 1
    f = np.empty(6)
    for i in range(6):
        xd = 0.0
        h = 0.0
        for j in range(6):
            xd += J[i, j] * qd[j]
            h += E[i, j] * qd[j] * qd[j]
        for m in range(15):
            h += D[i, m] * pp[m]
        ed = vd[i] - xd
        err[i] = e[i]
        err[6 + i] = ed
        f[i] = ad[i] + kv[i] * ed + kp[i] * e[i] - h
    F = np.empty(6)
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += Lam[i, j] * f[j]
        F[i] = s
    for i in range(6):
        s = gv[i]
        for j in range(6):
            s += J[j, i] * F[j] + C[i, j] * qd[j] * qd[j]
        for m in range(15):
            s += B[i, m] * pp[m]
        tau[i] = s


@njit(cache=True)
def osc_torque_raw(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, B, C, gv, tau,
                   err):  # fmt: skip
    """The compiled law without checks (the servo's hot path): arguments as
    :func:`osc_torque`, all float64 C-contiguous; tau (6,) and err (12,) are written."""
    _osc_into(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, B, C, gv, tau, err)


def osc_torque(kin: ToolKinematics, q, qd, pose_d, twist_d, accel_d, kp, kv,
               terms: TaskTerms, B, C, g) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """
    The operational-space law (module docstring), checked.

    q (6,) [rad], qd (6,) [rad/s]: the measured state. pose_d = (position (3,) [m],
    quaternion (4,) x y z w, unit): the reference pose of the tool frame in frame 0;
    twist_d (6,) (v [m/s], omega [rad/s]), accel_d (6,) ([m/s^2], [rad/s^2]): its rates.
    kp (6,) [1/s^2], kv (6,) [1/s] per task axis (x, y, z, rx, ry, rz). terms: the
    :class:`TaskTerms` (J, Lambda, D, E); B (6, 15), C (6, 6), g (6,): eq. 1's terms (the
    configuration node's, at the same or a nearby q).

    Returns (Gamma (6,) [N m], e (6,) [m, rad], edot (6,) [m/s, rad/s]).
    """
    if not isinstance(terms, TaskTerms):
        raise ValueError(f'terms must be a TaskTerms, got {type(terms).__name__}')
    try:
        pd, quatd = pose_d
    except (TypeError, ValueError):
        raise ValueError('pose_d must be (position, quaternion)') from None
    pd = finite_array(pd, 'position', (3,))
    quatd = finite_array(quatd, 'quaternion', (4,))
    n = float(np.linalg.norm(quatd))
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f'quaternion must be unit, |q| = {n}')
    args = [finite_array(x, nm, (6,)) for x, nm in (
        (q, 'q'), (qd, 'qd'), (twist_d, 'twist_d'), (accel_d, 'accel_d'), (kp, 'kp'), (kv, 'kv'))]
    mats = [np.ascontiguousarray(finite_array(x, nm, s)) for x, s, nm in (
        (terms.J, (6, 6), 'J'), (terms.Lambda, (6, 6), 'Lambda'), (terms.D, (6, 15), 'D'),
        (terms.E, (6, 6), 'E'), (B, (6, 15), 'B'), (C, (6, 6), 'C'))]
    g = np.ascontiguousarray(finite_array(g, 'g', (6,)))
    tau, err = np.empty(6), np.empty(12)
    q, qd, vd, ad, kp, kv = (np.ascontiguousarray(a) for a in args)
    osc_torque_raw(kin.geometry, kin.tool, q, qd, np.ascontiguousarray(pd),
                   np.ascontiguousarray(quatd), vd, ad, kp, kv, *mats, g, tau, err)  # fmt: skip
    return tau, err[:6].copy(), err[6:].copy()
