"""
Forward dynamics and a fixed-step integrator for simulation.

    qdd = A(q)^-1 (Gamma - B(q) [qd qd] - C(q) [qd^2] - g(q))        (eq. 1 solved for qdd)

Works with any model offering ``A(q)`` and ``torque(q, qd, qdd)`` (:class:`ExplicitModel`,
:class:`RNE`): the bias B [qd qd] + C [qd^2] + g is ``torque(q, qd, 0)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._inputs import joint_arrays

__all__ = ['forward_dynamics', 'rk4_step', 'simulate']


def forward_dynamics(model, q, qd, tau) -> np.ndarray:
    """Joint accelerations [rad/s^2], (6,) or (N, 6), from q [rad], qd [rad/s], tau [N m]."""
    (q, qd, tau), batched = joint_arrays(q=q, qd=qd, tau=tau)
    bias = model.torque(q, qd, np.zeros_like(q))
    A = model.A(q)
    rhs = tau - bias
    if batched:
        return np.linalg.solve(A, rhs[..., None])[..., 0]
    return np.linalg.solve(A, rhs)


def rk4_step(accel: Callable[[np.ndarray, np.ndarray], np.ndarray], q: np.ndarray,
             qd: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """
    One classical Runge-Kutta step of the second-order system qdd = accel(q, qd).

    q [rad], qd [rad/s] (6,) or (N, 6); dt [s] > 0. Returns (q, qd) after dt. Local error
    O(dt^5): at dt = 1 ms the PUMA's free-motion energy drifts far below 1e-6 J/s.
    """
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f'dt must be finite and > 0, got {dt}')
    k1v = accel(q, qd)
    k1q = qd
    k2q = qd + 0.5 * dt * k1v
    k2v = accel(q + 0.5 * dt * k1q, k2q)
    k3q = qd + 0.5 * dt * k2v
    k3v = accel(q + 0.5 * dt * k2q, k3q)
    k4q = qd + dt * k3v
    k4v = accel(q + dt * k3q, k4q)
    q_next = q + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
    qd_next = qd + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return q_next, qd_next


def simulate(model, q0, qd0, torque_fn: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
             dt: float, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """
    Integrate ``steps`` RK4 steps of size dt [s] from (q0, qd0), the torque [N m] given by
    ``torque_fn(t, q, qd)`` and held over each step's substages at its start value.
    Returns times (steps + 1,), q (steps + 1, 6), qd (steps + 1, 6).
    """
    (q, qd), batched = joint_arrays(q0=q0, qd0=qd0)
    if batched:
        raise ValueError('simulate takes one initial state of shape (6,)')
    if int(steps) != steps or steps < 0:
        raise ValueError(f'steps must be a non-negative integer, got {steps}')
    steps = int(steps)
    ts = np.arange(steps + 1) * dt
    Q = np.empty((steps + 1, 6))
    QD = np.empty((steps + 1, 6))
    Q[0], QD[0] = q, qd
    for n in range(steps):
        tau = np.asarray(torque_fn(ts[n], q, qd), dtype=float)

        def accel(qq, vv, tau=tau):
            return forward_dynamics(model, qq, vv, tau)

        q, qd = rk4_step(accel, q, qd, dt)
        Q[n + 1], QD[n + 1] = q, qd
    return ts, Q, QD
