"""
The task blocks of ``dynamics_terms`` as plain arrays: the configuration-only task-space
terms (:class:`puma560_dynamics.operational.TaskTerms`) at the message's q, and what they
were computed for (:class:`TaskSource`: the tool offset and the damping schedule). No ROS
here: :mod:`puma560_control.wire.terms_msg` appends these blocks, in this order, after the
joint-space ones (stamp, q, A, B, C, g) while a Cartesian target is active; without them
the message is the joint-space one alone.

    label          size  content
    J                36  geometric Jacobian of the tool frame, row-major; rows v [m/rad],
                         omega [1]
    Jbar             36  A^-1 J^T Lambda_delta, row-major (J^-1 when damping = 0) [rad/m; 1]
    Lambda           36  Lambda_delta = (J A^-1 J^T + damping N)^-1, row-major
                         [kg, kg m, kg m^2]
    D                90  6 x 15, row-major: Jd qd = D [qd qd] + E [qd^2], columns in eq. 1's
                         order
    E                36  6 x 6, row-major
    measures          3  singularity measures: wrist |sin q5|, elbow |cos(q3 + psi)|,
                         shoulder |r| [m]
    damping           1  delta^2 [-] used in Lambda_delta (0: the exact Lambda)
    tool             12  T_6t[:3, :4] row-major: the tool offset the terms are for [1; m]
    damping_onset     3  the onset of the damping schedule (wrist, elbow, shoulder [m])
    max_damping       1  delta at a singularity [-]

254 values (2032 bytes) at 250 Hz. The last three blocks are the servo's cheap trust check:
the terms are used only if they were computed for the servo's own tool offset and damping
schedule (:func:`source_mismatch`, a comparison of 16 numbers), never by re-computing J.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from puma560_control.wire.blocks import check_arrays, check_symmetric_pd

if TYPE_CHECKING:
    from puma560_dynamics.operational import TaskTerms

__all__ = ['BLOCKS', 'SIZE', 'TaskSource', 'check', 'data', 'from_data', 'source_mismatch']

BLOCKS = (('J', 36), ('Jbar', 36), ('Lambda', 36), ('D', 90), ('E', 36), ('measures', 3),
          ('damping', 1), ('tool', 12), ('damping_onset', 3), ('max_damping', 1))  # fmt: skip
SIZE = sum(n for _, n in BLOCKS)
_SHAPES = {'q': (6,), 'J': (6, 6), 'Jbar': (6, 6), 'Lambda': (6, 6), 'D': (6, 15),
           'E': (6, 6), 'measures': (3,)}  # fmt: skip
SOURCE_TOLERANCE = 1e-12  # the same parameters give the same numbers: only rounding allowed


class TaskSource(NamedTuple):
    """What task terms were computed for: tool (4, 4) T_6t [1; m], damping_onset (3,)
    (wrist, elbow, shoulder [m]), max_damping [-]."""

    tool: np.ndarray
    damping_onset: np.ndarray
    max_damping: float

    @classmethod
    def of(cls, tool, damping_onset, max_damping) -> TaskSource:
        """From a (4, 4) tool transform (None: identity), 3 onsets and delta."""
        T = np.eye(4) if tool is None else np.asarray(tool, dtype=float)
        return cls(T, np.asarray(tuple(damping_onset), dtype=float), float(max_damping))

    def values(self) -> np.ndarray:
        """The tool, damping_onset and max_damping blocks (16,)."""
        return np.concatenate([np.ravel(self.tool[:3, :4]), self.damping_onset,
                               [self.max_damping]])  # fmt: skip


_TaskTerms = None  # TaskTerms, once imported


def _task_terms_type():
    """TaskTerms, imported when first needed: the contract imports this module for BLOCKS,
    and importing puma560_dynamics (numba, the models) would add ~0.6 s to every command-line
    tool that imports the contract (send_goal, record)."""
    global _TaskTerms
    from puma560_dynamics.operational import TaskTerms

    _TaskTerms = TaskTerms
    return TaskTerms


def source_mismatch(got: np.ndarray, own: np.ndarray) -> str | None:
    """The reason task terms computed for the source values ``got`` (16,) are not for
    ``own`` (:meth:`TaskSource.values`), or None when they are."""
    if got.shape == own.shape and (got.tobytes() == own.tobytes()  # the same numbers: fast
                                   or np.abs(got - own).max() <= SOURCE_TOLERANCE):
        return None
    if np.abs(got[:12] - own[:12]).max() > SOURCE_TOLERANCE:
        return ('computed for another tool frame: dynamics_node and servo_node have '
                'different tool_offset')
    return ('computed for another damping schedule: dynamics_node and servo_node have '
            'different damping_onset or max_damping')


def check(terms: TaskTerms, stamp: float) -> None:
    """
    ValueError unless the terms are well shaped and finite, Lambda is symmetric positive
    definite, the measures and the damping are >= 0, and (when damping = 0) J Jbar = I to
    1e-6: what the servo applies before trusting a message.
    """
    if not isinstance(terms, _task_terms_type()):
        raise ValueError(f'terms must be a TaskTerms, got {type(terms).__name__}')
    try:
        stamp = float(stamp)
    except (TypeError, ValueError):
        raise ValueError(f'stamp must be a number, got {stamp!r}') from None
    if not np.isfinite(stamp):
        raise ValueError('stamp must be finite')
    check_arrays((name, np.asarray(getattr(terms, name), dtype=float), shape)
                 for name, shape in _SHAPES.items())  # fmt: skip
    d = float(terms.damping)
    if not np.isfinite(d) or d < 0.0:
        raise ValueError(f'damping must be finite and >= 0, got {d}')
    if np.any(np.asarray(terms.measures) < 0.0):
        raise ValueError(f'measures must be >= 0, got {np.asarray(terms.measures).tolist()}')
    check_symmetric_pd('Lambda', np.asarray(terms.Lambda, dtype=float))
    if d == 0.0:
        err = np.abs(np.asarray(terms.J) @ np.asarray(terms.Jbar) - np.eye(6)).max()
        if err > 1e-6:
            raise ValueError(f'J Jbar differs from I by {err:.3g} with damping 0')


def data(terms: TaskTerms, source: TaskSource) -> np.ndarray:
    """The task blocks (SIZE,) float64 of terms computed for ``source``."""
    return np.concatenate([np.ravel(terms.J), np.ravel(terms.Jbar), np.ravel(terms.Lambda),
                           np.ravel(terms.D), np.ravel(terms.E), np.ravel(terms.measures),
                           [float(terms.damping)], source.values()]).astype(np.float64)


# offsets of the blocks in the task values; tool, damping_onset, max_damping: the last 16
_J, _JBAR, _LAMBDA, _D, _E, _MEASURES, _DAMPING, _SOURCE = (
    sum(n for _, n in BLOCKS[:k]) for k in range(8))


def from_data(values: np.ndarray, q: np.ndarray) -> tuple[TaskTerms, np.ndarray]:
    """(TaskTerms at q, the source values (16,)) from the task blocks ``values`` (SIZE,)
    (a view of an array the caller owns): views, no copies."""
    terms = (_TaskTerms or _task_terms_type())(
        q=q,
        J=values[_J:_J + 36].reshape(6, 6),
        Jbar=values[_JBAR:_JBAR + 36].reshape(6, 6),
        Lambda=values[_LAMBDA:_LAMBDA + 36].reshape(6, 6),
        D=values[_D:_D + 90].reshape(6, 15),
        E=values[_E:_E + 36].reshape(6, 6),
        measures=values[_MEASURES:_MEASURES + 3],
        damping=float(values[_DAMPING]),
    )
    return terms, values[_SOURCE:]
