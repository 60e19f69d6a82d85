"""
Tables A4-A7 of Armstrong, Khatib & Burdick (1986), corrected: the explicit model.

This is the transcription of :mod:`._tables_printed` (the faithful record of the printed
appendix) with the corrections of docs/ERRATA.md applied, each marked ``# ERRATUM E<n>``.
With the constants of Table A2 (corrected, :func:`puma560_dynamics.constants.table_a2`) the
full expressions reproduce the RNE of the measured parameters to rounding (< 1e-13).

- ``*_full``: the full expressions ("a11 = ...").
- ``*_abbrev``: the abbreviated expressions ("≈ ..."), written in terms of the constants of
  Table A3 instead of the printed numbers; each term carries the printed number as a trailing
  comment. "≈ 0" is ``0.0``. An element whose abbreviated form is given only as a reference
  (``c13 = 0.5 * b123``, ``b134 = b124``, ``c35 ≈ c34``) uses the abbreviated referenced element.

Layout of the returned flat tuples:

- ``A``: a11 a12 a13 a14 a15 a16 a22 a23 a24 a25 a26 a33 a34 a35 a36 a44 a45 a46 a55 a56 a66.
- ``B``: b_ijk for i = 1..6, (j, k) in (12 13 14 15 16 23 24 25 26 34 35 36 45 46 56).
- ``C``: c11 c12 ... c66, row-major (``C_full(k, t, b)`` takes the B tuple for its references).
- ``g``: g1..g6 of Table A7 (named ``grav1..grav6`` here: ``g1..g5`` are constants).

Only ``+``, ``-`` (also unary) and ``*`` are used, so the kernels run under numba, on floats, on
numpy arrays and on operation-counting number classes.
"""

from ._jit import kernel


@kernel
def A_full(k, t):
    """Table A4, full expressions, as printed."""
    Im1 = k.Im1
    Im2 = k.Im2
    Im3 = k.Im3
    Im4 = k.Im4
    Im5 = k.Im5
    Im6 = k.Im6
    I1 = k.I1
    I2 = k.I2
    I3 = k.I3
    I4 = k.I4
    I5 = k.I5
    I6 = k.I6
    I7 = k.I7
    I8 = k.I8
    I9 = k.I9
    I10 = k.I10
    I11 = k.I11
    I12 = k.I12
    I13 = k.I13
    I14 = k.I14
    I15 = k.I15
    I16 = k.I16
    I17 = k.I17
    I18 = k.I18
    I19 = k.I19
    I20 = k.I20
    I21 = k.I21
    I22 = k.I22
    I23 = k.I23
    S2 = t.S2
    C2 = t.C2
    S3 = t.S3
    C3 = t.C3
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23
    CC2 = t.CC2
    SC2 = t.SC2
    SS23 = t.SS23
    CC23 = t.CC23
    SC23 = t.SC23
    SS4 = t.SS4
    CC4 = t.CC4
    SC4 = t.SC4
    SS5 = t.SS5
    CC5 = t.CC5
    SC5 = t.SC5

    # Table A4
    a11 = (
        Im1 + I1 + I3 * CC2 + I7 * SS23 + I10 * SC23 + I11 * SC2
        + I20 * (SS5 * (SS23 * (1 + CC4) - 1) - 2 * SC23 * C4 * SC5) + I21 * SS23 * CC4
        + 2 * (I5 * C2 * S23 + I12 * C2 * C23 + I15 * (SS23 * C5 + SC23 * C4 * S5) + I16 * C2 * (S23 * C5 + C23 * C4 * S5)
               + I18 * S4 * S5 + I22 * (SC23 * C5 + CC23 * C4 * S5))
    )
    a12 = (
        I4 * S2 + I8 * C23 + I9 * C2 + I13 * S23 - I15 * C23 * S4 * S5 + I16 * S2 * S4 * S5 + I18 * (S23 * C4 * S5 - C23 * C5)  # ERRATUM E1
        + I19 * S23 * SC4 + I20 * S4 * (S23 * C4 * CC5 + C23 * SC5) + I22 * S23 * S4 * S5
    )
    a13 = (
        I8 * C23 + I13 * S23 - I15 * C23 * S4 * S5 + I19 * S23 * SC4 + I18 * (S23 * C4 * S5 - C23 * C5) + I22 * S23 * S4 * S5  # ERRATUM E1
        + I20 * S4 * (S23 * C4 * CC5 + C23 * SC5)
    )
    a14 = I14 * C23 + I15 * S23 * C4 * S5 + I16 * C2 * C4 * S5 + I18 * C23 * S4 * S5 - I20 * (S23 * C4 * SC5 + C23 * SS5) + I22 * C23 * C4 * S5
    a15 = I15 * S23 * S4 * C5 + I16 * C2 * S4 * C5 + I17 * S23 * S4 + I18 * (S23 * S5 - C23 * C4 * C5) + I22 * C23 * S4 * C5
    a16 = I23 * (C23 * C5 - S23 * C4 * S5)
    a22 = Im2 + I2 + I6 + I20 * SS4 * SS5 + I21 * SS4 + 2 * (I5 * S3 + I12 * C3 + I15 * C5 + I16 * (S3 * C5 + C3 * C4 * S5) + I22 * C4 * S5)
    a23 = I5 * S3 + I6 + I12 * C3 + I16 * (S3 * C5 + C3 * C4 * S5) + I20 * SS4 * SS5 + I21 * SS4 + 2 * (I15 * C5 + I22 * C4 * S5)
    a24 = -I15 * S4 * S5 - I16 * S3 * S4 * S5 + I20 * S4 * SC5
    a25 = I15 * C4 * C5 + I16 * (C3 * S5 + S3 * C4 * C5) + I17 * C4 + I22 * S5
    a26 = I23 * S4 * S5
    a33 = Im3 + I6 + I20 * SS4 * SS5 + I21 * SS4 + 2 * (I15 * C5 + I22 * C4 * S5)
    a34 = -I15 * S4 * S5 + I20 * S4 * SC5
    a35 = I15 * C4 * C5 + I17 * C4 + I22 * S5
    a36 = I23 * S4 * S5
    a44 = Im4 + I14 - I20 * SS5
    a45 = 0.0
    a46 = I23 * C5
    a55 = Im5 + I17
    a56 = 0.0
    a66 = Im6 + I23
    return (
        a11, a12, a13, a14, a15, a16,
        a22, a23, a24, a25, a26,
        a33, a34, a35, a36,
        a44, a45, a46,
        a55, a56,
        a66,
    )


@kernel
def A_abbrev(k, t):
    """Table A4, abbreviated expressions ("≈"), in terms of the constants."""
    Im1 = k.Im1
    Im2 = k.Im2
    Im3 = k.Im3
    Im4 = k.Im4
    Im5 = k.Im5
    Im6 = k.Im6
    I1 = k.I1
    I2 = k.I2
    I3 = k.I3
    I4 = k.I4
    I5 = k.I5
    I6 = k.I6
    I7 = k.I7
    I8 = k.I8
    I9 = k.I9
    I12 = k.I12
    I13 = k.I13
    I14 = k.I14
    I15 = k.I15
    I17 = k.I17
    I23 = k.I23
    S2 = t.S2
    C2 = t.C2
    S3 = t.S3
    C3 = t.C3
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23
    CC2 = t.CC2
    SS23 = t.SS23

    # Table A4
    a11 = (
        Im1 + I1  # 2.57
        + I3 * CC2  # 1.38
        + I7 * SS23  # 0.30
        + 2 * I5 * C2 * S23  # 7.44e-1
    )
    a12 = (
        I4 * S2  # 6.90e-1
        + I8 * C23  # -1.34e-1
        + I9 * C2  # 2.38e-2
    )
    a13 = (
        I8 * C23  # -1.34e-1
        + I13 * S23  # -3.97e-3 (printed "+ -3.97e-3"; I13 = -3.79e-3; the full a13 prints I15 * S23 = +1.25e-3)
    )
    a14 = 0.0  # ≈ 0
    a15 = 0.0  # ≈ 0
    a16 = 0.0  # ≈ 0
    a22 = (
        Im2 + I2 + I6  # 6.79
        + 2 * I5 * S3  # 7.44e-1
    )
    a23 = (
        I6  # .333
        + I5 * S3  # 3.72e-1
        + I12 * C3  # -1.10e-2
    )
    a24 = 0.0  # ≈ 0
    a25 = 0.0  # ≈ 0
    a26 = 0.0  # ≈ 0
    a33 = Im3 + I6  # 1.16
    a34 = -I15 * S4 * S5  # -1.25e-3
    a35 = I15 * C4 * C5  # 1.25e-3
    a36 = 0.0  # ≈ 0
    a44 = Im4 + I14  # 0.20
    a45 = 0.0  # printed "a45 = 0."
    a46 = 0.0  # ≈ 0
    a55 = Im5 + I17  # 0.18
    a56 = 0.0  # printed "a56 = 0."
    a66 = Im6 + I23  # 0.19
    return (
        a11, a12, a13, a14, a15, a16,
        a22, a23, a24, a25, a26,
        a33, a34, a35, a36,
        a44, a45, a46,
        a55, a56,
        a66,
    )


@kernel
def B_full(k, t):
    """Table A5, full expressions, as printed."""
    I3 = k.I3
    I5 = k.I5
    I7 = k.I7
    I8 = k.I8
    I10 = k.I10
    I11 = k.I11
    I12 = k.I12
    I13 = k.I13
    I14 = k.I14
    I15 = k.I15
    I16 = k.I16
    I17 = k.I17
    I18 = k.I18
    I19 = k.I19
    I20 = k.I20
    I21 = k.I21
    I22 = k.I22
    I23 = k.I23
    S2 = t.S2
    C2 = t.C2
    S3 = t.S3
    C3 = t.C3
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23
    S223 = t.S223
    C223 = t.C223
    SS2 = t.SS2
    SC2 = t.SC2
    SS23 = t.SS23
    CC23 = t.CC23
    SC23 = t.SC23
    SS4 = t.SS4
    CC4 = t.CC4
    SC4 = t.SC4
    SS5 = t.SS5
    CC5 = t.CC5
    SC5 = t.SC5

    # Table A5
    # b112: the printed "2 * {" is never closed; closed here at the end of the expression.
    b112 = 2 * (
        -I3 * SC2 + I5 * C223 + I7 * SC23 - I12 * S223 + I15 * (2 * SC23 * C5 + (1 - 2 * SS23) * C4 * S5)
        + I16 * (C223 * C5 - S223 * C4 * S5) + I21 * SC23 * CC4 + I20 * ((1 + CC4) * SC23 * SS5 - (1 - 2 * SS23) * C4 * SC5)
        + I22 * ((1 - 2 * SS23) * C5 - 2 * SC23 * C4 * S5)
    ) + I10 * (1 - 2 * SS23) + I11 * (1 - 2 * SS2)  # ERRATUM E2
    b113 = 2 * (
        I5 * C2 * C23 + I7 * SC23 - I12 * C2 * S23 + I15 * (2 * SC23 * C5 + (1 - 2 * SS23) * C4 * S5)
        + I16 * C2 * (C23 * C5 - S23 * C4 * S5) + I21 * SC23 * CC4 + I20 * ((1 + CC4) * SC23 * SS5 - (1 - 2 * SS23) * C4 * SC5)
        + I22 * ((1 - 2 * SS23) * C5 - 2 * SC23 * C4 * S5)
    ) + I10 * (1 - 2 * SS23)  # ERRATUM E2
    b114 = 2 * (
        -I15 * SC23 * S4 * S5 - I16 * C2 * C23 * S4 * S5 + I18 * C4 * S5 - I20 * (SS23 * SS5 * SC4 - SC23 * S4 * SC5)  # ERRATUM E3
        - I22 * CC23 * S4 * S5 - I21 * SS23 * SC4
    )
    b115 = 2 * (
        I20 * (SC5 * (CC4 * (1 - CC23) - CC23) - SC23 * C4 * (1 - 2 * SS5)) - I15 * (SS23 * S5 - SC23 * C4 * C5)
        - I16 * C2 * (S23 * S5 - C23 * C4 * C5) + I18 * S4 * C5 + I22 * (CC23 * C4 * C5 - SC23 * S5)
    )
    b116 = 0.0
    b123 = 2 * (
        -I8 * S23 + I13 * C23 + I15 * S23 * S4 * S5 + I18 * (C23 * C4 * S5 + S23 * C5) + I19 * C23 * SC4
        + I20 * S4 * (C23 * C4 * CC5 - S23 * SC5) + I22 * C23 * S4 * S5
    )
    b124 = -I18 * 2 * S23 * S4 * S5 + I19 * S23 * (1 - (2 * SS4)) + I20 * S23 * (1 - 2 * SS4 * CC5) - I14 * S23
    b125 = I17 * C23 * S4 + I18 * 2 * (S23 * C4 * C5 + C23 * S5) + I20 * S4 * (C23 * (1 - 2 * SS5) - S23 * C4 * 2 * SC5)
    b126 = -I23 * (S23 * C5 + C23 * C4 * S5)
    b134 = b124
    b135 = b125
    b136 = b126
    b145 = (
        2 * (I15 * S23 * C4 * C5 + I16 * C2 * C4 * C5 + I18 * C23 * S4 * C5 + I22 * C23 * C4 * C5) + I17 * S23 * C4
        - I20 * (S23 * C4 * (1 - 2 * SS5) + 2 * C23 * SC5)
    )
    b146 = I23 * S23 * S4 * S5
    b156 = -I23 * (C23 * S5 + S23 * C4 * C5)
    b212 = 0.0
    b213 = 0.0
    b214 = (
        I14 * S23 + I19 * S23 * (1 - (2 * SS4))
        + 2 * (-I15 * C23 * C4 * S5 + I16 * S2 * C4 * S5 + I20 * (S23 * (CC5 * CC4 - 0.5) + C23 * C4 * SC5) + I22 * S23 * C4 * S5)
    )
    b215 = (
        2 * (-I15 * C23 * S4 * C5 + I22 * S23 * S4 * C5 + I16 * S2 * S4 * C5) - I17 * C23 * S4
        + I20 * (C23 * S4 * (1 - 2 * SS5) - 2 * S23 * SC4 * SC5)
    )
    b216 = -b126
    b223 = 2 * (-I12 * S3 + I5 * C3 + I16 * (C3 * C5 - S3 * C4 * S5))
    b224 = 2 * (-I16 * C3 * S4 * S5 + I20 * SC4 * SS5 + I21 * SC4 - I22 * S4 * S5)
    b225 = 2 * (-I15 * S5 + I16 * (C3 * C4 * C5 - S3 * S5) + I20 * SS4 * SC5 + I22 * C4 * C5)
    b226 = 0.0
    b234 = b224
    b235 = b225
    b236 = 0.0
    b245 = 2 * (-I15 * S4 * C5 - I16 * S3 * S4 * C5) - I17 * S4 + I20 * S4 * (1 - 2 * SS5)
    b246 = I23 * C4 * S5
    b256 = I23 * S4 * C5
    b312 = 0.0
    b313 = 0.0
    b314 = (
        2 * (-I15 * C23 * C4 * S5 + I22 * S23 * C4 * S5 + I20 * (S23 * (CC5 * CC4 - 0.5) + C23 * C4 * SC5))  # ERRATUM E4
        + I14 * S23 + I19 * S23 * (1 - (2 * SS4))
    )
    b315 = (
        2 * (-I15 * C23 * S4 * C5 + I22 * S23 * S4 * C5)
        - I17 * C23 * S4
        + I20 * S4 * (C23 * (1 - 2 * SS5) - 2 * S23 * C4 * SC5)
    )
    b316 = -b136
    b323 = 0.0
    b324 = 2 * (I20 * SC4 * SS5 + I21 * SC4 - I22 * S4 * S5)
    b325 = 2 * (-I15 * S5 + I20 * SS4 * SC5 + I22 * C4 * C5)
    b326 = 0.0
    b334 = b324
    b335 = b325
    b336 = 0.0
    b345 = -I15 * 2 * S4 * C5 - I17 * S4 + I20 * S4 * (1 - 2 * SS5)
    b346 = b246
    b356 = b256
    b412 = -b214
    b413 = -b314
    b414 = 0.0
    b415 = -I20 * (S23 * C4 * (1 - 2 * SS5) + 2 * C23 * SC5) - I17 * S23 * C4
    b416 = -b146
    b423 = -b324
    b424 = 0.0
    b425 = I17 * S4 + I20 * S4 * (1 - 2 * SS5)
    b426 = -b246
    b434 = 0.0
    b435 = b425
    b436 = -b346
    b445 = -I20 * 2 * SC5
    b446 = 0.0
    b456 = -I23 * S5
    b512 = -b215
    b513 = -b315
    b514 = -b415
    b515 = 0.0
    b516 = -b156
    b523 = -b325
    b524 = -b425
    b525 = 0.0
    b526 = -b256
    b534 = b524
    b535 = 0.0
    b536 = -b356
    b545 = 0.0
    b546 = -b456
    b556 = 0.0
    b612 = b126
    b613 = b136
    b614 = b146
    b615 = b156
    b616 = 0.0
    b623 = 0.0
    b624 = b246
    b625 = b256
    b626 = 0.0
    b634 = b624
    b635 = b625
    b636 = 0.0
    b645 = b456
    b646 = 0.0
    b656 = 0.0
    return (
        b112, b113, b114, b115, b116, b123, b124, b125, b126, b134, b135, b136, b145, b146, b156,
        b212, b213, b214, b215, b216, b223, b224, b225, b226, b234, b235, b236, b245, b246, b256,
        b312, b313, b314, b315, b316, b323, b324, b325, b326, b334, b335, b336, b345, b346, b356,
        b412, b413, b414, b415, b416, b423, b424, b425, b426, b434, b435, b436, b445, b446, b456,
        b512, b513, b514, b515, b516, b523, b524, b525, b526, b534, b535, b536, b545, b546, b556,
        b612, b613, b614, b615, b616, b623, b624, b625, b626, b634, b635, b636, b645, b646, b656,
    )


@kernel
def B_abbrev(k, t):
    """Table A5, abbreviated expressions ("≈"), in terms of the constants."""
    I3 = k.I3
    I5 = k.I5
    I7 = k.I7
    I8 = k.I8
    I10 = k.I10
    I12 = k.I12
    I13 = k.I13
    I14 = k.I14
    I15 = k.I15
    I16 = k.I16
    I17 = k.I17
    I18 = k.I18
    I19 = k.I19
    S2 = t.S2
    C2 = t.C2
    S3 = t.S3
    C3 = t.C3
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23
    C223 = t.C223
    SC2 = t.SC2
    SS23 = t.SS23
    SC23 = t.SC23
    SS4 = t.SS4

    # Table A5
    b112 = (
        -2 * I3 * SC2  # -2.76
        + 2 * I5 * C223  # 7.44e-1
        + 2 * I7 * SC23  # 0.60
        + I10 * (1 - 2 * SS23)  # -2.13e-2 = I10 (ERRATUM E2)
    )
    b113 = (
        2 * I5 * C2 * C23  # 7.44e-1
        + 2 * I7 * SC23  # 0.60
        - 2 * I12 * C2 * S23  # 2.20e-2
        + I10 * (1 - 2 * SS23)  # -2.13e-2 = I10 (ERRATUM E2)
    )
    b114 = (
        -2 * I15 * SC23 * S4 * S5  # -2.50e-3
        + 2 * I18 * C4 * S5  # 8.60e-4
        - 2 * I16 * C2 * C23 * S4 * S5  # -2.48e-3
    )
    b115 = (
        -2 * I15 * (SS23 * S5 - SC23 * C4 * C5)  # -2.50e-3
        - 2 * I16 * C2 * (S23 * S5 - C23 * C4 * C5)  # -2.48e-3
        + 2 * I18 * S4 * C5  # 8.60e-4
    )
    b116 = 0.0
    b123 = (
        -2 * I8 * S23  # 2.67e-1
        + 2 * I13 * C23  # -7.58e-3
    )
    b124 = 0.0  # ≈ 0
    b125 = 0.0  # ≈ 0
    b126 = 0.0  # ≈ 0
    b134 = b124
    b135 = b125
    b136 = b126
    b145 = 0.0  # ≈ 0
    b146 = 0.0  # ≈ 0
    b156 = 0.0  # ≈ 0
    b212 = 0.0
    b213 = 0.0
    b214 = (
        I14 * S23  # 1.64e-3
        - 2 * I15 * C23 * C4 * S5  # -2.50e-3
        + 2 * I16 * S2 * C4 * S5  # 2.48e-3
        + I19 * S23 * (1 - (2 * SS4))  # 0.30e-3
    )
    b215 = (
        -2 * I15 * C23 * S4 * C5  # -2.50e-3
        + 2 * I16 * S2 * S4 * C5  # 2.48e-3
        - I17 * C23 * S4  # -6.42e-4
    )
    b216 = -b126
    b223 = (
        -2 * I12 * S3  # 2.20e-2
        + 2 * I5 * C3  # 7.44e-1
    )
    b224 = -2 * I16 * C3 * S4 * S5  # -2.48e-3
    b225 = (
        -2 * I15 * S5  # -2.50e-3
        + 2 * I16 * (C3 * C4 * C5 - S3 * S5)  # 2.48e-3
    )
    b226 = 0.0
    b234 = b224
    b235 = b225
    b236 = 0.0
    b245 = 0.0  # ≈ 0
    b246 = 0.0  # ≈ 0
    b256 = 0.0  # ≈ 0
    b312 = 0.0
    b313 = 0.0
    b314 = (
        -2 * I15 * C23 * C4 * S5  # -2.50e-3
        + I14 * S23  # 1.64e-3
        + I19 * S23 * (1 - 2 * SS4)  # 0.30e-3
    )
    b315 = (
        -2 * I15 * C23 * S4 * C5  # -2.50e-3
        - I17 * C23 * S4  # -6.42e-4
    )
    b316 = -b136
    b323 = 0.0
    b324 = 0.0  # ≈ 0
    b325 = -2 * I15 * S5  # -2.50e-3
    b326 = 0.0
    b334 = b324
    b335 = b325
    b336 = 0.0
    b345 = -2 * I15 * S4 * C5  # -2.50e-3
    b346 = b246
    b356 = b256
    b412 = -b214
    b413 = -b314
    b414 = 0.0
    b415 = -I17 * S23 * C4  # -6.42e-4
    b416 = -b146
    b423 = -b324
    b424 = 0.0
    b425 = I17 * S4  # 6.42e-4
    b426 = -b246
    b434 = 0.0
    b435 = b425
    b436 = -b346
    b445 = 0.0  # ≈ 0
    b446 = 0.0
    b456 = 0.0  # ≈ 0
    b512 = -b215
    b513 = -b315
    b514 = -b415
    b515 = 0.0
    b516 = -b156
    b523 = -b325
    b524 = -b425
    b525 = 0.0
    b526 = -b256
    b534 = b524
    b535 = 0.0
    b536 = -b356
    b545 = 0.0
    b546 = -b456
    b556 = 0.0
    b612 = b126
    b613 = b136
    b614 = b146
    b615 = b156
    b616 = 0.0
    b623 = 0.0
    b624 = b246
    b625 = b256
    b626 = 0.0
    b634 = b624
    b635 = b625
    b636 = 0.0
    b645 = b456
    b646 = 0.0
    b656 = 0.0
    return (
        b112, b113, b114, b115, b116, b123, b124, b125, b126, b134, b135, b136, b145, b146, b156,
        b212, b213, b214, b215, b216, b223, b224, b225, b226, b234, b235, b236, b245, b246, b256,
        b312, b313, b314, b315, b316, b323, b324, b325, b326, b334, b335, b336, b345, b346, b356,
        b412, b413, b414, b415, b416, b423, b424, b425, b426, b434, b435, b436, b445, b446, b456,
        b512, b513, b514, b515, b516, b523, b524, b525, b526, b534, b535, b536, b545, b546, b556,
        b612, b613, b614, b615, b616, b623, b624, b625, b626, b634, b635, b636, b645, b646, b656,
    )


@kernel
def C_full(k, t, b):
    """Table A6, full expressions, as printed (references use the b's of ``B_full``)."""
    I4 = k.I4
    I8 = k.I8
    I9 = k.I9
    I13 = k.I13
    I15 = k.I15
    I16 = k.I16
    I18 = k.I18
    I19 = k.I19
    I20 = k.I20
    I22 = k.I22
    S2 = t.S2
    C2 = t.C2
    S3 = t.S3
    C3 = t.C3
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23
    SC4 = t.SC4
    CC5 = t.CC5
    SC5 = t.SC5
    (
        b112, b113, b114, b115, b116, b123, b124, b125, b126, b134, b135, b136, b145, b146, b156,
        b212, b213, b214, b215, b216, b223, b224, b225, b226, b234, b235, b236, b245, b246, b256,
        b312, b313, b314, b315, b316, b323, b324, b325, b326, b334, b335, b336, b345, b346, b356,
        b412, b413, b414, b415, b416, b423, b424, b425, b426, b434, b435, b436, b445, b446, b456,
        b512, b513, b514, b515, b516, b523, b524, b525, b526, b534, b535, b536, b545, b546, b556,
        b612, b613, b614, b615, b616, b623, b624, b625, b626, b634, b635, b636, b645, b646, b656,
    ) = b

    # Table A6
    c11 = 0.0
    c12 = (  # printed with a leading unary "+": "c12 = +I4 * C2 ..."
        I4 * C2 - I8 * S23 - I9 * S2 + I13 * C23
        + I15 * S23 * S4 * S5 + I16 * C2 * S4 * S5
        + I18 * (C23 * C4 * S5 + S23 * C5) + I19 * C23 * SC4
        + I20 * S4 * (C23 * C4 * CC5 - S23 * SC5)  # ERRATUM E5
        + I22 * C23 * S4 * S5
    )
    c13 = 0.5 * b123
    c14 = (
        -I15 * S23 * S4 * S5 - I16 * C2 * S4 * S5
        + I18 * C23 * C4 * S5 + I20 * S23 * S4 * SC5
        - I22 * C23 * S4 * S5
    )
    c15 = (
        -I15 * S23 * S4 * S5 - I16 * C2 * S4 * S5  # a ";" is printed here; ignored
        + I18 * (S23 * C5 + C23 * C4 * S5) - I22 * C23 * S4 * S5
    )
    c16 = 0.0
    c21 = -0.5 * b112
    c22 = 0.0
    c23 = 0.5 * b223
    c24 = -I15 * C4 * S5 - I16 * S3 * C4 * S5 + I20 * C4 * SC5
    c25 = (
        -I15 * C4 * S5 + I16 * (C3 * C5 - S3 * C4 * S5)
        + I22 * C5
    )
    c26 = 0.0
    c31 = -0.5 * b113
    c32 = -c23
    c33 = 0.0
    c34 = -I15 * C4 * S5 + I20 * C4 * SC5
    c35 = -I15 * C4 * S5 + I22 * C5
    c36 = 0.0
    c41 = -0.5 * b114
    c42 = -0.5 * b224
    c43 = 0.5 * b423
    c44 = 0.0
    c45 = 0.0
    c46 = 0.0
    c51 = -0.5 * b115
    c52 = -0.5 * b225
    c53 = 0.5 * b523
    c54 = -0.5 * b445
    c55 = 0.0
    c56 = 0.0
    c61 = 0.0
    c62 = 0.0
    c63 = 0.0
    c64 = 0.0
    c65 = 0.0
    c66 = 0.0
    return (
        c11, c12, c13, c14, c15, c16,
        c21, c22, c23, c24, c25, c26,
        c31, c32, c33, c34, c35, c36,
        c41, c42, c43, c44, c45, c46,
        c51, c52, c53, c54, c55, c56,
        c61, c62, c63, c64, c65, c66,
    )


@kernel
def C_abbrev(k, t, b):
    """Table A6, abbreviated expressions ("≈"), in terms of the constants (references use ``B_abbrev``)."""
    I4 = k.I4
    I8 = k.I8
    I9 = k.I9
    I15 = k.I15
    S2 = t.S2
    C2 = t.C2
    C4 = t.C4
    S5 = t.S5
    S23 = t.S23
    (
        b112, b113, b114, b115, b116, b123, b124, b125, b126, b134, b135, b136, b145, b146, b156,
        b212, b213, b214, b215, b216, b223, b224, b225, b226, b234, b235, b236, b245, b246, b256,
        b312, b313, b314, b315, b316, b323, b324, b325, b326, b334, b335, b336, b345, b346, b356,
        b412, b413, b414, b415, b416, b423, b424, b425, b426, b434, b435, b436, b445, b446, b456,
        b512, b513, b514, b515, b516, b523, b524, b525, b526, b534, b535, b536, b545, b546, b556,
        b612, b613, b614, b615, b616, b623, b624, b625, b626, b634, b635, b636, b645, b646, b656,
    ) = b

    # Table A6
    c11 = 0.0
    c12 = (
        I4 * C2  # 6.90e-1
        - I8 * S23  # 1.34e-1
        - I9 * S2  # -2.38e-2
    )
    c13 = 0.5 * b123
    c14 = 0.0  # ≈ 0
    c15 = 0.0  # ≈ 0
    c16 = 0.0
    c21 = -0.5 * b112
    c22 = 0.0
    c23 = 0.5 * b223
    c24 = 0.0  # ≈ 0
    c25 = 0.0  # ≈ 0
    c26 = 0.0
    c31 = -0.5 * b113
    c32 = -c23
    c33 = 0.0
    c34 = -I15 * C4 * S5  # -1.25e-3
    c35 = c34  # printed "≈ c34"
    c36 = 0.0
    c41 = -0.5 * b114
    c42 = -0.5 * b224
    c43 = 0.5 * b423
    c44 = 0.0
    c45 = 0.0
    c46 = 0.0
    c51 = -0.5 * b115
    c52 = -0.5 * b225
    c53 = 0.5 * b523
    c54 = -0.5 * b445
    c55 = 0.0
    c56 = 0.0
    c61 = 0.0
    c62 = 0.0
    c63 = 0.0
    c64 = 0.0
    c65 = 0.0
    c66 = 0.0
    return (
        c11, c12, c13, c14, c15, c16,
        c21, c22, c23, c24, c25, c26,
        c31, c32, c33, c34, c35, c36,
        c41, c42, c43, c44, c45, c46,
        c51, c52, c53, c54, c55, c56,
        c61, c62, c63, c64, c65, c66,
    )


@kernel
def g_full(k, t):
    """Table A7, full expressions, as printed (element gi of the table is ``gravi`` here)."""
    g1 = k.g1
    g2 = k.g2
    g3 = k.g3
    g4 = k.g4
    g5 = k.g5
    S2 = t.S2
    C2 = t.C2
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23

    # Table A7
    grav1 = 0.0
    grav2 = (
        g1 * C2 + g2 * S23 + g3 * S2 + g4 * C23  # a ";" is printed here; ignored
        + g5 * (S23 * C5 + C23 * C4 * S5)
    )
    grav3 = g2 * S23 + g4 * C23 + g5 * (S23 * C5 + C23 * C4 * S5)
    grav4 = -g5 * S23 * S4 * S5
    grav5 = g5 * (C23 * S5 + S23 * C4 * C5)
    grav6 = 0.0
    return (grav1, grav2, grav3, grav4, grav5, grav6)


@kernel
def g_abbrev(k, t):
    """Table A7, abbreviated expressions ("≈"), in terms of the constants."""
    g1 = k.g1
    g2 = k.g2
    g3 = k.g3
    g4 = k.g4
    g5 = k.g5
    S2 = t.S2
    C2 = t.C2
    S4 = t.S4
    C4 = t.C4
    S5 = t.S5
    C5 = t.C5
    S23 = t.S23
    C23 = t.C23

    # Table A7
    grav1 = 0.0
    grav2 = (
        g1 * C2  # -37.2
        + g2 * S23  # -8.4
        + g3 * S2  # 1.02
    )
    grav3 = (
        g2 * S23  # -8.4
        + g4 * C23  # 0.25
    )
    grav4 = -g5 * S23 * S4 * S5  # 2.8e-2
    grav5 = g5 * (C23 * S5 + S23 * C4 * C5)  # -2.8e-2
    grav6 = 0.0
    return (grav1, grav2, grav3, grav4, grav5, grav6)
