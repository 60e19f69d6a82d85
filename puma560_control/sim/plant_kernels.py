"""
The simulated arm's per-period checks, compiled: a 1 kHz period pays about a microsecond for
each small numpy call, and the plant's step made six of them (shape and finiteness of the
command, saturation, the divergence check) around a MuJoCo step of ~15 us. Each kernel
gives what its numpy form gives, to the bit (``test/test_plants.py``).

Kept in their own file for numba's cache (it checks the timestamp of the file that defines
an entry point, :mod:`puma560_control.servo.kernels`).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

import puma560_dynamics._jit  # noqa: F401  (sets the numba cache directory first)

__all__ = ['saturate_into', 'all_finite', 'mujoco_period', 'PERIOD_DONE', 'PERIOD_BAD_COMMAND',
           'PERIOD_DIVERGED', 'PERIOD_NO_CALLBACK']


@njit(cache=True)
def saturate_into(tau, limit, out) -> bool:
    """out = tau clipped to +-limit (``np.clip(tau, -limit, limit)``, Table 7's maximum
    torque); False, and out unspecified, if an entry of tau is not finite."""
    for i in range(tau.shape[0]):
        x = tau[i]
        if not np.isfinite(x):
            return False
        out[i] = min(max(x, -limit[i]), limit[i])
    return True


@njit(cache=True)
def all_finite(a, b) -> bool:
    """Every entry of a and of b is finite (the plant's divergence check)."""
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not np.isfinite(b[i]):
            return False
    return True


@intrinsic
def _call_mj_step(typingctx, function, model, data):
    """``mj_step(model, data)`` through the C function at address ``function`` (all three
    uint64 addresses), from compiled code: no Python, the GIL held as the caller holds it."""
    sig = types.void(types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _load_word(typingctx, address):
    """The 8-byte word at ``address`` (uint64), as uint64."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        word = ir.IntType(64)
        return builder.load(builder.inttoptr(args[0], word.as_pointer()))

    return sig, codegen


# mujoco_period's answers (anything but PERIOD_DONE changes nothing but what it says)
PERIOD_DONE, PERIOD_BAD_COMMAND, PERIOD_DIVERGED, PERIOD_NO_CALLBACK = 0, 1, 2, 3


@njit(cache=True)
def mujoco_period(tau_cmd, limit, applied, qfrc_applied, friction, coulomb, viscous,
                  velocity_scale, coeffs, slot, callback_slot, callback, step_function,
                  model_address, data_address, substeps, qpos, qvel) -> int:  # fmt: skip
    """
    One period of the MuJoCo plant in one compiled call: the sequence of
    :meth:`MujocoPlant.step` (the command checked and saturated into ``applied``
    (:func:`saturate_into`), held in ``qfrc_applied``; with ``friction``, the native
    friction callback's coefficients (``coeffs``: v_s, tau_c, b) and its data (``slot``)
    set for the steps and cleared after; ``substeps`` calls of ``mj_step``; the divergence
    check (:func:`all_finite`)), with the same numbers in the same order, so the same state
    to the bit. Returns PERIOD_DONE; PERIOD_BAD_COMMAND (nothing changed) if the command is
    not finite; PERIOD_NO_CALLBACK (nothing changed) if friction is asked for and MuJoCo's
    ``mjcb_passive`` (the word at ``callback_slot``) is not ``callback``; PERIOD_DIVERGED
    after the steps if the state is not finite.
    """
    if not saturate_into(tau_cmd, limit, applied):
        return PERIOD_BAD_COMMAND
    if friction and _load_word(callback_slot) != callback:
        return PERIOD_NO_CALLBACK
    for i in range(applied.shape[0]):
        qfrc_applied[i] = applied[i]
    if friction:
        n = coulomb.shape[0]
        coeffs[0] = velocity_scale
        for i in range(n):
            coeffs[1 + i] = coulomb[i]
            coeffs[1 + n + i] = viscous[i]
        slot[0] = data_address
    for _ in range(substeps):
        _call_mj_step(step_function, model_address, data_address)
    slot[0] = 0
    if not all_finite(qpos, qvel):
        return PERIOD_DIVERGED
    return PERIOD_DONE
