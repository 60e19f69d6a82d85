"""
Operation counts measured on the code that runs (Tables 1 and 3).

The kernels are run once in plain Python on :class:`Traced` numbers. Every ``+``, ``-`` and
``*`` between a traced value and anything else records a node; the count is the number of
distinct operation nodes that the requested outputs depend on. So work shared between
outputs (a trig product used by A and by B) counts once, and work whose result is not used
(a term multiplied into an output that is not asked for) does not count, as a compiler would
have it. Operations between two plain constants of the code (e.g. ``0.5 * 2``) are folded
and not counted. Inside ``with constant_folding():`` so are operations with an exact 0 or
+-1 of the code (``x * 0``, ``x * 1``, ``x + 0``), as a program specialised to its constants
would have them; this matters for the RNE, whose generic recursion multiplies by the zero
velocity of the base, the 0/+-1 cosines and sines of Table A1's right angles and the zero
centre-of-gravity coordinates, which the compiled code (IEEE semantics) really computes.
Sines and cosines are not counted, as in the paper (section 1). Subtraction and negation
count as additions, as the paper's "additions".
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

__all__ = ['Traced', 'constant_folding', 'count_ops', 'leaves']


class Traced:
    """A number that remembers how it was computed."""

    __slots__ = ('value', 'op', 'args')

    def __init__(self, value, op=None, args=()):
        self.value = value
        self.op = op  # None for a leaf, 'mul' or 'add'
        self.args = args

    # arithmetic -----------------------------------------------------------------------
    @staticmethod
    def _v(x):
        return x.value if isinstance(x, Traced) else x

    def _bin(self, other, op, value):
        if not isinstance(other, (Traced, int, float, np.floating, np.integer)):
            return NotImplemented
        return Traced(value, op, (self, other))

    # Constant folding with plain numbers: x + 0, x - 0, x * 1 are x; x * 0 is 0; x * -1
    # and 0 - x are a negation. (Negation counts as an addition: a sign change that a
    # specialised program would fold into the next addition is still counted once.)
    def __add__(self, o):
        if _is_const(o, 0.0):
            return self
        return self._bin(o, 'add', self.value + self._v(o))

    __radd__ = __add__

    def __sub__(self, o):
        if _is_const(o, 0.0):
            return self
        return self._bin(o, 'add', self.value - self._v(o))

    def __rsub__(self, o):
        if _is_const(o, 0.0):
            return -self
        return self._bin(o, 'add', self._v(o) - self.value)

    def __mul__(self, o):
        if _is_const(o, 1.0):
            return self
        if _is_const(o, 0.0):
            return 0.0
        if _is_const(o, -1.0):
            return -self
        return self._bin(o, 'mul', self.value * self._v(o))

    __rmul__ = __mul__

    def __neg__(self):
        return Traced(-self.value, 'add', (self,))

    def __pos__(self):
        return self

    # the trigonometric functions np.sin / np.cos call on object arrays and scalars --------
    def sin(self):
        return Traced(np.sin(self.value), 'trig', (self,))

    def cos(self):
        return Traced(np.cos(self.value), 'trig', (self,))

    def __float__(self):
        return float(self.value)

    def __repr__(self):
        return f'Traced({self.value!r}, {self.op})'


_FOLD = [False]


@contextmanager
def constant_folding(enabled: bool = True):
    """Within the block, Traced folds operations with an exact 0 or 1 of the code."""
    old = _FOLD[0]
    _FOLD[0] = enabled
    try:
        yield
    finally:
        _FOLD[0] = old


def _is_const(x, c: float) -> bool:
    return _FOLD[0] and not isinstance(x, Traced) and x == c


def leaves(values) -> list[Traced]:
    """Wrap each value as a traced input."""
    return [Traced(float(v)) for v in values]


def count_ops(outputs) -> dict[str, int]:
    """
    Distinct multiplications and additions the given outputs depend on.

    outputs: a Traced, a number, or a (nested) tuple/list of them. Returns
    ``{'mul': ..., 'add': ..., 'total': ...}``.
    """
    seen: set[int] = set()
    counts = {'mul': 0, 'add': 0}
    stack = []

    def push(x):
        if isinstance(x, Traced):
            stack.append(x)
        elif isinstance(x, (tuple, list)):
            for y in x:
                push(y)

    push(outputs)
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if node.op in counts:
            counts[node.op] += 1
        for a in node.args:
            if isinstance(a, Traced) and id(a) not in seen:
                stack.append(a)
    counts['total'] = counts['mul'] + counts['add']
    return counts
