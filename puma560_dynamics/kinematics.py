"""
Forward kinematics on the modified Denavit-Hartenberg parameters of Table A1, and the
energies used to check the dynamic models (kinetic 1/2 qd^T A qd, potential sum m_i g z_ci).
"""

from __future__ import annotations

import numpy as np

from ._inputs import joint_array
from .parameters import MEASURED, Parameters

__all__ = ['link_transforms', 'com_positions', 'potential_energy', 'kinetic_energy']


def link_transforms(q, params: Parameters = MEASURED) -> np.ndarray:
    """
    Pose of frame i in frame 0 (= frame 1 at q1 = 0, Z up) for i = 1..6:
    (6, 4, 4), or (N, 6, 4, 4) for q of shape (N, 6). Craig's convention:
    T_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(q_i) Tz(d_i).
    """
    q, batched = joint_array(q, 'q')
    Q = q.reshape(-1, 6)
    n = Q.shape[0]
    out = np.empty((n, 6, 4, 4))
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for i in range(6):
        al, a, d = params.dh_alpha[i], params.dh_a[i], params.dh_d[i]
        ca, sa = np.cos(al), np.sin(al)
        ct, st = np.cos(Q[:, i]), np.sin(Q[:, i])
        L = np.zeros((n, 4, 4))
        L[:, 0, 0], L[:, 0, 1], L[:, 0, 3] = ct, -st, a
        L[:, 1, 0], L[:, 1, 1], L[:, 1, 2], L[:, 1, 3] = st * ca, ct * ca, -sa, -sa * d
        L[:, 2, 0], L[:, 2, 1], L[:, 2, 2], L[:, 2, 3] = st * sa, ct * sa, ca, ca * d
        L[:, 3, 3] = 1.0
        T = T @ L
        out[:, i] = T
    return out if batched else out[0]


def com_positions(q, params: Parameters = MEASURED) -> np.ndarray:
    """Centres of gravity of links 1..6 in frame 0 [m]: (6, 3) or (N, 6, 3)."""
    T = link_transforms(q, params)
    r = params.coms()  # (6, 3) in the link frames
    return np.einsum('...ijk,ik->...ij', T[..., :3, :3], r) + T[..., :3, 3]


def potential_energy(q, params: Parameters = MEASURED) -> np.ndarray | float:
    """Gravitational potential energy [J], zero at z0 = 0: () or (N,)."""
    z = com_positions(q, params)[..., 2]
    return params.gravity * z @ params.masses()


def kinetic_energy(model, q, qd) -> np.ndarray | float:
    """1/2 qd^T A(q) qd [J] for any model with ``A(q)``: () or (N,)."""
    qd, _ = joint_array(qd, 'qd')
    A = model.A(q)
    return 0.5 * np.einsum('...i,...ij,...j->...', qd, A, qd)
