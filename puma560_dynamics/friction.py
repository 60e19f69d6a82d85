"""
Joint friction: the one law the simulator, the servo's feedforward and identification share.

The paper's rigid-body model (eq. 1) has no friction; Table 7 gives each joint's breakaway
(Coulomb) torque. Friction here is that torque, regularised so that a fixed-step integrator
stays stable, plus a viscous term:

    tau_f(qd) = tau_c tanh(qd / v_s) + b qd        [N m]

the torque a motor must supply to overcome friction at joint rate qd (friction itself
applies -tau_f). v_s [rad/s] is the velocity scale of the regularisation: with the default
0.02 rad/s the slope tau_c / v_s stays well inside RK4's stability region at 1 ms for every
joint. The viscous coefficients b are not in the paper: :data:`VISCOUS_FRICTION` is an
assumption, documented as such wherever it is a default.
"""

from __future__ import annotations

import numpy as np

from .parameters import BREAKAWAY_TORQUE

__all__ = ['BREAKAWAY_TORQUE', 'VISCOUS_FRICTION', 'STICTION_VELOCITY', 'friction_torque']

# Not in the paper: assumed viscous coefficients [N m s/rad] (the simulator's and, by
# default, the servo's estimate) and the regularisation of the Coulomb term [rad/s].
VISCOUS_FRICTION = (2.0, 2.0, 1.0, 0.3, 0.3, 0.3)
STICTION_VELOCITY = 0.02


def friction_torque(qd, coulomb, viscous, velocity_scale: float) -> np.ndarray:
    """
    tau_c tanh(qd / v_s) + b qd [N m]: the torque that overcomes friction at joint rate qd.

    qd (6,) or (N, 6) [rad/s]; coulomb (6,) [N m] (breakaway, Table 7); viscous (6,)
    [N m s/rad]; velocity_scale v_s [rad/s] > 0. Returns qd's shape. No checks: callers
    validate their parameters once (this runs every period).
    """
    return coulomb * np.tanh(qd / velocity_scale) + viscous * qd
