"""
The servo's compiled period (:class:`CompiledPeriod`): the control law, the friction
feedforward, saturation and the D/A in one kernel call (:func:`kernels.servo_command`,
:func:`kernels.cartesian_period`), its constant arguments packed once
(:func:`kernels.servo_constants`) and its output buffers allocated once; and the non-finite
fallbacks (a torque that is not finite is never sent: the local model's torque instead, and
if even that is not finite the gravity torque at q). No ROS.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from puma560_control.servo import kernels
from puma560_control.servo.control_law import ControlLaw
from puma560_control.servo.dac import DAC
from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import TaskTerms
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['CompiledPeriod']


class CompiledPeriod:
    """
    law: the joint law (its mode and gains); dac: the D/A; friction: (coulomb (6,) [N m],
    viscous (6,) [N m s/rad], v_s [rad/s]) or None (no feedforward); cartesian_gains: the
    task-space (kp (6,) [1/s^2], kv (6,) [1/s]); kin: the tool kinematics.

    Buffers, overwritten every period: ``tau`` (6,) [N m] the torque before saturation and
    the D/A, ``command`` (6,) [N m] the D/A's output, ``cartesian_error`` (12,) (e, edot) of
    the last operational period.
    """

    def __init__(self, law: ControlLaw, dac: DAC, friction, cartesian_gains,
                 kin: ToolKinematics):  # fmt: skip
        zeros = np.zeros(6)
        fr = friction
        coulomb, viscous, v_s = ((np.asarray(fr[0], dtype=float), np.asarray(fr[1], dtype=float),
                                  float(fr[2])) if fr is not None else (zeros, zeros, 1.0))
        self.constants = kernels.servo_constants(
            kernels.MODE_CODES[law.mode], law.kp, law.kv,
            law.kp_joint if law.kp_joint is not None else zeros,
            law.kv_joint if law.kv_joint is not None else zeros, fr is not None, coulomb,
            viscous, v_s, dac.max_torque, dac.lsb, float(dac.code_min), float(dac.code_max),
            dac.enabled)  # fmt: skip
        ckp, ckv = cartesian_gains
        self.cartesian_constants = np.array([ckp, ckv], dtype=float)
        self.kin = kin
        self.no_terms = (np.zeros((6, 6)), np.zeros((6, 15)), np.zeros((6, 6)), zeros)
        self.tau = np.empty(6)
        self.command = np.empty(6)
        self.cartesian_error = np.zeros(12)
        self._nonfinite_logged_at = -np.inf
        # compiled now, the fallbacks' D/A too: the buffers hold nothing before a period
        self.joint(self.no_terms, zeros, zeros, (zeros, zeros, zeros))
        self.gravity(zeros)

    def joint(self, terms, q, qd, ref) -> int:
        """The joint law on terms (A, B, C, g), q, qd (6,) and ref (q_d, qd_d, qdd_d) into
        ``tau`` and ``command``: 0, 1 (some joint saturated) or -1 (not finite; ``command``
        untouched)."""
        A, B, C, g = terms
        return kernels.servo_command(self.constants, A, B, C, g, q, qd, ref[0], ref[1], ref[2],
                                     self.tau, self.command)  # fmt: skip

    def cartesian(self, terms, tt: TaskTerms, q, qd, s, ref) -> int:
        """The operational-space law on B, C, g of ``terms``, the task terms ``tt`` and the
        Cartesian sample ``s`` into ``tau``, ``command``, ``cartesian_error`` and ``ref``
        (3 x (6,): the reference's joint image, written); status as :meth:`joint`."""
        _, B, C, g = terms
        kin = self.kin
        return kernels.cartesian_period(
            self.constants, self.cartesian_constants, kin.geometry, kin.tool, q, qd,
            s.position, s.orientation, s.velocity, s.acceleration, tt.J, tt.Lambda, tt.D, tt.E,
            tt.Jbar, B, C, g, self.tau, self.cartesian_error, ref[0], ref[1], ref[2],
            self.command)  # fmt: skip

    def gravity(self, g: np.ndarray) -> int:
        """The D/A of the gravity torque g (6,) [N m] into ``command``: 1 if saturated."""
        k = self.constants
        S = kernels.SCALARS
        return int(kernels.dac_command(g, k[kernels.MAX_TORQUE], k[kernels.LSB], k[S, 3],
                                       k[S, 4], k[S, 5] != 0.0, self.command))  # fmt: skip

    # -- a torque that is not finite ---------------------------------------------------
    def joint_fallback(self, model: ExplicitModel, local_model: bool, pd: bool, q, qd, ref,
                       t: float, log,
                       now: Callable[[], float] = time.monotonic) -> int:  # fmt: skip
        """After a non-finite joint period: the local model's terms (unless ``local_model``
        already gave them, or mode pd reads none), else the gravity torque at q; logged at
        most once a second (steady clock ``now``). The status of what was sent."""
        status = -1
        if not pd and not local_model:
            status = self.joint(model.terms(q), q, qd, ref)
        return self._fallback(status, model, q, t, log, now)

    def cartesian_fallback(self, model: ExplicitModel, local_model: bool,
                           local_task: Callable[[np.ndarray, np.ndarray], TaskTerms], q, qd,
                           s, ref, t: float, log,
                           now: Callable[[], float] = time.monotonic) -> int:  # fmt: skip
        """After a non-finite operational period: the local model's terms and task terms
        (``local_task(A, q)``), else the gravity torque at q with ref at q, at rest."""
        status = -1
        if not local_model:
            terms = model.terms(q)
            try:
                tt = local_task(terms[0], q)
            except ValueError:
                pass
            else:
                status = self.cartesian(terms, tt, q, qd, s, ref)
        if status < 0:
            ref[0][:] = q
            ref[1][:] = 0.0
            ref[2][:] = 0.0
        return self._fallback(status, model, q, t, log, now)

    def _fallback(self, status: int, model: ExplicitModel, q, t: float, log, now) -> int:
        if status >= 0:
            what = 'the local model'
        else:
            what = 'the gravity torque at q'
            status = self.gravity(model.g(q))
        wall = now()
        if wall - self._nonfinite_logged_at >= 1.0:
            self._nonfinite_logged_at = wall
            log.error(f'non-finite torque at t = {t:.3f} s (absurd terms or state); '
                      f'commanding {what} instead')  # fmt: skip
        return status
