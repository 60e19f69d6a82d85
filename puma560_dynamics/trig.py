"""
The trigonometric abbreviations of the appendix (text before Table A1).

``S2`` = sin(q2), ``C23`` = cos(q2 + q3), ``S223`` = sin(2 q2 + q3) (the seed text says
"S223 to mean sin(q2 + q3)": see docs/ERRATA.md), ``CC2`` = cos(q2)^2, ``SC23`` =
sin(q2 + q3) cos(q2 + q3), ``SS5`` = sin(q5)^2, ... The products (``CC2``, ``SC4``, ...)
are factorizations whose cost the paper includes in its totals, so they are computed
here once per evaluation and counted.
"""

from collections import namedtuple

import numpy as np

from ._jit import kernel

Trig = namedtuple(
    'Trig',
    'S2 C2 S3 C3 S4 C4 S5 C5 S23 C23 S223 C223 '
    'SS2 CC2 SC2 SS23 CC23 SC23 SS4 CC4 SC4 SS5 CC5 SC5',
)


@kernel
def trig(q2, q3, q4, q5):
    """Trig abbreviations from joint angles q2..q5 [rad] (floats, or equal-shape arrays)."""
    S2 = np.sin(q2)
    C2 = np.cos(q2)
    S3 = np.sin(q3)
    C3 = np.cos(q3)
    S4 = np.sin(q4)
    C4 = np.cos(q4)
    S5 = np.sin(q5)
    C5 = np.cos(q5)
    q23 = q2 + q3
    S23 = np.sin(q23)
    C23 = np.cos(q23)
    q223 = q2 + q23
    S223 = np.sin(q223)
    C223 = np.cos(q223)
    return Trig(
        S2, C2, S3, C3, S4, C4, S5, C5, S23, C23, S223, C223,
        S2 * S2, C2 * C2, S2 * C2,
        S23 * S23, C23 * C23, S23 * C23,
        S4 * S4, C4 * C4, S4 * C4,
        S5 * S5, C5 * C5, S5 * C5,
    )
