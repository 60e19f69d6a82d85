"""
The significance criterion of section 3, as code.

    "This model is derived from the full PUMA model by eliminating all terms that are less
    than 1% as great as the greatest term within the same equation, or less than 0.1% as
    great as the largest constant term applicable to the same joint. All of the elements of
    the A, B and C matrices are retained: the significance test is applied on an equation by
    equation basis."

The paper applies the criterion once, by hand, with its measured constants, and prints the
result as the abbreviated ("~=") expressions of Tables A4-A7. Here the criterion is a function
of a set of constants, so it can be re-run on other parameters (e.g. with a payload) and
checked against the printed abbreviation.

Definitions, as implemented
---------------------------

*Equation.* One element of Tables A4-A7 (a11 .. a66, b112 .. b656, c11 .. c66, g1 .. g6), as
given by the corrected full kernels of :mod:`puma560_dynamics._tables` evaluated on sympy
symbols: the 34 constants ``Im1..Im6, I1..I23, g1..g5`` and the 24 trigonometric
abbreviations ``S2, C2, .., S223, .., CC2, .., SC5`` (the fields of
:class:`puma560_dynamics.trig.Trig`). The abbreviations are independent symbols: no identity
(``SS2 + CC2 = 1``, ``S23 = S2 C3 + C2 S3``, ...) is applied. The printed numbers ``0.5``,
``2`` become exact rationals. References (``b134 = b124``, ``c21 = -0.5 * b112``) are
expanded, so every element is its own equation.

*Term.* The expanded equation is collected by constant: each constant ``c`` gets a trig
factor ``f_c``, a polynomial in the abbreviations. ``f_c`` is split into its rational
content and a primitive part (integer coefficients without common factor, sign chosen so that
its lowest-degree monomial, the first in sympy's sort order among equals, is positive:
``1 - 2 * SS23``, ``S23 - 2 * S23 * SS4``).
Constants whose primitive parts are identical are merged into one term: (sum of content x
constant) x f. So in a11 ``Im1 + I1`` is one term (f = 1), ``I3 * CC2`` another,
``2 * I5 * C2 * S23`` another (coefficient ``2 * I5``), and the whole ``I20 * (SS5 * (SS23 *
(1 + CC4) - 1) - 2 * SC23 * C4 * SC5)`` another.

*Magnitude* of a term: |sum of content x constant value| x max over q of |f(q)|. The max is a
*sampled* max: f is evaluated, with the real definitions of the abbreviations (S23 =
sin(q2 + q3), S223 = sin(2 q2 + q3), CC2 = cos^2 q2, SC4 = sin q4 cos q4, ...: the
:func:`~puma560_dynamics.trig.trig` function), on ``N_SAMPLES`` = 20000 joint configurations
drawn uniformly from [-pi, pi)^4 with the fixed seed ``SAMPLE_SEED`` plus the 8^4 grid of
multiples of pi/4 for (q2, q3, q4, q5). It is a lower bound of the true max, exact whenever a
maximizer lies on the grid (S23, SC2, C2 * S23, S4 * (1 - 2 * SS5), ...).

*Constant term*: a term whose f is a pure number (f = 1). The *reference of joint i* is the
largest magnitude of a constant term in the A, B and C equations of joint i's torque: a_ij
and a_ji (A is symmetric), b_ijk, c_ij. In practice it is the constant of a_ii (Table A3
constants: 2.57, 6.79, 1.16, 0.202, 0.180, 0.193 kg m^2).

*Joint of an equation*: its first index, i.e. the row of the table in which the paper lists it
(a_ij with i <= j: joint i; b_ijk and c_ij: joint i). ``joint_rule='min'`` instead gives an
equation the smallest reference of the joints its indices name (a_ij: i, j; b_ijk: i, j, k;
c_ij: i, j), ``'max'`` the largest; they are alternatives for the comparison only.

*Criterion.* A term of an A, B or C equation of joint i is kept iff

    magnitude >= rel x (largest term magnitude of the same equation)   (rel = 0.01)
    and magnitude >= ref_rel x (reference of joint i)                  (ref_rel = 0.001).

The gravity equations have other units (N m) and no constant terms: only the first rule
applies. The thresholds are parameters; with both 0 every term is kept and the model is the
full model.

API
---

- :class:`SignificantModel` (``constants``, ``rel``, ``ref_rel``, ``joint_rule``): per element
  the kept and dropped :class:`Term` s (``.elements``), evaluation ``A(q)`` (6, 6) symmetric,
  ``B(q)`` (6, 15), ``C(q)`` (6, 6), ``g(q)`` (6,), each batched on (N, 6); ``source()`` the
  kept model as Python source (functions ``A_sig(k, t)``, ``B_sig(k, t)``, ``C_sig(k, t, b)``,
  ``g_sig(k, t)``, like the kernels of :mod:`puma560_dynamics._tables`); ``term_counts()``;
  ``op_counts()``: ``sympy.count_ops`` of the emitted right-hand sides, and the emitted code
  traced with :mod:`puma560_dynamics.opcount` (the measure of ``ExplicitModel.op_counts``).
- :func:`compare_with_printed`: per element, kept terms vs the terms of the paper's printed
  abbreviated model (the ``*_abbrev`` kernels decomposed the same way).
- :func:`compare_models`: kept terms of two models (e.g. without and with a payload).
- :func:`main`: the tables (``python -m puma560_dynamics.significance``).

The symbolic work (sympy) is cached in-process (``functools.cache``): the first model costs
~1 s, later ones a few ms.

Results (``main()``)
--------------------

With the Table A3 constants the criterion reproduces the printed abbreviation term for term
in 128 of the 153 elements (all of A, C but c21, and g); the 25 others are all in B (and
c21 = -0.5 b112): (i) b114 b115 b214 b215 b224 b225 b234 b235 b314 b315, where the paper
prints terms of 3e-4 .. 2.5e-3 kg m^2 below 0.1 % of the joint's a_ii constant (the same terms
it drops from a14, a15, a24, a25); (ii) 13 elements of rows 4 and 5 in which an I20 term of
2.02e-4 passes 0.1 % of a44 (2.016e-4) or a55 (1.80e-4); (iii) b112, c21, where I12 S223 and
I11 (1 - 2 SS2) pass 1 % of the largest term 2 I3 SC2 only because max|SC2| = 0.5 (the paper
apparently compared printed coefficients). The measured constants give the same 25 elements.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from functools import cache, cached_property, lru_cache

import numpy as np
import sympy

from . import _tables as T
from ._inputs import joint_array
from .constants import CONSTANT_NAMES, Constants, lumped_constants, table_a3_constants
from .explicit import element_names
from .opcount import count_ops, leaves
from .parameters import MEASURED
from .trig import Trig, trig

__all__ = [
    'N_SAMPLES',
    'SAMPLE_SEED',
    'Term',
    'Element',
    'SignificantModel',
    'ElementDifference',
    'symbolic_tables',
    'decomposed_tables',
    'factor_max',
    'compare_with_printed',
    'compare_models',
    'main',
]

N_SAMPLES = 20000
SAMPLE_SEED = 560
TABLES = ('A', 'B', 'C', 'g')
JOINT_RULES = ('row', 'min', 'max')
_PAPER_TABLE = {'A': 'A4', 'B': 'A5', 'C': 'A6', 'g': 'A7'}

_K = Constants(*sympy.symbols(CONSTANT_NAMES, real=True))
_T = Trig(*sympy.symbols(Trig._fields, real=True))
_KSET = frozenset(_K)
_NAMES = element_names()
_IU = np.triu_indices(6)


# -- symbolic expressions ---------------------------------------------------------------


def _exact(e) -> sympy.Expr:
    """sympify, printed floats (0.5, 2, 0.0) to exact rationals, expanded."""
    e = sympy.sympify(e)
    e = e.xreplace({f: sympy.Rational(f) for f in e.atoms(sympy.Float)})
    return sympy.expand(e)


@cache
def symbolic_tables(variant: str = 'full') -> dict[str, tuple[sympy.Expr, ...]]:
    """The elements of Tables A4-A7 as expanded sympy expressions, in kernel order.

    variant: 'full' (the corrected full kernels) or 'abbreviated' (the printed "~="). The
    returned dict is shared by the cache: do not modify it.
    """
    if variant == 'full':
        b = T.B_full(_K, _T)
        raw = (T.A_full(_K, _T), b, T.C_full(_K, _T, b), T.g_full(_K, _T))
    elif variant == 'abbreviated':
        b = T.B_abbrev(_K, _T)
        raw = (T.A_abbrev(_K, _T), b, T.C_abbrev(_K, _T, b), T.g_abbrev(_K, _T))
    else:
        raise ValueError(f"unknown variant {variant!r}: expected 'full' or 'abbreviated'")
    return {name: tuple(_exact(e) for e in es) for name, es in zip(TABLES, raw, strict=True)}


def _normalize(f: sympy.Expr) -> tuple[sympy.Rational, sympy.Expr]:
    """f = content * prim with prim primitive and sign-normalized (see module docstring)."""
    content, prim = f.primitive()
    lowest = min(
        sympy.Add.make_args(prim),
        key=lambda m: (sympy.Poly(m, *_T).total_degree(), sympy.default_sort_key(m)),
    )
    if lowest.as_coeff_Mul()[0] < 0:
        content, prim = -content, sympy.expand(-prim)
    return content, prim


@cache
def _decompose(expr: sympy.Expr) -> tuple[tuple[sympy.Expr, sympy.Expr], ...]:
    """The terms (coefficient, factor, ((constant index, rational), ...)) of one expanded
    equation: coefficient is a linear combination of constant symbols (also given as index
    and rational pairs), factor the normalized trig factor (1 for a constant term)."""
    by_const: dict[sympy.Symbol, list[sympy.Expr]] = {}
    for mono in sympy.Add.make_args(expr):
        if mono == 0:
            continue
        consts = [x for x in sympy.Mul.make_args(mono) if x in _KSET]
        if len(consts) != 1:
            raise ValueError(f'monomial {mono} is not linear in one constant')
        c = consts[0]
        by_const.setdefault(c, []).append(mono / c)
    merged: dict[sympy.Expr, list[tuple[int, sympy.Rational]]] = {}
    for i, c in enumerate(_K):  # constants in Table A3 order: deterministic
        if c in by_const:
            content, prim = _normalize(sympy.Add(*by_const[c]))
            merged.setdefault(prim, []).append((i, content))
    return tuple(
        (sympy.Add(*[r * _K[i] for i, r in lin]), prim, tuple((i, float(r)) for i, r in lin))
        for prim, lin in merged.items()
    )


@cache
def decomposed_tables(variant: str = 'full'):
    """{table: (terms of each element, ...)}: :func:`_decompose` of :func:`symbolic_tables`."""
    return {name: tuple(_decompose(e) for e in es) for name, es in symbolic_tables(variant).items()}


@lru_cache(maxsize=1)
def _sample_trig() -> Trig:
    """The trig abbreviations on the sample of q2..q5 (random + pi/4 grid)."""
    rng = np.random.default_rng(SAMPLE_SEED)
    q = rng.uniform(-np.pi, np.pi, (N_SAMPLES, 4))
    g = np.arange(-4, 4) * (np.pi / 4)
    grid = np.stack(np.meshgrid(g, g, g, g, indexing='ij'), axis=-1).reshape(-1, 4)
    q = np.concatenate([q, grid])
    return trig(q[:, 0], q[:, 1], q[:, 2], q[:, 3])


@cache
def factor_max(f: sympy.Expr) -> float:
    """Sampled max over q of |f(q)| (module docstring); exact for a pure number."""
    if f.is_Number:
        return abs(float(f))
    fn = sympy.lambdify(list(_T), f, 'numpy')
    return float(np.max(np.abs(fn(*_sample_trig()))))


# -- terms, elements, the model ---------------------------------------------------------


@dataclass(frozen=True)
class Term:
    """One term of an equation: ``coeff * factor``, evaluated with a set of constants."""

    coeff: sympy.Expr  # linear combination of constant symbols, e.g. Im1 + I1, 2*I5
    factor: sympy.Expr  # normalized trig factor; 1 for a constant term
    value: float  # coeff with the constants' values
    fmax: float  # sampled max |factor|
    magnitude: float  # |value| * fmax

    @property
    def is_constant(self) -> bool:
        return bool(self.factor.is_Number)

    @property
    def expr(self) -> sympy.Expr:
        return self.coeff * self.factor

    def __str__(self) -> str:
        return _py(self.coeff, self.factor)


@dataclass(frozen=True)
class Element:
    """The criterion applied to one equation."""

    table: str  # 'A', 'B', 'C' or 'g'
    name: str  # paper's name: 'a11', 'b214', 'c34', 'g2'
    joint: int  # 1..6: whose reference applies (A/B/C)
    kept: tuple[Term, ...]
    dropped: tuple[Term, ...]
    largest: float  # largest term magnitude of the equation (0 if none)
    reference: float  # reference (constant-term magnitude) used; nan for g
    threshold_rel: float  # rel * largest
    threshold_ref: float  # ref_rel * reference; 0 for g

    @property
    def terms(self) -> tuple[Term, ...]:
        return self.kept + self.dropped

    @property
    def kept_expr(self) -> sympy.Expr:
        return sympy.Add(*[t.expr for t in self.kept])


def _element_joints(table: str, name: str) -> tuple[int, ...]:
    """The joints (1-based) named by the indices of an element: 'b214' -> (2, 1, 4)."""
    if table == 'g':
        return (int(name[1:]),)
    return tuple(int(ch) for ch in name[1:])


def _make_term(coeff, factor, lin, k: Constants) -> Term:
    value = float(sum(r * k[i] for i, r in lin))
    fmax = factor_max(factor)
    return Term(coeff, factor, value, fmax, abs(value) * fmax)


class SignificantModel:
    """
    The full model with the significance criterion of section 3 applied (module docstring).

    constants: a :class:`Constants` (default: the measured constants, :func:`lumped_constants`).
    rel: the within-equation threshold (default 1 %). ref_rel: the per-joint threshold relative
    to the joint's largest constant term (default 0.1 %). joint_rule: 'row' (default), 'min'
    or 'max': which joint's reference an equation uses.

    ``elements``: {name: :class:`Element`} in kernel order. ``A(q)``, ``B(q)``, ``C(q)``,
    ``g(q)``: the kept model, (6, 6), (6, 15), (6, 6), (6,), or with a leading N for (N, 6) q.
    """

    def __init__(
        self,
        constants: Constants | None = None,
        rel: float = 0.01,
        ref_rel: float = 0.001,
        joint_rule: str = 'row',
    ):
        if constants is None:
            constants = lumped_constants(MEASURED)
        if not isinstance(constants, Constants):
            raise ValueError(f'constants must be a Constants, got {type(constants).__name__}')
        values = np.array(constants, dtype=float)
        if not np.all(np.isfinite(values)):
            raise ValueError('constants must be finite')
        for nm, v in (('rel', rel), ('ref_rel', ref_rel)):
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f'{nm} must be finite and >= 0, got {v}')
        if joint_rule not in JOINT_RULES:
            raise ValueError(f'unknown joint_rule {joint_rule!r}: expected one of {JOINT_RULES}')
        self.constants = Constants(*(float(v) for v in values))
        self.rel = float(rel)
        self.ref_rel = float(ref_rel)
        self.joint_rule = joint_rule
        k = self.constants
        dec = decomposed_tables('full')
        terms = {tab: [[_make_term(*term, k) for term in el] for el in dec[tab]] for tab in TABLES}
        # References: largest constant term of the A, B, C equations of each joint's torque.
        ref = np.zeros(6)
        for tab in ('A', 'B', 'C'):
            for name, ts in zip(_NAMES[tab], terms[tab], strict=True):
                cmag = max((t.magnitude for t in ts if t.is_constant), default=0.0)
                js = set(_element_joints(tab, name)[:2]) if tab == 'A' else {int(name[1])}
                for j in js:
                    ref[j - 1] = max(ref[j - 1], cmag)
        self.references = ref
        self.elements: dict[str, Element] = {}
        for tab in TABLES:
            for name, ts in zip(_NAMES[tab], terms[tab], strict=True):
                largest = max((t.magnitude for t in ts), default=0.0)
                joints = _element_joints(tab, name)
                if tab == 'g':
                    joint, reference, thr_ref = joints[0], float('nan'), 0.0
                else:
                    if joint_rule == 'row':
                        joint = joints[0]
                    else:
                        pick = min if joint_rule == 'min' else max
                        joint = pick(joints, key=lambda j: (ref[j - 1], j))
                    reference = float(ref[joint - 1])
                    thr_ref = self.ref_rel * reference
                thr_rel = self.rel * largest
                keep = [t.magnitude >= thr_rel and t.magnitude >= thr_ref for t in ts]
                kept = tuple(t for t, k in zip(ts, keep, strict=True) if k)
                dropped = tuple(t for t, k in zip(ts, keep, strict=True) if not k)
                self.elements[name] = Element(
                    tab, name, joint, kept, dropped, largest, reference, thr_rel, thr_ref
                )

    def __repr__(self):
        n = self.term_counts()['kept']['total']
        return (
            f'SignificantModel(rel={self.rel}, ref_rel={self.ref_rel}, '
            f'joint_rule={self.joint_rule!r}, kept={n})'
        )

    def table(self, tab: str) -> list[Element]:
        """The elements of one table ('A', 'B', 'C', 'g') in kernel order."""
        return [self.elements[n] for n in _NAMES[tab]]

    # -- evaluation ---------------------------------------------------------------------
    @cached_property
    def _functions(self):
        args = list(_K) + list(_T)
        return {
            tab: sympy.lambdify(args, [e.kept_expr for e in self.table(tab)], 'numpy')
            for tab in TABLES
        }

    def _eval(self, tab: str, q) -> tuple[np.ndarray, bool]:
        q, batched = joint_array(q, 'q')
        Q = q.reshape(-1, 6)
        n = Q.shape[0]
        t = trig(Q[:, 1], Q[:, 2], Q[:, 3], Q[:, 4])
        vals = self._functions[tab](*self.constants, *t)
        out = np.empty((len(vals), n))
        for m, v in enumerate(vals):
            out[m] = v  # broadcasts the scalar of an empty or constant element
        return out, batched

    def A(self, q) -> np.ndarray:
        """Kinetic energy matrix (symmetric), (6, 6) or (N, 6, 6) [kg m^2]."""
        v, batched = self._eval('A', q)
        A = np.empty((v.shape[1], 6, 6))
        A[:, _IU[0], _IU[1]] = v.T
        A[:, _IU[1], _IU[0]] = v.T
        return A if batched else A[0]

    def B(self, q) -> np.ndarray:
        """Coriolis matrix, (6, 15) or (N, 6, 15) [kg m^2], columns in the [qd qd] order."""
        v, batched = self._eval('B', q)
        B = v.T.reshape(-1, 6, 15)
        return B if batched else B[0]

    def C(self, q) -> np.ndarray:
        """Centrifugal matrix, (6, 6) or (N, 6, 6) [kg m^2]; C[i, j] multiplies qd_j^2."""
        v, batched = self._eval('C', q)
        C = v.T.reshape(-1, 6, 6)
        return C if batched else C[0]

    def g(self, q) -> np.ndarray:
        """Gravity torques, (6,) or (N, 6) [N m]."""
        v, batched = self._eval('g', q)
        g = np.ascontiguousarray(v.T)
        return g if batched else g[0]

    def terms(self, q):
        """(A, B, C, g) at q."""
        return self.A(q), self.B(q), self.C(q), self.g(q)

    # -- source, counts -----------------------------------------------------------------
    def _emitted(self):
        """[(table, [(var, kind, ratio, ref, element)])], kind 'zero', 'ref' or 'expr'.

        An element whose kept expression is ``ratio`` x that of an earlier element (of the same
        table, or of B for C, as Table A6 writes c21 = -0.5 * b112) is emitted as a reference.
        """
        out = []
        seen: dict[str, dict[sympy.Expr, tuple[str, sympy.Rational]]] = {}
        for tab in TABLES:
            mine = seen.setdefault(tab, {})
            pools = [mine, seen['B']] if tab == 'C' else [mine]
            rows = []
            for e in self.table(tab):
                var = 'grav' + e.name[1:] if tab == 'g' else e.name
                x = sympy.expand(e.kept_expr)
                if x == 0:
                    rows.append((var, 'zero', None, None, e))
                    continue
                content, prim = _normalize(x)
                hit = next((pool[prim] for pool in pools if prim in pool), None)
                if hit is not None:
                    rows.append((var, 'ref', content / hit[1], hit[0], e))
                else:
                    mine[prim] = (var, content)
                    rows.append((var, 'expr', None, None, e))
            out.append((tab, rows))
        return out

    def source(self) -> str:
        """
        The kept model as Python source: functions ``A_sig(k, t)``, ``B_sig(k, t)``,
        ``C_sig(k, t, b)`` (b: the tuple of ``B_sig``) and ``g_sig(k, t)`` of a
        :class:`Constants` and a :class:`Trig`, returning the flat tuples of the kernels of
        :mod:`puma560_dynamics._tables` (gravity elements named ``grav1..6``). Each kept term
        carries its magnitude as a comment; an element that is a multiple of an earlier one is
        written as a reference to it (``b134 = b124``, ``c21 = -0.5 * b112``).
        """
        header = (
            f'# Significance criterion of section 3 (rel = {self.rel:g}, ref_rel = '
            f'{self.ref_rel:g}, joint_rule = {self.joint_rule!r}); generated by\n'
            '# puma560_dynamics.significance. Comments: term magnitude |value| x max|f|.\n'
        )
        lines = [header.rstrip()]
        b_names = _NAMES['B']
        for tab, rows in self._emitted():
            exprs = [e for _, kind, _, _, e in rows if kind == 'expr']
            used_k = sorted(
                {s.name for e in exprs for t in e.kept for s in t.coeff.free_symbols},
                key=CONSTANT_NAMES.index,
            )
            used_t = sorted(
                {s.name for e in exprs for t in e.kept for s in t.factor.free_symbols},
                key=Trig._fields.index,
            )
            lines += ['', '']
            lines.append(f'def {tab}_sig(k, t{", b" if tab == "C" else ""}):')
            lines.append(f'    """Table {_PAPER_TABLE[tab]}: the terms kept by the criterion."""')
            lines += [f'    {n} = k.{n}' for n in used_k]
            lines += [f'    {n} = t.{n}' for n in used_t]
            if tab == 'C':
                lines.append('    (')
                for m in range(0, 90, 15):
                    lines.append('        ' + ', '.join(b_names[m : m + 15]) + ',')
                lines.append('    ) = b')
            for var, kind, ratio, ref, e in rows:
                if kind == 'zero':
                    lines.append(f'    {var} = 0.0')
                elif kind == 'ref':
                    r = '' if ratio == 1 else '-' if ratio == -1 else _num(ratio) + ' * '
                    lines.append(f'    {var} = {r}{ref}')
                elif len(e.kept) == 1:
                    t = e.kept[0]
                    lines.append(f'    {var} = {t}  # {t.magnitude:.3g}')
                else:
                    lines.append(f'    {var} = (')
                    for m, t in enumerate(e.kept):
                        s = str(t)
                        if m:
                            s = '- ' + s[1:] if s.startswith('-') else '+ ' + s
                        lines.append(f'        {s}  # {t.magnitude:.3g}')
                    lines.append('    )')
            names = [r[0] for r in rows]
            per = 15 if tab == 'B' else 6
            lines.append('    return (')
            for m in range(0, len(names), per):
                lines.append('        ' + ', '.join(names[m : m + per]) + ',')
            lines.append('    )')
        return '\n'.join(lines) + '\n'

    def compiled(self) -> dict:
        """The functions of :meth:`source`, exec'd: {'A_sig': ..., ...}."""
        ns: dict = {}
        exec(compile(self.source(), '<significance>', 'exec'), ns)
        return {f'{tab}_sig': ns[f'{tab}_sig'] for tab in TABLES}

    def evaluate_source(self, k, t) -> tuple:
        """(a, b, c, gr) tuples of the emitted functions on constants k and trig t."""
        fns = self.compiled()
        b = fns['B_sig'](k, t)
        return fns['A_sig'](k, t), b, fns['C_sig'](k, t, b), fns['g_sig'](k, t)

    def term_counts(self) -> dict[str, dict[str, int]]:
        """{'kept' | 'dropped' | 'all': {table: n, 'total': n}} counted over all elements."""
        out = {}
        for kind in ('kept', 'dropped', 'all'):
            d = {}
            for tab in TABLES:
                d[tab] = sum(
                    len(e.terms if kind == 'all' else getattr(e, kind)) for e in self.table(tab)
                )
            d['total'] = sum(d.values())
            out[kind] = d
        return out

    def op_counts(self) -> dict[str, dict[str, int]]:
        """
        Operation counts of the emitted model (:meth:`source`).

        'sympy': ``sympy.count_ops`` of the right-hand sides as emitted (each kept term as
        coefficient x factor with the factor's common monomials pulled out, plus one addition
        between terms; a reference costs 0, a negated one 1, a scaled one 1), per table and
        'total'. Trig products (CC2, SC23, ...) are inputs here.
        'traced': the emitted functions run on :class:`~puma560_dynamics.opcount.Traced`
        numbers from q (trig products counted, sin/cos not), the same measure as
        ``ExplicitModel.op_counts()['terms']``: ``{'mul', 'add', 'total'}``.
        """
        sym = {}
        for tab, rows in self._emitted():
            n = 0
            for _, kind, ratio, _, e in rows:
                if kind == 'expr':
                    n += (
                        len(e.kept)
                        - 1
                        + sum(
                            sympy.count_ops(t.coeff)
                            + sympy.count_ops(sympy.factor_terms(t.factor))
                            + (0 if t.factor == 1 else 1)
                            for t in e.kept
                        )
                    )
                elif kind == 'ref' and ratio != 1:
                    n += 1
            sym[tab] = int(n)
        sym['total'] = sum(sym.values())
        k = Constants(*leaves(self.constants))
        q = leaves(np.zeros(6) + 0.3)
        traced = count_ops(self.evaluate_source(k, trig(q[1], q[2], q[3], q[4])))
        return {'sympy': sym, 'traced': traced}


def _num(r: sympy.Rational) -> str:
    return str(int(r)) if r.is_Integer else repr(float(r))


def _fmt(e: sympy.Expr) -> str:
    """Python source of a sympy expression with ' * ' between factors (no '/')."""
    e = e.xreplace({r: sympy.Float(float(r)) for r in e.atoms(sympy.Rational) if not r.is_Integer})
    s = sympy.sstr(e, order='none', full_prec=False)
    return re.sub(r'(?<!\*)\*(?!\*)', ' * ', s)


def _coeff_str(coeff: sympy.Expr) -> str:
    """A linear combination of constants in Table A3 order: 'Im1 + I1', '-2 * I12'."""
    parts = []
    for c in _K:
        r = coeff.coeff(c)
        if r == 0:
            continue
        mag = '' if abs(r) == 1 else _num(abs(r)) + ' * '
        sign = '-' if r < 0 else '+'
        parts.append((sign, f'{mag}{c.name}'))
    s = ' '.join(f'{sg} {p}' for sg, p in parts)
    s = s[2:] if s.startswith('+ ') else '-' + s[2:]
    return f'({s})' if len(parts) > 1 else s


def _py(coeff: sympy.Expr, factor: sympy.Expr) -> str:
    """Python source of coeff * factor (common monomials of the factor pulled out)."""
    c = _coeff_str(coeff)
    if factor == 1:
        return c
    f = _fmt(sympy.factor_terms(factor))
    if factor.is_Add and not sympy.factor_terms(factor).is_Mul:
        f = f'({f})'
    return f'{c} * {f}'


# -- comparisons ------------------------------------------------------------------------


@dataclass(frozen=True)
class ElementDifference:
    """An element whose kept terms differ from a reference set of terms."""

    name: str
    only_here: tuple[Term, ...]  # kept by the criterion, absent from the other
    only_other: tuple[Term, ...]  # in the other, not kept by the criterion
    coeff_mismatch: tuple[tuple[Term, sympy.Expr], ...]  # same factor, other coefficient
    element: Element  # the criterion's element (thresholds)


def _printed_terms(constants: Constants) -> dict[str, tuple[Term, ...]]:
    dec = decomposed_tables('abbreviated')
    return {
        n: tuple(_make_term(*term, constants) for term in el)
        for tab in TABLES
        for n, el in zip(_NAMES[tab], dec[tab], strict=True)
    }


def compare_with_printed(model: SignificantModel) -> list[ElementDifference]:
    """
    Elements where the criterion's kept terms differ from the paper's printed abbreviation.

    A term is identified by its (normalized) trig factor. ``only_here``: kept, not printed;
    ``only_other``: printed, not kept (the full model's term, with its magnitude, if the full
    model has that factor, else the printed term). ``coeff_mismatch``: factor in both but the
    printed coefficient differs (e.g. b112's ``2 * I10`` against the corrected ``I10``);
    such elements are listed even if the factors agree.
    """
    printed = _printed_terms(model.constants)
    out = []
    for name, e in model.elements.items():
        p = {t.factor: t for t in printed[name]}
        k = {t.factor: t for t in e.kept}
        full = {t.factor: t for t in e.terms}
        only_here = tuple(t for f, t in k.items() if f not in p)
        only_other = tuple(full.get(f, t) for f, t in p.items() if f not in k)
        mism = tuple(
            (t, p[f].coeff)
            for f, t in k.items()
            if f in p and sympy.expand(p[f].coeff - t.coeff) != 0
        )
        if only_here or only_other or mism:
            out.append(ElementDifference(name, only_here, only_other, mism, e))
    return out


def compare_models(a: SignificantModel, b: SignificantModel) -> list[ElementDifference]:
    """Elements whose kept terms differ between two models (``only_here``: kept in a only,
    with a's magnitudes; ``only_other``: kept in b only, with b's)."""
    out = []
    for name, ea in a.elements.items():
        eb = b.elements[name]
        ka = {t.factor: t for t in ea.kept}
        kb = {t.factor: t for t in eb.kept}
        only_a = tuple(t for f, t in ka.items() if f not in kb)
        only_b = tuple(t for f, t in kb.items() if f not in ka)
        if only_a or only_b:
            out.append(ElementDifference(name, only_a, only_b, (), ea))
    return out


# -- report -----------------------------------------------------------------------------


def _thr(e: Element) -> str:
    if e.table == 'g':
        return f'[1%: {e.threshold_rel:.4g}]'
    return f'[1%: {e.threshold_rel:.4g}, 0.1% j{e.joint}: {e.threshold_ref:.4g}]'


def _print_differences(diffs, here: str, other: str, other_model=None) -> None:
    for d in diffs:
        print(f'  {d.name:5s} {_thr(d.element)}')
        for t in d.only_here:
            print(f'      {here:>9s}: {str(t):42s} {t.magnitude:10.4g}')
        for t in d.only_other:
            extra = ''
            if other_model is not None:
                extra = '  ' + _thr(other_model.elements[d.name])
            print(f'      {other:>9s}: {str(t):42s} {t.magnitude:10.4g}{extra}')
        for t, c in d.coeff_mismatch:
            print(f'      coeff    : {str(t):42s} {t.magnitude:10.4g}  printed {_fmt(c)}')


def _by_constant(diffs) -> str:
    """'I15 +9 -0, ...': kept terms gained (only_here) / lost (only_other) per constant."""
    gained: dict[str, int] = {}
    lost: dict[str, int] = {}
    for d in diffs:
        for terms, acc in ((d.only_here, gained), (d.only_other, lost)):
            for t in terms:
                for c in t.coeff.free_symbols:
                    acc[c.name] = acc.get(c.name, 0) + 1
    names = sorted(set(gained) | set(lost), key=CONSTANT_NAMES.index)
    return ', '.join(f'{n} +{gained.get(n, 0)}/-{lost.get(n, 0)}' for n in names)


def main() -> None:
    from .explicit import ExplicitModel

    t0 = time.perf_counter()
    sets = {
        'table_a3': table_a3_constants(),
        'measured': lumped_constants(MEASURED),
        'payload 2 kg, r_z 0.05': lumped_constants(MEASURED.with_payload(2.0, r_z=0.05)),
    }
    models = {n: SignificantModel(k) for n, k in sets.items()}
    print(
        'Significance criterion of section 3: keep a term iff |term| >= 1 % of the largest '
        'term of its equation and'
    )
    print(
        '(A, B, C) >= 0.1 % of the largest constant term of its joint (|term| = |coefficient|'
        f' x sampled max|f|, {N_SAMPLES} + 8^4 configurations).'
    )
    for name in ('table_a3', 'measured'):
        m = models[name]
        diffs = compare_with_printed(m)
        print(
            f'\n== {name} constants: joint references ' + ' '.join(f'{r:.4g}' for r in m.references)
        )
        print(
            f'   elements whose kept terms differ from the printed abbreviated model: '
            f'{len(diffs)} of {len(m.elements)}'
        )
        _print_differences(diffs, 'kept only', 'printed')
        alt = {
            r: len(compare_with_printed(SignificantModel(m.constants, joint_rule=r)))
            for r in JOINT_RULES
        }
        print(
            '   differing elements by joint_rule: ' + ', '.join(f'{r} {n}' for r, n in alt.items())
        )
    base, pay = models['measured'], models['payload 2 kg, r_z 0.05']
    diffs = compare_models(pay, base)
    print(
        '\n== measured + 2 kg payload at r_z = 0.05 m vs measured: joint references '
        + ' '.join(f'{r:.4g}' for r in pay.references)
    )
    print(
        f'   elements whose kept terms change: {len(diffs)}; kept terms gained/lost by '
        f'constant: {_by_constant(diffs)}'
    )
    _print_differences(diffs, 'payload', 'no load', other_model=base)
    print('\n== term counts and op counts of the emitted kept model (A, B, C, g)')
    print('   sympy: count_ops of the emitted right-hand sides, trig products as inputs;')
    print('   traced: the emitted code on opcount.Traced from q, as ExplicitModel.op_counts')
    zero = SignificantModel(sets['table_a3'], rel=0.0, ref_rel=0.0)
    for name, m in [*models.items(), ('full (thresholds 0)', zero)]:
        tc, oc = m.term_counts(), m.op_counts()
        per = ' '.join(f'{tab} {tc["kept"][tab]:3d}' for tab in TABLES)
        tr = oc['traced']
        print(
            f'   {name:23s} kept {tc["kept"]["total"]:3d} of {tc["all"]["total"]} ({per})'
            f'  sympy {oc["sympy"]["total"]:4d}  traced {tr["total"]:4d} '
            f'({tr["mul"]} mul, {tr["add"]} add)'
        )
    for variant in ('abbreviated', 'full'):
        tr = ExplicitModel(variant, 'table_a3').op_counts()['terms']
        print(
            f'   {"printed " + variant:23s} (ExplicitModel)'
            + ' ' * 43
            + f'traced {tr["total"]:4d} ({tr["mul"]} mul, {tr["add"]} add)'
        )
    print(f'\n(main: {time.perf_counter() - t0:.1f} s)')


if __name__ == '__main__':
    main()
