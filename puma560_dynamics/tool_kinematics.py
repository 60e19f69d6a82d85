"""
Kinematics of the PUMA 560's tool frame on Table A1: forward kinematics, the geometric
Jacobian and its derivative, the closed-form inverse kinematics with its eight branches,
and the three singularities. Pure numpy + numba, no ROS.

Frames (Table A1, Craig's modified DH, as :func:`puma560_dynamics.kinematics.link_transforms`):
frame 0 = ``base_link`` = frame 1 at q1 = 0, Z up. Frames 4, 5, 6 share their origin, the
wrist centre (the intersection of the axes of joints 4, 5, 6). The *tool frame* is frame 6
followed by an optional fixed offset T_6t (4, 4) (identity: the tool frame is frame 6 at the
wrist centre). Poses are (4, 4) homogeneous transforms of the tool frame in frame 0 [m].

Straight-line expressions (derived from Table A1; the tests check them against the generic
chain of ``link_transforms``), with c1 = cos q1, s23 = sin(q2 + q3), ..., d = d2 + d3:

    wrist centre  p_w = (c1 r - s1 d, s1 r + c1 d, d4 c23 - a2 s2 - a3 s23),
                  r = a2 c2 + a3 c23 + d4 s23                    (its x coordinate in frame 1)
    joint axes    z1 = (0, 0, 1), z2 = z3 = (-s1, c1, 0), z4 = (c1 s23, s1 s23, c23),
                  z5 = y4, z6 = -y5 (columns of R04, R05)
    Jacobian      J[:, i] = (z_i x (p - o_i), z_i), p the tool point, o_i a point of axis i:
                  o1 = o2 = 0 (axis 2 passes through the base origin), o3 the elbow
                  (a2 c1 c2 - d s1, a2 s1 c2 + d c1, -a2 s2), o4 = o5 = o6 = p_w.

Rows 0-2 of J give the tool point's linear velocity [m/s], rows 3-5 the tool frame's angular
velocity [rad/s], both in frame 0: (v, omega) = J(q) qd.

Its derivative, in the paper's quadratic form (like B and C of eq. 1):

    Jd qd = D(q) [qd qd] + E(q) [qd^2]          (6,)
    D[:, (j, k)] = (2 z_j x (z_k x (p - o_k)), z_j x z_k)   for j < k, in the order of [qd qd]
    E[:, j]      = (z_j x (z_j x (p - o_j)), 0)

(from dJ_k/dq_j = (z_j x (z_k x (p - o_k)), z_j x z_k) for j <= k and (z_k x J_j^v, 0) for
j > k, the derivatives of a revolute column).

Inverse kinematics (closed form for Table A1's offsets d2 = 0.2435, d3 = -0.0934,
a2 = 0.4318, a3 = -0.0203, d4 = 0.4331 m). With the wrist centre (px, py, pz) of the goal:

    r   = shoulder * sqrt(px^2 + py^2 - d^2),   q1 = atan2(py, px) - atan2(d, r)
    K   = (r^2 + pz^2 - a2^2 - a3^2 - d4^2) / (2 a2) = a3 c3 + d4 s3 = rho sin(q3 + psi),
          rho = sqrt(a3^2 + d4^2), psi = atan2(a3, d4)
    q3  = atan2(K, c sqrt(rho^2 - K^2)) - psi,   c = sign of cos(q3 + psi) = -elbow * shoulder
    q2  = atan2(-pz, r) - atan2(a3 s3 - d4 c3, a2 + a3 c3 + d4 s3)
    R36 = R03^T R06 = [[., ., s5 c4], [s5 c6, -s5 s6, -c5], [., ., s5 s4]]
    q5  = atan2(wrist * sqrt(R36[0,2]^2 + R36[2,2]^2), -R36[1,2])
    q4  = atan2(wrist R36[2,2], wrist R36[0,2]),  q6 = atan2(-wrist R36[1,1], wrist R36[1,0])

At s5 = 0 only q4 + q6 (c5 = 1) or q6 - q4 (c5 = -1) is defined: q4 is kept at the
``q_near`` given and q6 takes the rest.

Branches (flags +1 / -1; :data:`BRANCHES` in the order the solvers return them):

- ``shoulder`` = sign(r): +1 'left', the wrist centre at x1 > 0 (seen from the column,
  looking along the reach, the upper arm hangs on the left of the joint-1 axis, as a human
  left arm does, because d2 + d3 > 0 points along +y1); -1 'right'.
- ``elbow`` +1 'up': the elbow (origin of frame 3) lies above the line from the shoulder to
  the wrist centre; -1 'down'. It equals -shoulder * sign(cos(q3 + psi)). At the zero pose
  and at q = (0, -30, 60, 0, 45, 0) deg the arm is shoulder left, elbow down.
- ``wrist`` = sign(sin q5): +1 'noflip', -1 'flip'.

Singularities, each with a measure that is zero at it (:meth:`ToolKinematics.singularity`);
det J(q) = a2 (d4 c3 - a3 s3) r s5 for any tool offset (the tests check it):

- wrist: ``|sin q5|`` (axes 4 and 6 aligned; the zero pose is one);
- elbow: ``|cos(q3 + psi)| = |d4 c3 - a3 s3| / rho``, the cosine of the angle between the
  forearm's effective link (elbow to wrist centre) and the upper arm's normal: zero when the
  arm is fully stretched or folded (0.1 is 5.7 deg from full stretch);
- shoulder: ``|r|`` [m], the distance of the wrist centre from the line parallel to z1
  through the shoulder offset (x1 = 0, y1 = d2 + d3); for an offset-free arm it would be the
  wrist centre's distance from the z1 axis.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ._inputs import as_batch, joint_array, joint_arrays
from ._jit import kernel
from .parameters import MEASURED, Parameters
from .rne import PAIRS

__all__ = [
    'BRANCHES',
    'Branch',
    'IKSolutions',
    'Singularity',
    'ToolKinematics',
    'IK_UNREACHABLE_SHOULDER',
    'IK_UNREACHABLE_ELBOW',
    'jdot_qd_of',
]

# IK status codes (0 = solved).
IK_UNREACHABLE_SHOULDER = 1  # wrist centre inside the cylinder of radius |d2 + d3| about z1
IK_UNREACHABLE_ELBOW = 2  # wrist centre beyond full stretch or inside the folded reach


class Branch(NamedTuple):
    """IK branch flags, each +1 or -1 (module docstring): shoulder (+1 left), elbow (+1 up),
    wrist (+1 noflip)."""

    shoulder: int
    elbow: int
    wrist: int


BRANCHES = tuple(Branch(s, e, w) for s in (1, -1) for e in (1, -1) for w in (1, -1))


class Singularity(NamedTuple):
    """Singularity measures (module docstring): wrist |sin q5| [-], elbow |cos(q3 + psi)|
    [-], shoulder |r| [m]. Each () or (N,)."""

    wrist: np.ndarray | float
    elbow: np.ndarray | float
    shoulder: np.ndarray | float


class IKSolutions(NamedTuple):
    """All eight branches: q (8, 6) [rad] (NaN where unsolved), status (8,) int (0 solved,
    else an IK_* code), branches (8, 3) int, the flags of each row (:data:`BRANCHES`)."""

    q: np.ndarray
    status: np.ndarray
    branches: np.ndarray


# -- kernels -------------------------------------------------------------------------------


@kernel
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@kernel
def _chain(g, q):
    """
    The frames of the arm at q (indexable, 6 values): returns R06 as its columns x6, y6, z6,
    the joint axes z1..z6, the elbow o3 and the wrist centre o4, and the measures' signed
    values (r, cos(q3 + psi) * rho, s5). g = (a2, a3, d2, d3, d4).
    """
    a2, a3, d2, d3, d4 = g[0], g[1], g[2], g[3], g[4]
    d = d2 + d3
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c3, s3 = math.cos(q[2]), math.sin(q[2])
    q23 = q[1] + q[2]
    c23, s23 = math.cos(q23), math.sin(q23)
    c4, s4 = math.cos(q[3]), math.sin(q[3])
    c5, s5 = math.cos(q[4]), math.sin(q[4])
    c6, s6 = math.cos(q[5]), math.sin(q[5])
    # R03 columns
    x3 = (c1 * c23, s1 * c23, -s23)
    y3 = (-c1 * s23, -s1 * s23, -c23)
    z3 = (-s1, c1, 0.0)
    # alpha3 = +90: x' = c x + s z, y' = -s x + c z, z' = -y
    x4 = (c4 * x3[0] + s4 * z3[0], c4 * x3[1] + s4 * z3[1], c4 * x3[2] + s4 * z3[2])
    y4 = (-s4 * x3[0] + c4 * z3[0], -s4 * x3[1] + c4 * z3[1], -s4 * x3[2] + c4 * z3[2])
    z4 = (-y3[0], -y3[1], -y3[2])
    # alpha4 = -90: x' = c x - s z, y' = -s x - c z, z' = y
    x5 = (c5 * x4[0] - s5 * z4[0], c5 * x4[1] - s5 * z4[1], c5 * x4[2] - s5 * z4[2])
    y5 = (-s5 * x4[0] - c5 * z4[0], -s5 * x4[1] - c5 * z4[1], -s5 * x4[2] - c5 * z4[2])
    z5 = y4
    # alpha5 = +90
    x6 = (c6 * x5[0] + s6 * z5[0], c6 * x5[1] + s6 * z5[1], c6 * x5[2] + s6 * z5[2])
    y6 = (-s6 * x5[0] + c6 * z5[0], -s6 * x5[1] + c6 * z5[1], -s6 * x5[2] + c6 * z5[2])
    z6 = (-y5[0], -y5[1], -y5[2])
    r = a2 * c2 + a3 * c23 + d4 * s23
    o3 = (a2 * c1 * c2 - d * s1, a2 * s1 * c2 + d * c1, -a2 * s2)
    o4 = (c1 * r - s1 * d, s1 * r + c1 * d, d4 * c23 - a2 * s2 - a3 * s23)
    z1 = (0.0, 0.0, 1.0)
    return x6, y6, z6, (z1, z3, z3, z4, z5, z6), o3, o4, (r, d4 * c3 - a3 * s3, s5)


@kernel
def _tool_point(x6, y6, z6, o4, tool):
    """The tool point p = o4 + R06 t (3-tuple) for the tool offset's translation t."""
    tx, ty, tz = tool[0, 3], tool[1, 3], tool[2, 3]
    p = (o4[0] + x6[0] * tx + y6[0] * ty + z6[0] * tz,
         o4[1] + x6[1] * tx + y6[1] * ty + z6[1] * tz,
         o4[2] + x6[2] * tx + y6[2] * ty + z6[2] * tz)  # fmt: skip
    return p


@kernel
def _fk_into(g, tool, q, T):
    """T (4, 4) <- the tool pose at q; returns the chain for reuse."""
    x6, y6, z6, zs, o3, o4, meas = _chain(g, q)
    p = _tool_point(x6, y6, z6, o4, tool)
    for i in range(3):
        for j in range(3):
            T[i, j] = x6[i] * tool[0, j] + y6[i] * tool[1, j] + z6[i] * tool[2, j]
        T[i, 3] = p[i]
        T[3, i] = 0.0
    T[3, 3] = 1.0
    return zs, o3, o4, p


@kernel
def _jacobian_into(zs, o3, o4, p, J):
    """J (6, 6) <- the geometric Jacobian from the chain (module docstring)."""
    for i in range(6):
        z = zs[i]
        if i < 2:
            w = (p[0], p[1], p[2])
        elif i == 2:
            w = (p[0] - o3[0], p[1] - o3[1], p[2] - o3[2])
        else:
            w = (p[0] - o4[0], p[1] - o4[1], p[2] - o4[2])
        v = _cross(z[0], z[1], z[2], w[0], w[1], w[2])
        J[0, i], J[1, i], J[2, i] = v[0], v[1], v[2]
        J[3, i], J[4, i], J[5, i] = z[0], z[1], z[2]


@kernel
def _lever(i, o3, o4, p):
    if i < 2:
        return p[0], p[1], p[2]
    if i == 2:
        return p[0] - o3[0], p[1] - o3[1], p[2] - o3[2]
    return p[0] - o4[0], p[1] - o4[1], p[2] - o4[2]


@kernel
def _jdot_terms_into(zs, o3, o4, p, D, E):
    """D (6, 15), E (6, 6) <- Jd qd = D [qd qd] + E [qd^2] (module docstring)."""
    m = 0
    for j in range(6):
        zj = zs[j]
        wj = _lever(j, o3, o4, p)
        u = _cross(zj[0], zj[1], zj[2], wj[0], wj[1], wj[2])
        uu = _cross(zj[0], zj[1], zj[2], u[0], u[1], u[2])
        E[0, j], E[1, j], E[2, j] = uu[0], uu[1], uu[2]
        E[3, j], E[4, j], E[5, j] = 0.0, 0.0, 0.0
        for k in range(j + 1, 6):
            zk = zs[k]
            wk = _lever(k, o3, o4, p)
            v = _cross(zk[0], zk[1], zk[2], wk[0], wk[1], wk[2])
            vv = _cross(zj[0], zj[1], zj[2], v[0], v[1], v[2])
            zz = _cross(zj[0], zj[1], zj[2], zk[0], zk[1], zk[2])
            D[0, m], D[1, m], D[2, m] = 2.0 * vv[0], 2.0 * vv[1], 2.0 * vv[2]
            D[3, m], D[4, m], D[5, m] = zz[0], zz[1], zz[2]
            m += 1


@njit(cache=True)
def _fk_many(g, tool, Q, T):
    for n in range(Q.shape[0]):
        for i in range(6):
            if not np.isfinite(Q[n, i]):
                return n
        _fk_into(g, tool, Q[n], T[n])
    return -1


@njit(cache=True)
def _fk_jac_many(g, tool, Q, T, J):
    for n in range(Q.shape[0]):
        for i in range(6):
            if not np.isfinite(Q[n, i]):
                return n
        zs, o3, o4, p = _fk_into(g, tool, Q[n], T[n])
        _jacobian_into(zs, o3, o4, p, J[n])
    return -1


@njit(cache=True)
def _jac_terms_many(g, tool, Q, T, J, D, E):
    for n in range(Q.shape[0]):
        for i in range(6):
            if not np.isfinite(Q[n, i]):
                return n
        zs, o3, o4, p = _fk_into(g, tool, Q[n], T[n])
        _jacobian_into(zs, o3, o4, p, J[n])
        _jdot_terms_into(zs, o3, o4, p, D[n], E[n])
    return -1


@kernel
def _measures_into(g, signed, out):
    """out (3,) <- the measures wrist, elbow, shoulder from _chain's signed values."""
    out[0] = abs(signed[2])
    out[1] = abs(signed[1]) / math.sqrt(g[1] * g[1] + g[4] * g[4])
    out[2] = abs(signed[0])


@njit(cache=True)
def _measures_many(g, Q, out):
    for n in range(Q.shape[0]):
        for i in range(6):
            if not np.isfinite(Q[n, i]):
                return n
        _measures_into(g, _chain(g, Q[n])[6], out[n])
    return -1


@kernel
def _wrap_near(x, near):
    """x + 2 pi k nearest to ``near``."""
    return x + 2.0 * math.pi * math.floor((near - x) / (2.0 * math.pi) + 0.5)


@kernel
def _ik_one(g, tool_inv, T, shoulder, elbow, wrist, q_near, out):
    """
    out (6,) <- the IK solution of branch (shoulder, elbow, wrist) for the tool pose T
    (4, 4), each angle the 2 pi representative nearest q_near (6,). Returns 0 or an IK_* code.
    """
    a2, a3, d2, d3, d4 = g[0], g[1], g[2], g[3], g[4]
    d = d2 + d3
    # R06 = R0t R6t^T and the wrist centre p_w = p - R06 t (T06 = T T_6t^-1).
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = T[i, 0] * tool_inv[0, j] + T[i, 1] * tool_inv[1, j] + T[i, 2] * tool_inv[2, j]
    px = T[0, 0] * tool_inv[0, 3] + T[0, 1] * tool_inv[1, 3] + T[0, 2] * tool_inv[2, 3] + T[0, 3]
    py = T[1, 0] * tool_inv[0, 3] + T[1, 1] * tool_inv[1, 3] + T[1, 2] * tool_inv[2, 3] + T[1, 3]
    pz = T[2, 0] * tool_inv[0, 3] + T[2, 1] * tool_inv[1, 3] + T[2, 2] * tool_inv[2, 3] + T[2, 3]
    rr = px * px + py * py - d * d
    if rr < 0.0:
        return IK_UNREACHABLE_SHOULDER
    r = shoulder * math.sqrt(rr)
    q1 = math.atan2(py, px) - math.atan2(d, r)
    rho2 = a3 * a3 + d4 * d4
    K = (rr + pz * pz - a2 * a2 - rho2) / (2.0 * a2)
    disc = rho2 - K * K
    if disc < 0.0:
        return IK_UNREACHABLE_ELBOW
    q3 = math.atan2(K, -elbow * shoulder * math.sqrt(disc)) - math.atan2(a3, d4)
    c3, s3 = math.cos(q3), math.sin(q3)
    q2 = math.atan2(-pz, r) - math.atan2(a3 * s3 - d4 * c3, a2 + a3 * c3 + d4 * s3)
    c1, s1 = math.cos(q1), math.sin(q1)
    q23 = q2 + q3
    c23, s23 = math.cos(q23), math.sin(q23)
    # R36 = R03^T R; rows of R03^T are the columns x3, y3, z3 of R03.
    x3 = (c1 * c23, s1 * c23, -s23)
    y3 = (-c1 * s23, -s1 * s23, -c23)
    z3 = (-s1, c1, 0.0)
    r00 = x3[0] * R[0, 0] + x3[1] * R[1, 0] + x3[2] * R[2, 0]
    r02 = x3[0] * R[0, 2] + x3[1] * R[1, 2] + x3[2] * R[2, 2]
    r10 = y3[0] * R[0, 0] + y3[1] * R[1, 0] + y3[2] * R[2, 0]
    r11 = y3[0] * R[0, 1] + y3[1] * R[1, 1] + y3[2] * R[2, 1]
    r12 = y3[0] * R[0, 2] + y3[1] * R[1, 2] + y3[2] * R[2, 2]
    r20 = z3[0] * R[0, 0] + z3[1] * R[1, 0] + z3[2] * R[2, 0]
    r22 = z3[0] * R[0, 2] + z3[1] * R[1, 2] + z3[2] * R[2, 2]
    s5abs = math.sqrt(r02 * r02 + r22 * r22)
    q5 = math.atan2(wrist * s5abs, -r12)
    if s5abs > 1e-12:
        q4 = math.atan2(wrist * r22, wrist * r02)
        q6 = math.atan2(-wrist * r11, wrist * r10)
    else:  # wrist singular: keep q4, give q6 the rest
        q4 = q_near[3]
        if -r12 > 0.0:
            q6 = math.atan2(r20, r00) - q4
        else:
            q6 = math.atan2(r20, -r00) + q4
    out[0] = _wrap_near(q1, q_near[0])
    out[1] = _wrap_near(q2, q_near[1])
    out[2] = _wrap_near(q3, q_near[2])
    out[3] = _wrap_near(q4, q_near[3])
    out[4] = _wrap_near(q5, q_near[4])
    out[5] = _wrap_near(q6, q_near[5])
    return 0


@njit(cache=True)
def _ik_all(g, tool_inv, T, q_near, out, status):
    b = 0
    for s in (1.0, -1.0):
        for e in (1.0, -1.0):
            for w in (1.0, -1.0):
                status[b] = _ik_one(g, tool_inv, T, s, e, w, q_near, out[b])
                if status[b] != 0:
                    for i in range(6):
                        out[b, i] = np.nan
                b += 1


@njit(cache=True)
def _ik_branch(g, tool_inv, T, shoulder, elbow, wrist, q_near, out):
    """_ik_one compiled (called from Python, a kernel runs as Python)."""
    return _ik_one(g, tool_inv, T, shoulder, elbow, wrist, q_near, out)


@njit(cache=True)
def _ik_path(g, tool_inv, Ts, shoulder, elbow, wrist, q_start, out, status):
    """IK along a sequence of poses (N, 4, 4) on one branch, each sample's angles nearest
    the previous solution (the first nearest q_start); returns the first failed index or -1.
    """
    near = q_start.copy()
    for n in range(Ts.shape[0]):
        status[n] = _ik_one(g, tool_inv, Ts[n], shoulder, elbow, wrist, near, out[n])
        if status[n] != 0:
            return n
        for i in range(6):
            near[i] = out[n, i]
    return -1


# -- the class -----------------------------------------------------------------------------


def _check_geometry(params: Parameters) -> np.ndarray:
    """(a2, a3, d2, d3, d4) of Table A1, after checking the structure the closed forms assume."""
    alpha = np.rad2deg(np.asarray(params.dh_alpha))
    if not np.allclose(alpha, [0.0, -90.0, 0.0, 90.0, -90.0, 90.0], atol=1e-9):
        raise ValueError(f'dh_alpha must be (0, -90, 0, 90, -90, 90) deg as in Table A1, got '
                         f'{alpha.tolist()}')  # fmt: skip
    a, d = np.asarray(params.dh_a), np.asarray(params.dh_d)
    if a[0] != 0.0 or a[1] != 0.0 or a[4] != 0.0 or a[5] != 0.0:
        raise ValueError(f'dh_a must be (0, 0, a2, a3, 0, 0) as in Table A1, got {a.tolist()}')
    if d[0] != 0.0 or d[4] != 0.0 or d[5] != 0.0:
        raise ValueError(f'dh_d must be (0, d2, d3, d4, 0, 0) as in Table A1, got {d.tolist()}')
    if a[2] <= 0.0:
        raise ValueError(f'a2 must be > 0, got {a[2]}')
    return np.array([a[2], a[3], d[1], d[2], d[3]], dtype=np.float64)


def _transform(T, name: str) -> np.ndarray:
    try:
        a = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be a (4, 4) transform: {exc}') from None
    if a.shape[-2:] != (4, 4):
        raise ValueError(f'{name} must have shape (4, 4) or (N, 4, 4), got {a.shape}')
    if not np.isfinite(a).all():
        raise ValueError(f'{name} contains NaN or infinite values')
    R = a[..., :3, :3]
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max()
    if err > 1e-6:
        raise ValueError(f'{name} rotation is not orthonormal (|R^T R - I| = {err:.3g})')
    if np.any(np.linalg.det(R) < 0.0):
        raise ValueError(f'{name} rotation is a reflection (det < 0)')
    if np.abs(a[..., 3, :] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-12:
        raise ValueError(f'{name} last row must be (0, 0, 0, 1)')
    return np.ascontiguousarray(a)


class ToolKinematics:
    """
    Forward and inverse kinematics of the tool frame (module docstring).

    params: a :class:`Parameters` whose Table A1 structure is the PUMA's (its lengths a2, a3,
    d2, d3, d4 are used). tool: the fixed tool offset T_6t (4, 4) [m] of the tool frame in
    frame 6, default identity (the tool frame is frame 6 at the wrist centre).

    Methods take q (6,) [rad] or (N, 6) and return the matching leading axis. Poses are
    (4, 4) homogeneous transforms of the tool frame in frame 0 = base_link [m].
    """

    def __init__(self, params: Parameters = MEASURED, tool=None):
        if not isinstance(params, Parameters):
            raise ValueError(f'params must be a Parameters, got {type(params).__name__}')
        self.geometry = _check_geometry(params)
        self.geometry.setflags(write=False)
        self.tool = _transform(np.eye(4) if tool is None else tool, 'tool')
        self.tool_inv = np.linalg.inv(self.tool)
        self.tool.setflags(write=False)
        self.tool_inv.setflags(write=False)
        a2, a3, d2, d3, d4 = self.geometry
        self.shoulder_offset = float(d2 + d3)  # d [m]
        self.rho = math.hypot(a3, d4)  # [m] elbow to wrist centre
        self.psi = math.atan2(a3, d4)  # [rad]

    def __repr__(self):
        return f'ToolKinematics(geometry={self.geometry.tolist()}, tool={self.tool.tolist()})'

    # -- forward ----------------------------------------------------------------------
    def fk(self, q) -> np.ndarray:
        """Tool pose (4, 4) or (N, 4, 4) [m] in frame 0."""
        Q, batched = as_batch(q)
        T = np.empty((Q.shape[0], 4, 4))
        if _fk_many(self.geometry, self.tool, Q, T) >= 0:
            joint_array(q, 'q')
        return T if batched else T[0]

    def fk_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(T, J): tool pose (4, 4) [m] and geometric Jacobian (6, 6) [m/rad; 1] (rows v,
        omega in frame 0), or (N, 4, 4) and (N, 6, 6)."""
        Q, batched = as_batch(q)
        n = Q.shape[0]
        T, J = np.empty((n, 4, 4)), np.empty((n, 6, 6))
        if _fk_jac_many(self.geometry, self.tool, Q, T, J) >= 0:
            joint_array(q, 'q')
        return (T, J) if batched else (T[0], J[0])

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6, 6) or (N, 6, 6): (v [m/s], omega [rad/s]) = J qd."""
        return self.fk_jacobian(q)[1]

    def jacobian_terms(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(T, J, D, E) with Jd qd = D [qd qd] + E [qd^2]: T (4, 4), J (6, 6), D (6, 15) in
        the [qd qd] order of eq. 1 [m/rad^2; 1/rad], E (6, 6); or with a leading N."""
        Q, batched = as_batch(q)
        n = Q.shape[0]
        T, J = np.empty((n, 4, 4)), np.empty((n, 6, 6))
        D, E = np.empty((n, 6, 15)), np.empty((n, 6, 6))
        if _jac_terms_many(self.geometry, self.tool, Q, T, J, D, E) >= 0:
            joint_array(q, 'q')
        if batched:
            return T, J, D, E
        return T[0], J[0], D[0], E[0]

    def jdot_qd(self, q, qd) -> np.ndarray:
        """Jd qd (6,) or (N, 6) [m/s^2; rad/s^2]: the tool's acceleration at qdd = 0."""
        (q, qd), _ = joint_arrays(q=q, qd=qd)
        _, _, D, E = self.jacobian_terms(q)
        return jdot_qd_of(D, E, qd)

    def wrist_centre(self, q) -> np.ndarray:
        """Origin of frames 4-6 in frame 0 (3,) or (N, 3) [m] (independent of the tool)."""
        Q, batched = as_batch(q)
        T = np.empty((Q.shape[0], 4, 4))
        if _fk_many(self.geometry, np.eye(4), Q, T) >= 0:
            joint_array(q, 'q')
        p = T[:, :3, 3]
        return p if batched else p[0]

    # -- singularities ----------------------------------------------------------------
    def singularity(self, q) -> Singularity:
        """The three measures (module docstring), each () or (N,)."""
        Q, batched = as_batch(q)
        out = np.empty((Q.shape[0], 3))
        if _measures_many(self.geometry, Q, out) >= 0:
            joint_array(q, 'q')
        if batched:
            return Singularity(out[:, 0], out[:, 1], out[:, 2])
        return Singularity(float(out[0, 0]), float(out[0, 1]), float(out[0, 2]))

    def branch(self, q) -> Branch:
        """The IK branch flags of one configuration q (6,) (sign 0 counts as +1)."""
        q, batched = joint_array(q, 'q')
        if batched:
            raise ValueError('branch takes one configuration of shape (6,)')
        a2, a3, d2, d3, d4 = self.geometry
        q23 = q[1] + q[2]
        r = a2 * math.cos(q[1]) + a3 * math.cos(q23) + d4 * math.sin(q23)
        ce = d4 * math.cos(q[2]) - a3 * math.sin(q[2])
        shoulder = 1 if r >= 0.0 else -1
        elbow = -shoulder * (1 if ce >= 0.0 else -1)
        wrist = 1 if math.sin(q[4]) >= 0.0 else -1
        return Branch(shoulder, elbow, wrist)

    # -- inverse ----------------------------------------------------------------------
    def _pose(self, T) -> np.ndarray:
        T = _transform(T, 'T')
        if T.shape != (4, 4):
            raise ValueError(f'T must have shape (4, 4), got {T.shape}')
        return T

    def _near(self, q_near) -> np.ndarray:
        if q_near is None:
            return np.zeros(6)
        q, batched = joint_array(q_near, 'q_near')
        if batched:
            raise ValueError('q_near must have shape (6,)')
        return q

    def ik(self, T, q_near=None) -> IKSolutions:
        """
        All eight IK branches of the tool pose T (4, 4). Each angle is the 2 pi
        representative nearest ``q_near`` (6,) [rad] (default 0, i.e. in [-pi, pi]); at a
        wrist singularity q4 = q_near[3]. Joint limits are not applied here.
        """
        T = self._pose(T)
        out = np.empty((8, 6))
        status = np.zeros(8, dtype=np.int64)
        _ik_all(self.geometry, self.tool_inv, T, self._near(q_near), out, status)
        return IKSolutions(out, status, np.array(BRANCHES, dtype=np.int64))

    def ik_branch(self, T, branch: Branch, q_near=None) -> np.ndarray:
        """The IK solution (6,) [rad] of one branch for the tool pose T (4, 4), angles nearest
        ``q_near``; ValueError if the pose is out of reach."""
        T = self._pose(T)
        s, e, w = _flags(branch)
        out = np.empty(6)
        code = _ik_one(self.geometry, self.tool_inv, T, float(s), float(e), float(w),
                       self._near(q_near), out)  # fmt: skip
        if code:
            raise ValueError(_IK_MESSAGES[code])
        return out

    def ik_branch_checked(self, T: np.ndarray, flags: tuple[float, float, float],
                          q_near: np.ndarray) -> np.ndarray:  # fmt: skip
        """:meth:`ik_branch` for inputs already checked: T (4, 4) float64 a proper rigid
        transform, flags (shoulder, elbow, wrist) each +1.0 or -1.0, q_near (6,) float64
        finite [rad]. For a loop that checked its path once (the servo's IK baseline runs
        this every period: the checks of T cost more than the IK). Compiled (ik_branch runs
        the same kernel as Python: the same numbers, test_servo_reference holds them to the
        bit). ValueError if the pose is out of reach."""
        out = np.empty(6)
        code = _ik_branch(self.geometry, self.tool_inv, T, flags[0], flags[1], flags[2], q_near,
                          out)  # fmt: skip
        if code:
            raise ValueError(_IK_MESSAGES[code])
        return out

    def ik_path(self, Ts, branch: Branch, q_start) -> tuple[np.ndarray, int]:
        """
        IK along poses Ts (N, 4, 4) on one branch, each sample nearest the previous one
        (the first nearest q_start (6,) [rad]). Returns (q (N, 6) [rad], index of the first
        unreachable sample or -1); rows from that index on are not computed.
        """
        Ts = _transform(Ts, 'Ts')
        if Ts.ndim != 3:
            raise ValueError(f'Ts must have shape (N, 4, 4), got {Ts.shape}')
        s, e, w = _flags(branch)
        q0 = self._near(q_start)
        out = np.full((Ts.shape[0], 6), np.nan)
        status = np.zeros(Ts.shape[0], dtype=np.int64)
        bad = _ik_path(self.geometry, self.tool_inv, Ts, float(s), float(e), float(w), q0,
                       out, status)  # fmt: skip
        return out, int(bad)


# [qd qd] of eq. 1 as index arrays: (qd1 qd2, qd1 qd3, ..., qd5 qd6), PAIRS' order
_PJ = np.array([j for j, _ in PAIRS])
_PK = np.array([k for _, k in PAIRS])


def jdot_qd_of(D: np.ndarray, E: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Jd qd = D [qd qd] + E [qd^2] (6,) or (N, 6) [m/s^2; rad/s^2] from the terms of
    :meth:`ToolKinematics.jacobian_terms` D (6, 15), E (6, 6) (or with a leading N) and qd
    (6,) or (N, 6) float64 [rad/s], unchecked (:meth:`ToolKinematics.jdot_qd` checks)."""
    prod = qd[..., _PJ] * qd[..., _PK]
    return (np.einsum('...ip,...p->...i', D, prod)
            + np.einsum('...ij,...j->...i', E, qd * qd))  # fmt: skip


_IK_MESSAGES = {
    IK_UNREACHABLE_SHOULDER: 'the wrist centre is inside the cylinder of radius |d2 + d3| '
                             'about the joint-1 axis',
    IK_UNREACHABLE_ELBOW: 'the wrist centre is out of reach (beyond full stretch or inside '
                          'the folded elbow)',
}


def _flags(branch) -> tuple[int, int, int]:
    try:
        s, e, w = branch
    except (TypeError, ValueError):
        raise ValueError(f'branch must be (shoulder, elbow, wrist), got {branch!r}') from None
    for name, f in (('shoulder', s), ('elbow', e), ('wrist', w)):
        if f not in (1, -1):
            raise ValueError(f'branch {name} must be +1 or -1, got {f!r}')
    return int(s), int(e), int(w)
