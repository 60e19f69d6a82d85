"""
The PUMA 560 as a Pinocchio model, built from the same :class:`Parameters` as the project's RNE.

Pinocchio is a benchmark / test reference only, not a runtime dependency of the packages, so
this builder lives under ``bench/``.

Frames follow Table A1 (modified Denavit-Hartenberg, Craig's convention): the transform from
frame i-1 to frame i is T = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i). Since Rz and Tz
commute, this is a fixed placement SE3(Rx(alpha), (a, -sin(alpha) d, cos(alpha) d)) followed by
a revolute joint about the new z axis, which is what a Pinocchio joint is (placement, then
motion). Each body carries the link's mass, centre of gravity (frame i) and the diagonal inertia
about its centre of gravity; the motor inertias Im_i go in ``model.armature`` (Pinocchio adds
them to the diagonal of the mass matrix and Im_i qdd_i to the torque, as the paper does).
Gravity is g along -Z0.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from puma560_dynamics import MEASURED, Parameters

__all__ = ['pinocchio_model']


def _rot_x(alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def pinocchio_model(params: Parameters = MEASURED) -> pin.Model:
    """A six revolute-joint ``pin.Model`` of the PUMA 560 from ``params`` (SI units)."""
    model = pin.Model()
    model.name = 'puma560'
    parent = 0  # the universe
    for i, link in enumerate(params.links):
        alpha, a, d = params.dh_alpha[i], params.dh_a[i], params.dh_d[i]
        placement = pin.SE3(_rot_x(alpha), np.array([a, -np.sin(alpha) * d, np.cos(alpha) * d]))
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f'joint{i + 1}')
        inertia = pin.Inertia(link.mass, np.array(link.com), np.diag(link.inertia))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    model.armature = np.array(params.motor_inertia, dtype=float)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -params.gravity]), np.zeros(3))
    return model
