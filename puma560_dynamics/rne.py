"""
Recursive Newton-Euler (RNE) dynamics of the PUMA 560, from the measured parameters.

Built directly on Tables 4-6 and the modified Denavit-Hartenberg parameters of Table A1
(Craig's convention, Craig 1986 eq. 6.45-6.53), not on the lumped constants, so that it is an
independent check of the explicit model. As in the paper, the motor and drive inertia Im_i
enters joint i only (Im_i * qdd_i, i.e. on A_ii). Gravity is ``g`` along -Z0 (Z1 up).

Extended, as the paper's authors did (section 2, "in a manner similar to that of Walker and
Orin"), to give the elements of A, B, C and g individually:

- g(q)     = RNE(q, 0, 0) with gravity;
- A[:, j]  = RNE(q, 0, e_j) without gravity;
- C[:, j]  = RNE(q, e_j, 0) without gravity (torque from qd_j^2);
- B[:, jk] = RNE(q, e_j + e_k, 0) - C[:, j] - C[:, k] without gravity (torque from qd_j qd_k).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._inputs import check_joint_arrays, joint_array, joint_arrays
from ._jit import kernel
from .parameters import MEASURED, Parameters

__all__ = ['RNE', 'rne_link_table', 'rne_torque_kernel', 'PAIRS']

# The 15 velocity products of [qd qd] in the paper's order (eq. 1): (1,2), (1,3), ... (5,6).
PAIRS = tuple((j, k) for j in range(6) for k in range(j + 1, 6))


def _snap(x: float) -> float:
    """Exact 0 and +-1 for the cosines and sines of the right angles of Table A1."""
    for v in (0.0, 1.0, -1.0):
        if abs(x - v) < 1e-15:
            return v
    return x


def rne_link_table(p: Parameters) -> np.ndarray:
    """
    (6, 12) per-link constants of the RNE, row i-1 for link i:
    cos alpha_{i-1}, sin alpha_{i-1}, a_{i-1}, d_i, m_i, r_x, r_y, r_z, I_xx, I_yy, I_zz, Im_i.
    """
    rows = []
    for i, lk in enumerate(p.links):
        rows.append([
            _snap(np.cos(p.dh_alpha[i])), _snap(np.sin(p.dh_alpha[i])), p.dh_a[i], p.dh_d[i],
            lk.mass, *lk.com, *lk.inertia, p.motor_inertia[i],
        ])  # fmt: skip
    return np.array(rows, dtype=float)


@kernel
def rne_torque_kernel(P, q, qd, qdd, grav):
    """
    Joint torques (6-tuple) [N m] of the RNE; Craig's outward/inward recursions.

    P: (6, 12) from :func:`rne_link_table`. q, qd, qdd: indexable by joint 0..5 (floats, or
    equal-shape arrays for a batch). grav: gravity [m/s^2] (0 to leave it out).
    """
    # Base (frame 0): at rest, accelerating upward at g to account for gravity.
    wx = 0.0
    wy = wx
    wz = wx
    dwx = wx
    dwy = wx
    dwz = wx
    ax = wx
    ay = wx
    az = grav
    Fs = []
    Ns = []
    sines = []
    cosines = []
    for i in range(6):
        ca = P[i, 0]
        sa = P[i, 1]
        a = P[i, 2]
        d = P[i, 3]
        st = np.sin(q[i])
        ct = np.cos(q[i])
        sines.append(st)
        cosines.append(ct)
        # P_i: origin of frame i in frame i-1 = (a_{i-1}, -s alpha d_i, c alpha d_i).
        px = a
        py = -sa * d
        pz = ca * d
        # Linear acceleration of origin i, in frame i-1 (Craig 6.47 before rotation).
        # dw x P + w x (w x P) + a
        cx = wy * pz - wz * py
        cy = wz * px - wx * pz
        cz = wx * py - wy * px
        lx = dwy * pz - dwz * py + (wy * cz - wz * cy) + ax
        ly = dwz * px - dwx * pz + (wz * cx - wx * cz) + ay
        lz = dwx * py - dwy * px + (wx * cy - wy * cx) + az
        # Rotate vectors of frame i-1 into frame i: R^T v with R = Rx(alpha) Rz(theta).
        uy = ca * ly + sa * lz
        ax = ct * lx + st * uy
        ay = -st * lx + ct * uy
        az = -sa * ly + ca * lz
        uy = ca * wy + sa * wz
        rwx = ct * wx + st * uy
        rwy = -st * wx + ct * uy
        rwz = -sa * wy + ca * wz
        uy = ca * dwy + sa * dwz
        rdx = ct * dwx + st * uy
        rdy = -st * dwx + ct * uy
        rdz = -sa * dwy + ca * dwz
        # Craig 6.45, 6.46 (revolute joint about z_i).
        wx = rwx
        wy = rwy
        wz = rwz + qd[i]
        dwx = rdx + rwy * qd[i]
        dwy = rdy - rwx * qd[i]
        dwz = rdz + qdd[i]
        # Craig 6.48-6.50: centre-of-gravity acceleration, force and moment.
        m = P[i, 4]
        rx = P[i, 5]
        ry = P[i, 6]
        rz = P[i, 7]
        cx = wy * rz - wz * ry
        cy = wz * rx - wx * rz
        cz = wx * ry - wy * rx
        vcx = dwy * rz - dwz * ry + (wy * cz - wz * cy) + ax
        vcy = dwz * rx - dwx * rz + (wz * cx - wx * cz) + ay
        vcz = dwx * ry - dwy * rx + (wx * cy - wy * cx) + az
        Ixx = P[i, 8]
        Iyy = P[i, 9]
        Izz = P[i, 10]
        hx = Ixx * wx
        hy = Iyy * wy
        hz = Izz * wz
        Fs.append((m * vcx, m * vcy, m * vcz))
        Ns.append((Ixx * dwx + (wy * hz - wz * hy),
                   Iyy * dwy + (wz * hx - wx * hz),
                   Izz * dwz + (wx * hy - wy * hx)))  # fmt: skip
    # Inward recursion, Craig 6.51-6.53.
    tau = []
    fx = Fs[5][0]
    fy = Fs[5][1]
    fz = Fs[5][2]
    rx = P[5, 5]
    ry = P[5, 6]
    rz = P[5, 7]
    nx = Ns[5][0] + (ry * fz - rz * fy)
    ny = Ns[5][1] + (rz * fx - rx * fz)
    nz = Ns[5][2] + (rx * fy - ry * fx)
    tau.append(nz + P[5, 11] * qdd[5])
    for i in range(4, -1, -1):
        # Rotate f_{i+1}, n_{i+1} from frame i+1 into frame i: R v, R = Rx(alpha_i) Rz(q_{i+1}).
        ca = P[i + 1, 0]
        sa = P[i + 1, 1]
        a = P[i + 1, 2]
        d = P[i + 1, 3]
        st = sines[i + 1]
        ct = cosines[i + 1]
        tx = ct * fx - st * fy
        ty = st * fx + ct * fy
        gfx = tx
        gfy = ca * ty - sa * fz
        gfz = sa * ty + ca * fz
        tx = ct * nx - st * ny
        ty = st * nx + ct * ny
        gnx = tx
        gny = ca * ty - sa * nz
        gnz = sa * ty + ca * nz
        px = a
        py = -sa * d
        pz = ca * d
        Fx = Fs[i][0]
        Fy = Fs[i][1]
        Fz = Fs[i][2]
        rx = P[i, 5]
        ry = P[i, 6]
        rz = P[i, 7]
        fx = gfx + Fx
        fy = gfy + Fy
        fz = gfz + Fz
        nx = Ns[i][0] + gnx + (ry * Fz - rz * Fy) + (py * gfz - pz * gfy)
        ny = Ns[i][1] + gny + (rz * Fx - rx * Fz) + (pz * gfx - px * gfz)
        nz = Ns[i][2] + gnz + (rx * Fy - ry * Fx) + (px * gfy - py * gfx)
        tau.append(nz + P[i, 11] * qdd[i])
    return (tau[5], tau[4], tau[3], tau[2], tau[1], tau[0])


@njit('int64(float64[:, ::1], float64[::1], float64[::1], float64[::1], float64, float64[::1])',
      cache=True)
def _torque_one(P, q, qd, qdd, grav, out):
    """Single-state torque into ``out``; returns the code of ``check_joint_arrays``."""
    bad = check_joint_arrays(q, qd, qdd)
    if bad:
        return bad
    t = rne_torque_kernel(P, q, qd, qdd, grav)
    for j in range(6):
        out[j] = t[j]
    return 0


@njit(cache=True)
def _torque_many(P, Q, QD, QDD, grav, out):
    for n in range(Q.shape[0]):
        t = rne_torque_kernel(P, Q[n], QD[n], QDD[n], grav)
        for j in range(6):
            out[n, j] = t[j]


@njit(cache=True)
def _terms_many(P, Q, grav, A, B, C, g):
    """A (N,6,6), B (N,6,15), C (N,6,6), g (N,6) by RNE passes (module docstring)."""
    z = np.zeros(6)
    e = np.zeros(6)
    for n in range(Q.shape[0]):
        q = Q[n]
        t = rne_torque_kernel(P, q, z, z, grav)
        for i in range(6):
            g[n, i] = t[i]
        for j in range(6):
            e[:] = 0.0
            e[j] = 1.0
            t = rne_torque_kernel(P, q, z, e, 0.0)
            for i in range(6):
                A[n, i, j] = t[i]
            t = rne_torque_kernel(P, q, e, z, 0.0)
            for i in range(6):
                C[n, i, j] = t[i]
        col = 0
        for j in range(6):
            for k in range(j + 1, 6):
                e[:] = 0.0
                e[j] = 1.0
                e[k] = 1.0
                t = rne_torque_kernel(P, q, e, z, 0.0)
                for i in range(6):
                    B[n, i, col] = t[i] - C[n, i, j] - C[n, i, k]
                col += 1


class RNE:
    """
    The PUMA 560 dynamics by recursive Newton-Euler, from a :class:`Parameters`.

    Same interface as :class:`puma560_dynamics.ExplicitModel`: ``A(q)`` (6, 6) [kg m^2],
    ``B(q)`` (6, 15) [kg m^2] in the [qd qd] order of eq. 1, ``C(q)`` (6, 6) [kg m^2],
    ``g(q)`` (6,) [N m], ``torque(q, qd, qdd)`` (6,) [N m]; every one also takes (N, 6) and
    returns the batch (N, ...). Angles [rad], rates [rad/s], accelerations [rad/s^2].
    """

    def __init__(self, params: Parameters = MEASURED):
        if not isinstance(params, Parameters):
            raise ValueError(f'params must be a Parameters, got {type(params).__name__}')
        self.params = params
        self.P = rne_link_table(params)
        self.gravity = float(params.gravity)

    def torque(self, q, qd, qdd) -> np.ndarray:
        """Gamma = A qdd + B [qd qd] + C [qd^2] + g, (6,) or (N, 6) [N m]."""
        out = np.empty(6)
        if getattr(q, 'ndim', 0) == 1:  # fast path: (6,) float64 arrays, checked when compiled
            try:
                if _torque_one(self.P, q, qd, qdd, self.gravity, out) == 0:
                    return out
            except TypeError:  # not float64 C-contiguous arrays: the general path below
                pass
        (q, qd, qdd), batched = joint_arrays(q=q, qd=qd, qdd=qdd)
        if not batched:
            _torque_one(self.P, q, qd, qdd, self.gravity, out)
            return out
        out = np.empty((q.shape[0], 6))
        _torque_many(self.P, q, qd, qdd, self.gravity, out)
        return out

    def terms(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, g) at q, each with a leading batch axis if q is (N, 6)."""
        q, batched = joint_array(q, 'q')
        Q = q.reshape(-1, 6)
        n = Q.shape[0]
        A = np.empty((n, 6, 6))
        B = np.empty((n, 6, 15))
        C = np.empty((n, 6, 6))
        g = np.empty((n, 6))
        _terms_many(self.P, Q, self.gravity, A, B, C, g)
        if batched:
            return A, B, C, g
        return A[0], B[0], C[0], g[0]

    def A(self, q) -> np.ndarray:
        """Kinetic energy matrix, motor inertia included: (6, 6) or (N, 6, 6) [kg m^2]."""
        q, batched = joint_array(q, 'q')
        Q = q.reshape(-1, 6)
        z = np.zeros_like(Q)
        out = np.empty((Q.shape[0], 6, 6))
        for j in range(6):
            e = z.copy()
            e[:, j] = 1.0
            col = np.empty((Q.shape[0], 6))
            _torque_many(self.P, Q, z, e, 0.0, col)
            out[:, :, j] = col
        return out if batched else out[0]

    def B(self, q) -> np.ndarray:
        """Coriolis matrix (6, 15) or (N, 6, 15) [kg m^2]."""
        return self.terms(q)[1]

    def C(self, q) -> np.ndarray:
        """Centrifugal matrix (6, 6) or (N, 6, 6) [kg m^2]."""
        return self.terms(q)[2]

    def g(self, q) -> np.ndarray:
        """Gravity torques (6,) or (N, 6) [N m] (the torque that holds the arm still)."""
        q, batched = joint_array(q, 'q')
        z = np.zeros_like(q)
        return self.torque(q, z, z)
