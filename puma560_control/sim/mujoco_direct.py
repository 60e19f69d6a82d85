"""
``mj_step`` called in MuJoCo's own library without releasing Python's GIL.

Why: the ``mujoco`` bindings release the GIL for every ``mj_step``. In a process with
another busy Python thread (a node's planner, an executor thread, a recorder) the step's
return then waits for the GIL until that thread's switch interval ends: 5 ms by default,
five periods of a 1 kHz loop. Measured here with one spinning thread: the bindings' step
took 5.2 ms at the median, this one 16 us; without the thread, 22.6 against 15.3 us (the
release and re-acquisition cost the rest). The explicit plant's compiled RK4 holds the GIL
too, so the two plants now behave alike under threads.

How: ``ctypes.PyDLL`` (a foreign call that keeps the GIL) on the ``libmujoco`` the
bindings loaded, with the model's and data's ``_address``. It is used only after two
checks that it is the same library instance: the file is the one in the ``mujoco``
package, and a callback set through the bindings is seen in this library's
``mjcb_passive``. Otherwise :func:`direct_step` returns None with the reason in
:data:`UNAVAILABLE`, and the caller uses ``mujoco.mj_step``.

Pure Python, ctypes and MuJoCo; no ROS.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco

__all__ = ['direct_step', 'addresses', 'UNAVAILABLE']

UNAVAILABLE = ''  # why the direct call is not available ('' while it is, or untried)
_lib = None
_tried = False


def _library():
    """MuJoCo's C library as a PyDLL, checked to be the bindings' instance; or None."""
    global _lib, _tried, UNAVAILABLE
    if _tried:
        return _lib
    _tried = True
    try:
        found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__),
                                              'libmujoco.so*')))  # fmt: skip
        if not found:
            raise OSError('no libmujoco.so* beside the mujoco package')
        lib = ctypes.PyDLL(found[0])
        lib.mj_step.argtypes, lib.mj_step.restype = [ctypes.c_void_p, ctypes.c_void_p], None
        # The same instance as the bindings': a callback set through them is seen here.
        probe = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda m, d: None)
        previous = mujoco.get_mjcb_passive()
        mujoco.set_mjcb_passive(probe)
        try:
            seen = ctypes.c_void_p.in_dll(lib, 'mjcb_passive').value
        finally:
            mujoco.set_mjcb_passive(previous)
        if seen != ctypes.cast(probe, ctypes.c_void_p).value:
            raise OSError(f'{found[0]} is not the instance the mujoco bindings use')
        _lib = lib
    except (OSError, AttributeError, ValueError) as exc:
        UNAVAILABLE = f'direct mj_step unavailable: {exc}'
    return _lib


def direct_step(model: mujoco.MjModel, data: mujoco.MjData):
    """A function of no arguments doing ``mj_step(model, data)`` with the GIL held, or None
    (reason in :data:`UNAVAILABLE`). The caller keeps model and data alive while using it."""
    lib = _library()
    if lib is None:
        return None
    step, m, d = lib.mj_step, model._address, data._address
    return lambda: step(m, d)


def addresses() -> tuple[int, int] | None:
    """(the address of ``mj_step``, the address of the ``mjcb_passive`` pointer) in the
    bindings' own libmujoco, for compiled code that steps MuJoCo itself
    (:func:`puma560_control.sim.plant_kernels.mujoco_period`); None (reason in
    :data:`UNAVAILABLE`) where :func:`direct_step` is unavailable."""
    lib = _library()
    if lib is None:
        return None
    step = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
    return step, ctypes.addressof(ctypes.c_void_p.in_dll(lib, 'mjcb_passive'))
