"""
Forward dynamics and a fixed-step integrator for simulation.

    qdd = A(q)^-1 (Gamma - B(q) [qd qd] - C(q) [qd^2] - g(q))        (eq. 1 solved for qdd)

Works with any model offering ``A(q)`` and ``torque(q, qd, qdd)`` (:class:`ExplicitModel`,
:class:`RNE`): the bias B [qd qd] + C [qd^2] + g is ``torque(q, qd, 0)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from ._inputs import joint_arrays
from ._jit import kernel
from .explicit import _elements, _torque_from_elements, constants_from_array

__all__ = ['forward_dynamics', 'rk4_step', 'simulate', 'ExplicitIntegrator']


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


# -- the simulator's step, compiled in one piece ------------------------------------------------
@kernel
def _accel(variant, k, q, qd, tau, coulomb, viscous, v_s, friction):
    """qdd of eq. 1 under motor torque tau and joint friction (:mod:`.friction`), as
    :func:`forward_dynamics` computes it: A from Table A4, the bias torque(q, qd, 0)."""
    a, b, c, gr = _elements(variant, k, q[1], q[2], q[3], q[4])
    bias = _torque_from_elements(variant, a, b, c, gr, qd, np.zeros(6))
    A = np.empty((6, 6))
    m = 0
    for i in range(6):
        for j in range(i, 6):
            A[i, j] = a[m]
            A[j, i] = a[m]
            m += 1
    rhs = np.empty(6)
    for i in range(6):
        t = tau[i]
        if friction:
            t = t + -(coulomb[i] * np.tanh(qd[i] / v_s) + viscous[i] * qd[i])
        rhs[i] = t - bias[i]
    return np.linalg.solve(A, rhs)


@njit(cache=True)
def _rk4_explicit(variant, kv, q, qd, tau, dt, substeps, coulomb, viscous, v_s, friction,
                  q_out, qd_out):  # fmt: skip
    """``substeps`` steps of :func:`rk4_step` (same arithmetic, same order) on
    :func:`_accel`, the torque held; writes q_out, qd_out."""
    k = constants_from_array(kv)
    h = dt / substeps
    q = q.copy()
    qd = qd.copy()
    for _ in range(substeps):
        k1v = _accel(variant, k, q, qd, tau, coulomb, viscous, v_s, friction)
        k1q = qd
        k2q = qd + 0.5 * h * k1v
        k2v = _accel(variant, k, q + 0.5 * h * k1q, k2q, tau, coulomb, viscous, v_s, friction)
        k3q = qd + 0.5 * h * k2v
        k3v = _accel(variant, k, q + 0.5 * h * k2q, k3q, tau, coulomb, viscous, v_s, friction)
        k4q = qd + h * k3v
        k4v = _accel(variant, k, q + h * k3q, k4q, tau, coulomb, viscous, v_s, friction)
        q = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        qd = qd + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    for i in range(6):
        q_out[i] = q[i]
        qd_out[i] = qd[i]
    return np.isfinite(q).all() and np.isfinite(qd).all()


class ExplicitIntegrator:
    """
    The simulator's step in one compiled call: ``substeps`` RK4 steps (:func:`rk4_step`) of
    the forward dynamics (:func:`forward_dynamics`) of an :class:`ExplicitModel`, with the
    joint friction of :mod:`puma560_dynamics.friction` (tau_c tanh(qd / v_s) + b qd,
    opposing motion) and the motor torque held over the step.

    Same arithmetic in the same order as the numpy path; the only difference is ``tanh``
    (numba's libm against numpy's vectorised one, which differ in the last bit in about a
    third of the arguments), so states agree to ~1e-16 rad per step, not bit for bit.
    About 4 us per step against ~90 us for the numpy path.

    coulomb (6,) [N m], viscous (6,) [N m s/rad], velocity_scale v_s [rad/s] > 0;
    friction False leaves it out.
    """

    def __init__(self, model, coulomb, viscous, velocity_scale: float, friction: bool = True):
        self.model = model
        self._kv = np.ascontiguousarray(model._kv, dtype=float)
        self._v = model._v
        self.coulomb = np.ascontiguousarray(coulomb, dtype=float)
        self.viscous = np.ascontiguousarray(viscous, dtype=float)
        for name, x in (('coulomb', self.coulomb), ('viscous', self.viscous)):
            if x.shape != (6,) or not np.isfinite(x).all():
                raise ValueError(f'{name} must be 6 finite values, got {x}')
        if not np.isfinite(velocity_scale) or velocity_scale <= 0:
            raise ValueError(f'velocity_scale must be > 0, got {velocity_scale}')
        self.velocity_scale = float(velocity_scale)
        self.friction = bool(friction)

    def step(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float,
             substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """(q, qd) after dt [s]: q (6,) [rad], qd (6,) [rad/s], tau (6,) [N m], all finite
        float64. ValueError if dt is not > 0 or the state leaves the finite numbers."""
        if not dt > 0 or not np.isfinite(dt):
            raise ValueError(f'dt must be finite and > 0, got {dt}')
        q_out, qd_out = np.empty(6), np.empty(6)
        ok = _rk4_explicit(self._v, self._kv, q, qd, tau, float(dt), int(substeps),
                           self.coulomb, self.viscous, self.velocity_scale, self.friction,
                           q_out, qd_out)  # fmt: skip
        if not ok:
            raise ValueError('the integration left the finite numbers (tau or state too large)')
        return q_out, qd_out
