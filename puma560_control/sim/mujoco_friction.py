"""
The friction law of :mod:`puma560_dynamics.friction` as a native MuJoCo passive-force
callback: ``tau_c tanh(qd / v_s) + b qd`` subtracted from ``qfrc_passive`` at every stage
of every ``mj_step``, compiled by numba to a C function that MuJoCo calls directly (no
Python in the step).

Why native: a Python ``mjcb_passive`` runs four times per RK4 step and cost about three
``mj_step`` of the arm (measured in bench/bench_engines.py, "MuJoCo plant step"); the
compiled one costs a few hundred nanoseconds.

How it reaches its data: MuJoCo calls ``mjcb_passive(const mjModel*, mjData*)``. The two
arrays the law needs, ``qvel`` and ``qfrc_passive``, are pointer fields of ``mjData``; their
places in the struct are found once per process (:func:`field_offsets`) by looking, in a
probe ``MjData``, for the word that holds each array's address, and accepted only if each
address occurs exactly once and at the same place in a second probe of another size. The
coefficients (v_s, tau_c, b) and the address of the one ``mjData`` they belong to are in a
process-wide buffer (the callback is global in MuJoCo, so its data is global too) that
:func:`install` fills before a plant's step and :func:`release` empties after it. The
callback acts on that ``mjData`` only, and only between the two, so it may stay set in
MuJoCo (setting a callback from Python costs ~2 us through ctypes): any other ``mj_forward``
or ``mj_step`` in the process is untouched.
If the offsets cannot be found (a MuJoCo whose struct hides them), :func:`native_passive`
returns None with the reason in :data:`UNAVAILABLE` and the plant keeps its Python
callback.

Pure Python, numba and MuJoCo; no ROS.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np

__all__ = ['NV', 'field_offsets', 'native_passive', 'callback_address', 'coefficients',
           'install', 'release', 'UNAVAILABLE']

NV = 6  # the arm's joints (a payload body adds no degree of freedom)

# v_s, tau_c (6), b (6): the stepping plant's coefficients, read by the compiled callback,
# and the address of the mjData they apply to (0: none).
_COEFFS = np.zeros(1 + 2 * NV)
_DATA = np.zeros(1, dtype=np.uint64)
_native = None  # the compiled callback, made on first use
_native_ctypes = None  # its ctypes function pointer (made once: MuJoCo keeps it)
UNAVAILABLE = ''  # why the native callback is not available ('' while it is, or untried)

_PROBE = """<mujoco><worldbody>{}</worldbody></mujoco>"""
_CHAIN = '<body><joint type="hinge"/><geom size="0.1" mass="1"/>{}</body>'


def _probe_data(n_joints: int) -> mujoco.MjData:
    body = '{}'
    for _ in range(n_joints):
        body = body.format(_CHAIN)
    return mujoco.MjData(mujoco.MjModel.from_xml_string(_PROBE.format(body.format(''))))


def _word_index(data: mujoco.MjData, address: int, limit_words: int = 1 << 18) -> list[int]:
    """Indices of the 8-byte words of the mjData struct at data._address holding address.
    The struct's fixed part (statistics arrays included) precedes its pointer fields; the
    scan stops at the first hit's block so it never reads far past the struct."""
    base, block, hits = data._address, 4096, []
    for start in range(0, limit_words, block):
        words = np.ctypeslib.as_array((ctypes.c_uint64 * block).from_address(base + 8 * start))
        hits += [start + int(i) for i in np.nonzero(words == address)[0]]
        if hits:
            return hits
    return hits


def field_offsets() -> tuple[int, int]:
    """Word offsets of ``qvel`` and ``qfrc_passive`` in MuJoCo's mjData struct; ValueError
    if either is not found exactly once, at the same place in two probes of different
    sizes."""
    found = []
    for n in (2, 5):
        d = _probe_data(n)
        row = []
        for name in ('qvel', 'qfrc_passive'):
            hits = _word_index(d, getattr(d, name).ctypes.data)
            if len(hits) != 1:
                raise ValueError(f'mjData.{name}: its address is at {len(hits)} places in the '
                                 f'struct, not one')  # fmt: skip
            row.append(hits[0])
        found.append(tuple(row))
    if found[0] != found[1]:
        raise ValueError(f'mjData field offsets differ between probes: {found}')
    return found[0]


def _compile(off_qvel: int, off_frc: int, coeffs_address: int, data_address: int):
    from numba import carray, cfunc, types
    from numba.extending import intrinsic

    def pointer_from_address(item):
        @intrinsic
        def cast(typingctx, address):
            sig = types.CPointer(item)(types.uint64)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

            return sig, codegen

        return cast

    as_float_pointer = pointer_from_address(types.float64)
    as_uint_pointer = pointer_from_address(types.uint64)

    @intrinsic
    def as_address(typingctx, pointer):
        sig = types.uint64(types.voidptr)

        def codegen(context, builder, signature, args):
            return builder.ptrtoint(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    n_words = max(off_qvel, off_frc) + 1

    @cfunc(types.void(types.voidptr, types.voidptr), nopython=True)
    def passive(m, d):  # pragma: no cover (runs inside MuJoCo)
        registered = carray(as_uint_pointer(np.uint64(data_address)), (1,))
        if as_address(d) != registered[0]:
            return
        words = carray(d, (n_words,), np.uint64)
        qvel = carray(as_float_pointer(words[off_qvel]), (NV,))
        frc = carray(as_float_pointer(words[off_frc]), (NV,))
        c = carray(as_float_pointer(np.uint64(coeffs_address)), (1 + 2 * NV,))
        v_s = c[0]
        for i in range(NV):
            qd = qvel[i]
            frc[i] -= c[1 + i] * np.tanh(qd / v_s) + c[1 + NV + i] * qd

    return passive


def native_passive():
    """The compiled callback (a ctypes function pointer MuJoCo accepts), or None with the
    reason in :data:`UNAVAILABLE`."""
    global _native, _native_ctypes, UNAVAILABLE
    if _native is None and not UNAVAILABLE:
        try:
            off_qvel, off_frc = field_offsets()
            _native = _compile(off_qvel, off_frc, _COEFFS.ctypes.data, _DATA.ctypes.data)
            _native_ctypes = _native.ctypes
        except Exception as exc:  # any failure keeps the Python callback
            UNAVAILABLE = f'native friction callback unavailable: {exc}'
    return _native_ctypes


def callback_address() -> int | None:
    """The native callback's address (what MuJoCo's ``mjcb_passive`` holds while it is set),
    or None with the reason in :data:`UNAVAILABLE`."""
    cb = native_passive()
    return None if cb is None else ctypes.cast(cb, ctypes.c_void_p).value


def coefficients() -> tuple[np.ndarray, np.ndarray]:
    """The process-wide buffers the callback reads: (v_s, tau_c, b) and the address of the
    mjData they apply to (0: none); what :func:`install` and :func:`release` write, for
    compiled code that does the same (:func:`puma560_control.sim.plant_kernels.mujoco_period`)."""
    return _COEFFS, _DATA


def install(data_address: int, coulomb, viscous, velocity_scale: float) -> bool:
    """Make the callback add this friction to the mjData at data_address (its ``_address``)
    until :func:`release`, and set it as MuJoCo's ``mjcb_passive`` if it is not already;
    False (nothing changed) when the native callback is unavailable. Call :func:`release`
    after the step (in a ``finally``), so that no other mjData, even one allocated later at
    the same address, ever gets this friction."""
    cb = native_passive()
    if cb is None:
        return False
    _COEFFS[0] = velocity_scale
    _COEFFS[1:1 + NV] = coulomb
    _COEFFS[1 + NV:] = viscous
    _DATA[0] = data_address
    if mujoco.get_mjcb_passive() is not cb:
        mujoco.set_mjcb_passive(cb)
    return True


def release() -> None:
    """No mjData gets the native friction until the next :func:`install` (the callback, if
    still set, then does nothing)."""
    _DATA[0] = 0
