"""
The servo's compiled period alone (puma560_control.servo.period.CompiledPeriod): the joint
laws, the friction feedforward and the D/A in one kernel call on constants packed once,
against an oracle written here from the formulas (eq. 1 of the paper with the servo's
acceleration; Kp' e + Kv' e' (+ g) for the baselines), and the non-finite fallbacks. No ROS.

Tolerances: the kernel's products go through BLAS, the oracle's through explicit sums: tau
agrees to 1e-12 relative to its size; the command to one D/A step (a rounding boundary can
lie between two sums that differ in the last bit), and the D/A codes exactly where tau is
further than 1e-6 of a step from a boundary.
"""

import numpy as np
import pytest

from puma560_control.servo import kernels
from puma560_control.servo.control_law import ControlLaw, gains_from_bandwidth
from puma560_control.servo.dac import DAC
from puma560_control.servo.period import CompiledPeriod
from puma560_dynamics import ExplicitModel
from puma560_dynamics.friction import STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.parameters import BREAKAWAY_TORQUE
from puma560_dynamics.tool_kinematics import ToolKinematics

MODEL = ExplicitModel('full', 'table_a3')
FRICTION = (BREAKAWAY_TORQUE, VISCOUS_FRICTION, STICTION_VELOCITY)
KIN = ToolKinematics()
PAIRS = [(j, k) for j in range(6) for k in range(j + 1, 6)]  # [qd qd] of eq. 1
A_NOM = np.diag(MODEL.A(np.zeros(6))).copy()


def law(mode):
    kp, kv = gains_from_bandwidth([25.0] * 3 + [40.0] * 3, [1.0] * 6)
    return ControlLaw(mode, kp, kv, A_NOM)


def period(mode='computed_torque', friction=FRICTION, dac=None):
    return CompiledPeriod(law(mode), dac or DAC(), friction, (np.full(6, 100.0),
                                                             np.full(6, 20.0)), KIN)  # fmt: skip


def oracle(mode, terms, q, qd, ref, friction):
    """The torque from the formulas, every sum written out."""
    A, B, C, g = terms
    lw = law(mode)
    q_ref, qd_ref, qdd_ref = ref
    e, edot = q_ref - q, qd_ref - qd
    tau = np.zeros(6)
    for i in range(6):
        if mode == 'computed_torque':
            x = [qdd_ref[j] + lw.kv[j] * edot[j] + lw.kp[j] * e[j] for j in range(6)]
            tau[i] = (sum(A[i, j] * x[j] for j in range(6))
                      + sum(B[i, p] * qd[j] * qd[k] for p, (j, k) in enumerate(PAIRS))
                      + sum(C[i, j] * qd[j] ** 2 for j in range(6)) + g[i])  # fmt: skip
        else:
            tau[i] = lw.kp_joint[i] * e[i] + lw.kv_joint[i] * edot[i]
            if mode == 'pd_gravity':
                tau[i] += g[i]
        if friction is not None:
            cf, vf, vs = friction
            tau[i] += cf[i] * np.tanh(qd_ref[i] / vs) + vf[i] * qd_ref[i]
    return tau


@pytest.mark.parametrize('mode', ['computed_torque', 'pd_gravity', 'pd'])
@pytest.mark.parametrize('friction', [FRICTION, None], ids=['friction', 'no friction'])
def test_the_compiled_period_is_the_law_and_the_dac(mode, friction):
    rng = np.random.default_rng(560)
    dac = DAC()
    p = period(mode, friction, dac)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 6)
        qd = rng.uniform(-1.0, 1.0, 6)  # qd != 0: the B and C terms are exercised
        ref = (q + rng.normal(0.0, 0.02, 6), qd + rng.normal(0.0, 0.1, 6), rng.normal(0, 1, 6))
        terms = MODEL.terms(q)
        status = p.joint(terms, q, qd, ref)
        want = oracle(mode, terms, q, qd, ref, friction)
        np.testing.assert_allclose(p.tau, want, rtol=0, atol=1e-12 * np.abs(want).max())
        out = dac.quantize(want)
        np.testing.assert_allclose(p.command, out.command, rtol=0, atol=dac.lsb.max())
        frac = np.abs(np.clip(want, -dac.max_torque, dac.max_torque) / dac.lsb)
        away = np.abs(frac - np.floor(frac) - 0.5) > 1e-6
        np.testing.assert_array_equal(p.command[away], out.command[away])
        assert status == int(out.saturated.any())


def test_saturation_is_reported():
    p = period('pd')
    q = np.zeros(6)
    big = (np.full(6, 10.0), np.zeros(6), np.zeros(6))  # 10 rad of error: far beyond max
    assert p.joint(p.no_terms, q, q, big) == 1
    np.testing.assert_allclose(np.abs(p.command), DAC().max_torque, rtol=1e-3)


def test_a_torque_that_is_not_finite_is_not_written():
    p = period()
    z = np.zeros(6)
    assert p.joint(MODEL.terms(z), z, z, (z, z, z)) >= 0
    before = p.command.copy()
    A = np.full((6, 6), 1e308)
    status = p.joint((A, np.zeros((6, 15)), np.zeros((6, 6)), z), z, z, (z, z, np.ones(6)))
    assert status == -1
    np.testing.assert_array_equal(p.command, before)


def test_the_constants_are_packed_once_in_their_rows():
    lw, dac = law('pd_gravity'), DAC(bits=10, enabled=False)
    p = CompiledPeriod(lw, dac, FRICTION, (np.ones(6), np.ones(6)), KIN)
    k = p.constants
    assert k.shape == (9, 6)
    np.testing.assert_array_equal(k[kernels.KP], lw.kp)
    np.testing.assert_array_equal(k[kernels.KV_JOINT], lw.kv_joint)
    np.testing.assert_array_equal(k[kernels.COULOMB], BREAKAWAY_TORQUE)
    np.testing.assert_array_equal(k[kernels.LSB], dac.lsb)
    np.testing.assert_array_equal(k[kernels.SCALARS], [1.0, 1.0, STICTION_VELOCITY, -512.0,
                                                      511.0, 0.0])  # fmt: skip


def test_the_joint_fallback_sends_the_local_model_then_gravity():
    logs, clock = [], [0.0]
    log = type('L', (), {'error': staticmethod(logs.append)})
    p = period()
    q, qd = np.full(6, 0.3), np.zeros(6)
    ref = (q.copy(), qd.copy(), qd.copy())
    status = p.joint_fallback(MODEL, False, False, q, qd, ref, 1.0, log, lambda: clock[0])
    assert status >= 0 and 'the local model' in logs[-1]
    np.testing.assert_allclose(p.tau, oracle('computed_torque', MODEL.terms(q), q, qd, ref,
                                             FRICTION), rtol=1e-12)  # fmt: skip
    # with local_model the terms already were the model's: the gravity torque at q
    p.joint_fallback(MODEL, True, False, q, qd, ref, 1.0, log, lambda: clock[0])
    assert len(logs) == 1  # logged at most once a second
    np.testing.assert_array_equal(p.command, DAC().quantize(MODEL.g(q)).command)
    clock[0] = 1.5
    p.joint_fallback(MODEL, True, False, q, qd, ref, 1.0, log, lambda: clock[0])
    assert len(logs) == 2 and 'the gravity torque at q' in logs[-1]
