"""
Rotations for the tool frame: unit quaternions in ROS order (x, y, z, w), rotation matrices,
the exponential map and its left Jacobian. Pure numpy; the kernels also compile with numba.

Conventions (the same as tf2 and geometry_msgs/Quaternion):

- A quaternion (x, y, z, w) is a Hamilton quaternion w + x i + y j + z k; q and -q are the
  same rotation. ``quat_multiply(a, b)`` is the rotation b followed by a (R(a) R(b)).
- ``matrix_from_quat(q)`` rotates vectors: v_0 = R v_6 for the tool frame's orientation.
- The rotation vector phi = theta u (unit axis u, angle theta [rad]) and exp([phi]x) = R.
- Orientation error (:func:`orientation_error`): the rotation that takes the actual
  orientation R to the desired R_d, measured in the base frame, q_e = q_d (x) conj(q), as
  e_o = 2 sgn(w_e) (x_e, y_e, z_e) = 2 sin(theta_e / 2) u_e [rad]: the shortest way round,
  equal to theta_e u_e to second order, bounded by 2 for any error.
- ``left_jacobian(phi)`` J_l maps the rotation-vector rate to the angular velocity in the
  base frame for R(t) = exp([phi(t)]x) R_0: omega = J_l(phi) phid (and J_l = I at phi = 0).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._inputs import finite_array
from ._jit import kernel

__all__ = [
    'quat_from_matrix',
    'matrix_from_quat',
    'quat_multiply',
    'quat_conjugate',
    'orientation_error',
    'exp_so3',
    'log_so3',
    'left_jacobian',
    'angular_rates',
    'quat_angle',
    'path_state_into',
    'transforms_from_poses',
]


@kernel
def quat_from_matrix_k(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """(x, y, z, w) of a rotation matrix given by its elements, w >= 0 (Shepperd's method:
    the largest of the four squares is divided by, so there is no cancellation)."""
    tr = r00 + r11 + r22
    if tr >= r00 and tr >= r11 and tr >= r22:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        w = 0.25 * s
        x = (r21 - r12) / s
        y = (r02 - r20) / s
        z = (r10 - r01) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        w = (r21 - r12) / s
        x = 0.25 * s
        y = (r01 + r10) / s
        z = (r02 + r20) / s
    elif r11 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        w = (r02 - r20) / s
        x = (r01 + r10) / s
        y = 0.25 * s
        z = (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
        w = (r10 - r01) / s
        x = (r02 + r20) / s
        y = (r12 + r21) / s
        z = 0.25 * s
    if w < 0.0:
        return -x, -y, -z, -w
    return x, y, z, w


@kernel
def matrix_from_quat_k(x, y, z, w):
    """The nine elements (row-major) of the rotation of a unit quaternion."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
            2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
            2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy))  # fmt: skip


@kernel
def quat_multiply_k(ax, ay, az, aw, bx, by, bz, bw):
    """Hamilton product a (x) b as (x, y, z, w)."""
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)  # fmt: skip


@kernel
def orientation_error_k(dx, dy, dz, dw, ax, ay, az, aw):
    """2 sgn(w_e) vec(q_e), q_e = q_d (x) conj(q_a) (module docstring) [rad]."""
    ex, ey, ez, ew = quat_multiply_k(dx, dy, dz, dw, -ax, -ay, -az, aw)
    s = 2.0 if ew >= 0.0 else -2.0
    return s * ex, s * ey, s * ez


@kernel
def exp_so3_k(px, py, pz):
    """The nine elements (row-major) of exp([phi]x), Rodrigues' formula; series near 0."""
    t2 = px * px + py * py + pz * pz
    if t2 < 1e-8:
        a = 1.0 - t2 / 6.0  # sin(t)/t
        b = 0.5 - t2 / 24.0  # (1 - cos t)/t^2
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    return (1.0 - b * (py * py + pz * pz), b * px * py - a * pz, b * px * pz + a * py,
            b * px * py + a * pz, 1.0 - b * (px * px + pz * pz), b * py * pz - a * px,
            b * px * pz - a * py, b * py * pz + a * px, 1.0 - b * (px * px + py * py))  # fmt: skip


@kernel
def _jl_coefficients(t2):
    """alpha = (1 - cos t)/t^2, beta = (t - sin t)/t^3 and their derivatives divided by t,
    alpha'/t and beta'/t, as series below t = 1e-2 (where the closed forms cancel)."""
    if t2 < 1e-4:
        al = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        be = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
        dal = -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0
        dbe = -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0
        return al, be, dal, dbe
    t = math.sqrt(t2)
    s, c = math.sin(t), math.cos(t)
    al = (1.0 - c) / t2
    be = (t - s) / (t2 * t)
    dal = (t * s - 2.0 * (1.0 - c)) / (t2 * t2)
    dbe = ((1.0 - c) * t - 3.0 * (t - s)) / (t2 * t2 * t)
    return al, be, dal, dbe


@kernel
def left_jacobian_apply_k(px, py, pz, vx, vy, vz):
    """J_l(phi) v = v + alpha phi x v + beta phi x (phi x v)."""
    al, be, _, _ = _jl_coefficients(px * px + py * py + pz * pz)
    cx, cy, cz = py * vz - pz * vy, pz * vx - px * vz, px * vy - py * vx
    ccx, ccy, ccz = py * cz - pz * cy, pz * cx - px * cz, px * cy - py * cx
    return vx + al * cx + be * ccx, vy + al * cy + be * ccy, vz + al * cz + be * ccz


@kernel
def angular_rates_k(px, py, pz, dx, dy, dz, ex, ey, ez):
    """
    omega = J_l(phi) phid and omegad = J_l(phi) phidd + (d/dt J_l) phid for the rotation
    vector phi (p*), its rate phid (d*) and second derivative phidd (e*), as 6 floats.
    """
    t2 = px * px + py * py + pz * pz
    al, be, dal, dbe = _jl_coefficients(t2)
    tdot_t = px * dx + py * dy + pz * dz  # t * dt/dt
    # phi x phid and phi x (phi x phid)
    cx, cy, cz = py * dz - pz * dy, pz * dx - px * dz, px * dy - py * dx
    ccx, ccy, ccz = py * cz - pz * cy, pz * cx - px * cz, px * cy - py * cx
    wx, wy, wz = dx + al * cx + be * ccx, dy + al * cy + be * ccy, dz + al * cz + be * ccz
    # J_l phidd
    fx, fy, fz = py * ez - pz * ey, pz * ex - px * ez, px * ey - py * ex
    ffx, ffy, ffz = py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx
    # d/dt J_l applied to phid: alpha' tdot [phi]x phid + alpha [phid]x phid (= 0)
    #   + beta' tdot [phi]x^2 phid + beta ([phid]x [phi]x + [phi]x [phid]x) phid
    # [phid]x [phi]x phid = phid x (phi x phid); [phi]x [phid]x phid = 0.
    gx, gy, gz = dy * cz - dz * cy, dz * cx - dx * cz, dx * cy - dy * cx
    ax = ex + al * fx + be * ffx + tdot_t * (dal * cx + dbe * ccx) + be * gx
    ay = ey + al * fy + be * ffy + tdot_t * (dal * cy + dbe * ccy) + be * gy
    az = ez + al * fz + be * ffz + tdot_t * (dal * cz + dbe * ccz) + be * gz
    return wx, wy, wz, ax, ay, az


# -- numpy wrappers ------------------------------------------------------------------------


def _vec(x, n: int, name: str) -> np.ndarray:
    return finite_array(x, name, (n,))


def _mat3(R, name: str = 'R') -> np.ndarray:
    return finite_array(R, name, (3, 3))


def quat_from_matrix(R) -> np.ndarray:
    """Unit quaternion (4,) (x, y, z, w), w >= 0, of a rotation matrix R (3, 3)."""
    R = _mat3(R)
    return np.array(quat_from_matrix_k(*R.ravel()))


def matrix_from_quat(q) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (4,) (x, y, z, w); q is normalised first
    (ValueError if its norm is below 1e-9)."""
    q = _vec(q, 4, 'quaternion')
    n = float(np.linalg.norm(q))
    if n < 1e-9:
        raise ValueError('quaternion has zero norm')
    return np.array(matrix_from_quat_k(*(q / n))).reshape(3, 3)


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a (x) b (4,) of two quaternions (4,) in (x, y, z, w) order."""
    return np.array(quat_multiply_k(*_vec(a, 4, 'a'), *_vec(b, 4, 'b')))


def quat_conjugate(q) -> np.ndarray:
    """(-x, -y, -z, w): the inverse of a unit quaternion (4,)."""
    q = _vec(q, 4, 'quaternion')
    return np.array([-q[0], -q[1], -q[2], q[3]])


def orientation_error(q_desired, q_actual) -> np.ndarray:
    """e_o (3,) [rad] in the base frame (module docstring), both quaternions (4,) unit."""
    return np.array(orientation_error_k(*_vec(q_desired, 4, 'q_desired'),
                                        *_vec(q_actual, 4, 'q_actual')))  # fmt: skip


def quat_angle(a, b) -> float:
    """The angle [rad] of the rotation between two unit quaternions (4,), in [0, pi]."""
    a, b = _vec(a, 4, 'a'), _vec(b, 4, 'b')
    return 2.0 * math.acos(min(1.0, abs(float(a @ b))))


def exp_so3(phi) -> np.ndarray:
    """exp([phi]x) (3, 3) for a rotation vector phi (3,) [rad]."""
    return np.array(exp_so3_k(*_vec(phi, 3, 'phi'))).reshape(3, 3)


def log_so3(R) -> np.ndarray:
    """The rotation vector phi (3,) [rad], |phi| <= pi, with exp([phi]x) = R (3, 3)
    (through the quaternion: no loss of accuracy near 0 or pi)."""
    x, y, z, w = quat_from_matrix_k(*_mat3(R).ravel())
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])
    theta = 2.0 * math.atan2(s, w)
    return np.array([x, y, z]) * (theta / s)


def left_jacobian(phi) -> np.ndarray:
    """J_l(phi) (3, 3) of SO(3): omega = J_l(phi) phid (module docstring)."""
    phi = _vec(phi, 3, 'phi')
    cols = [left_jacobian_apply_k(*phi, *e) for e in np.eye(3)]
    return np.array(cols).T


def angular_rates(phi, phid, phidd) -> tuple[np.ndarray, np.ndarray]:
    """(omega, omegad) (3,) each [rad/s], [rad/s^2] of R = exp([phi]x) R_0 from phi (3,)
    [rad], phid (3,) [rad/s] and phidd (3,) [rad/s^2]."""
    out = angular_rates_k(*_vec(phi, 3, 'phi'), *_vec(phid, 3, 'phid'),
                          *_vec(phidd, 3, 'phidd'))  # fmt: skip
    return np.array(out[:3]), np.array(out[3:])


@njit(cache=True)
def path_state_into(y, yd, ydd, p0, q0, Qp, Qo, out):
    """
    The tool frame's state from the six path axes of a Cartesian reference
    (:class:`puma560_control.cartesian.CartesianTrajectory`): y, yd, ydd (6,) the axes'
    position, rate and acceleration (3 position axes in the frame Qp (3, 3), 3 rotation-vector
    axes in the frame Qo (3, 3)); p0 (3,) [m] and q0 (4,) the start pose. out (19,) <-
    position (3,) [m], quaternion (4,), twist (6,) (v, omega), its rate (6,), with
    p = p0 + Qp y[:3], R = exp([phi]x) R(q0), phi = Qo y[3:], omega = J_l(phi) phid.
    """
    for i in range(3):
        p = p0[i]
        v = 0.0
        a = 0.0
        for j in range(3):
            p += Qp[i, j] * y[j]
            v += Qp[i, j] * yd[j]
            a += Qp[i, j] * ydd[j]
        out[i] = p
        out[7 + i] = v
        out[13 + i] = a
    ph = np.empty(3)
    phd = np.empty(3)
    phdd = np.empty(3)
    for i in range(3):
        ph[i] = Qo[i, 0] * y[3] + Qo[i, 1] * y[4] + Qo[i, 2] * y[5]
        phd[i] = Qo[i, 0] * yd[3] + Qo[i, 1] * yd[4] + Qo[i, 2] * yd[5]
        phdd[i] = Qo[i, 0] * ydd[3] + Qo[i, 1] * ydd[4] + Qo[i, 2] * ydd[5]
    t = math.sqrt(ph[0] * ph[0] + ph[1] * ph[1] + ph[2] * ph[2])
    if t < 1e-12:
        s, w = 0.5, 1.0
    else:
        s, w = math.sin(0.5 * t) / t, math.cos(0.5 * t)
    o = quat_multiply_k(s * ph[0], s * ph[1], s * ph[2], w, q0[0], q0[1], q0[2], q0[3])
    for i in range(4):
        out[3 + i] = o[i]
    r = angular_rates_k(ph[0], ph[1], ph[2], phd[0], phd[1], phd[2], phdd[0], phdd[1], phdd[2])
    for i in range(3):
        out[10 + i] = r[i]
        out[16 + i] = r[3 + i]


@njit(cache=True)
def transforms_from_poses(positions, quats, Ts):
    """
    Ts (M, 4, 4) <- the homogeneous transforms of M poses: positions (M, 3) [m] and
    quaternions (M, 4) (x, y, z, w), each normalised first as :func:`matrix_from_quat`
    does (its norm here a plain sum of squares, which may differ from numpy's in the last
    bit). Returns -1, or the index of the first quaternion whose norm is below 1e-9 (Ts
    is then filled only up to it): the caller raises. The batch form of a loop of
    :func:`matrix_from_quat` for a planner's path check (no Python call per pose).
    """
    for k in range(positions.shape[0]):
        x, y, z, w = quats[k, 0], quats[k, 1], quats[k, 2], quats[k, 3]
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if not n >= 1e-9:
            return k
        r = matrix_from_quat_k(x / n, y / n, z / n, w / n)
        for i in range(3):
            for j in range(3):
                Ts[k, i, j] = r[3 * i + j]
            Ts[k, i, 3] = positions[k, i]
            Ts[k, 3, i] = 0.0
        Ts[k, 3, 3] = 1.0
    return -1
