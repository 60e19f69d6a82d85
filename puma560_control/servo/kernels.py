"""
The servo's hot path, compiled: one call per period for the control law, the friction
feedforward, saturation and the D/A. (The fast readers of the stream messages are in
:mod:`puma560_control.wire.cdr`.)

Every kernel does what the plain-numpy reference does (:mod:`control_law`, :mod:`dac`,
:func:`puma560_dynamics.friction.friction_torque`), in the same order of operations, with
the matrix products done by the same BLAS (numba's ``A @ x`` calls it, as numpy's does), so
the commands are the reference's to the bit wherever ``tanh`` agrees (numba's libm and
numpy's vectorised tanh differ in the last bit for about a third of the arguments: 1e-16
relative on the friction feedforward, far below one D/A step). ``test/test_kernels.py``
holds ``servo_command`` and ``dac_command`` to that; ``test/test_servo_core_cartesian.py``
holds ``cartesian_command`` to :class:`cartesian_law.CartesianLaw`.

All kernels live in this one file: numba's cache checks the timestamp of the file that
defines an entry point, not of the kernels it inlines, so a kernel here may inline only
code of this file and of :mod:`puma560_dynamics` (whose cache directory is keyed on a hash of
its sources, :mod:`puma560_dynamics._jit`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import puma560_dynamics._jit  # noqa: F401  (sets the numba cache directory first)
from puma560_dynamics.operational import _osc_into

__all__ = ['MODE_CODES', 'servo_constants', 'servo_command', 'cartesian_period',
           'cartesian_command', 'dac_command']

MODE_CODES = {'computed_torque': 0, 'pd_gravity': 1, 'pd': 2}

# [qd qd] of eq. 1: (qd1 qd2, qd1 qd3, ..., qd5 qd6), the order of puma560_dynamics.rne.PAIRS
_PJ = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 3, 3, 4])
_PK = np.array([1, 2, 3, 4, 5, 2, 3, 4, 5, 3, 4, 5, 4, 5, 5])


@njit(cache=True)
def dac_command(tau, max_torque, lsb, code_min, code_max, enabled, command):
    """:meth:`dac.DAC.quantize` of a finite tau (6,) into ``command``; returns whether any
    joint saturated (the request beyond +-max or its code clipped)."""
    saturated = False
    for i in range(tau.shape[0]):
        m = max_torque[i]
        x = tau[i]
        over = abs(x) > m
        c = min(max(x, -m), m)
        raw = np.rint(c / lsb[i])
        counts = min(max(raw, code_min), code_max)
        saturated = saturated or over or raw != counts
        command[i] = counts * lsb[i] if enabled else c
    return saturated


# rows of the constants of a period (:func:`servo_constants`); row SCALARS holds mode,
# friction, v_s, code_min, code_max, dac_enabled
KP, KV, KP_JOINT, KV_JOINT, COULOMB, VISCOUS, MAX_TORQUE, LSB, SCALARS = range(9)


def servo_constants(mode: int, kp, kv, kp_joint, kv_joint, friction: bool, coulomb, viscous,
                    v_s: float, max_torque, lsb, code_min: float, code_max: float,
                    dac_enabled: bool) -> np.ndarray:  # fmt: skip
    """
    The constant arguments of :func:`servo_command` and :func:`cartesian_period` packed once
    into one (9, 6) float64 array (a numba call pays for each argument it is given: 1.4 of
    the 2.3 us of the 25-argument call): rows KP, KV (computed torque's [1/s^2], [1/s]),
    KP_JOINT, KV_JOINT (the PD baselines' [N m/rad], [N m s/rad]), COULOMB [N m], VISCOUS
    [N m s/rad], MAX_TORQUE [N m], LSB [N m] (6,) each, and SCALARS: mode
    (:data:`MODE_CODES`), friction (0/1), v_s [rad/s], code_min, code_max, dac_enabled (0/1).
    """
    k = np.zeros((9, 6))
    for row, x in ((KP, kp), (KV, kv), (KP_JOINT, kp_joint), (KV_JOINT, kv_joint),
                   (COULOMB, coulomb), (VISCOUS, viscous), (MAX_TORQUE, max_torque),
                   (LSB, lsb)):  # fmt: skip
        k[row] = x
    k[SCALARS] = (mode, float(bool(friction)), v_s, code_min, code_max, float(bool(dac_enabled)))
    return k


@njit(cache=True)
def servo_command(k, A, B, C, g, q, qd, q_ref, qd_ref, qdd_ref, tau, command):
    """
    One period: the torque of the control law (mode ``k[SCALARS, 0]`` in :data:`MODE_CODES`,
    the formulas of :mod:`control_law`) plus the friction feedforward on qd_ref (if
    ``k[SCALARS, 1]``) into ``tau`` (6,) [N m], then saturation and the D/A into ``command``
    (6,) [N m]. ``k``: the constants (:func:`servo_constants`).

    Returns 0 (command written, not saturated), 1 (written, some joint saturated) or -1:
    the torque is not finite (absurd but finite inputs overflowing), ``command`` untouched.
    A, B, C, g are not read in mode 'pd' (any arrays of the right shapes will do).
    """
    mode = k[SCALARS, 0]
    if mode == 0.0:
        x = qdd_ref + k[KV] * (qd_ref - qd) + k[KP] * (q_ref - q)
        vp = qd[_PJ] * qd[_PK]
        t = A @ x + B @ vp + C @ (qd * qd) + g
    else:
        t = k[KP_JOINT] * (q_ref - q) + k[KV_JOINT] * (qd_ref - qd)
        if mode == 1.0:
            t = t + g
    if k[SCALARS, 1] != 0.0:
        t = t + (k[COULOMB] * np.tanh(qd_ref / k[SCALARS, 2]) + k[VISCOUS] * qd_ref)
    for i in range(6):
        tau[i] = t[i]
        if not np.isfinite(t[i]):
            return -1
    return _dac(k, tau, command)


@njit(cache=True)
def _dac(k, tau, command):
    """:func:`dac_command` with the constants of ``k``: 1 if saturated, else 0."""
    return 1 if dac_command(tau, k[MAX_TORQUE], k[LSB], k[SCALARS, 3], k[SCALARS, 4],
                            k[SCALARS, 5] != 0.0, command) else 0  # fmt: skip


@njit(cache=True)
def cartesian_period(k, ck, geom, tool, q, qd, pd, quatd, vd, ad, J, Lam, D, E, Jbar, B, C,
                     g, tau, err, q_ref, qd_ref, qdd_ref, command):  # fmt: skip
    """:func:`cartesian_command` with its constants packed: ``k`` (:func:`servo_constants`:
    friction and the D/A), ``ck`` (2, 6) the task-space kp [1/s^2] and kv [1/s]."""
    return _cartesian_into(geom, tool, q, qd, pd, quatd, vd, ad, ck[0], ck[1], J, Lam, D, E,
                           Jbar, B, C, g, k[SCALARS, 1] != 0.0, k[COULOMB], k[VISCOUS],
                           k[SCALARS, 2], k, tau, err, q_ref, qd_ref, qdd_ref, command)  # fmt: skip


@njit(cache=True)
def cartesian_command(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, Jbar, B, C,
                      g, friction, coulomb, viscous, v_s, max_torque, lsb, code_min, code_max,
                      dac_enabled, tau, err, q_ref, qd_ref, qdd_ref, command):  # fmt: skip
    """
    One period of a Cartesian reference under the operational-space law: the law of
    :func:`puma560_dynamics.operational.osc_torque` (FK at q included, e and edot into
    ``err`` (12,)), plus the friction feedforward on qd_ref = Jbar xd_d (if ``friction``) into
    ``tau`` (6,) [N m], then saturation and the D/A into ``command`` (6,) [N m], as
    :class:`cartesian_law.CartesianLaw` does in numpy.

    Also the joint-space image of the reference, for observation and records: ``q_ref`` =
    q + Jbar e (the configuration that removes the task error, to first order), ``qd_ref`` =
    Jbar xd_d and ``qdd_ref`` = Jbar (xdd_d - Jd qd) [rad, rad/s, rad/s^2] (6,) each.

    Returns 0, 1 (some joint saturated) or -1 (the torque is not finite; ``command``
    untouched), as :func:`servo_command`. (The servo calls :func:`cartesian_period`.)
    """
    k = np.empty((9, 6))
    k[MAX_TORQUE] = max_torque
    k[LSB] = lsb
    k[SCALARS, 3] = code_min
    k[SCALARS, 4] = code_max
    k[SCALARS, 5] = 1.0 if dac_enabled else 0.0
    return _cartesian_into(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, Jbar, B,
                           C, g, friction, coulomb, viscous, v_s, k, tau, err, q_ref, qd_ref,
                           qdd_ref, command)  # fmt: skip


@njit(cache=True)
def _cartesian_into(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, Jbar, B, C, g,
                    friction, coulomb, viscous, v_s, k, tau, err, q_ref, qd_ref, qdd_ref,
                    command):  # fmt: skip
    """The body of :func:`cartesian_command` (the D/A's constants in ``k``)."""
    _osc_into(geom, tool, q, qd, pd, quatd, vd, ad, kp, kv, J, Lam, D, E, B, C, g, tau, err)
    qq = qd * qd
    vp = qd[_PJ] * qd[_PK]
    h = ad - (D @ vp + E @ qq)  # xdd_d - Jd qd
    for i in range(6):
        a = 0.0
        b = 0.0
        c = 0.0
        for j in range(6):
            a += Jbar[i, j] * err[j]
            b += Jbar[i, j] * vd[j]
            c += Jbar[i, j] * h[j]
        q_ref[i] = q[i] + a
        qd_ref[i] = b
        qdd_ref[i] = c
    if friction:
        for i in range(6):
            tau[i] += coulomb[i] * np.tanh(qd_ref[i] / v_s) + viscous[i] * qd_ref[i]
    for i in range(6):
        if not np.isfinite(tau[i]):
            return -1
    return _dac(k, tau, command)
