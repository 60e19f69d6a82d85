"""
Operation counts and timings of the PUMA 560 dynamics: the paper's Tables 1, 2 and 3 side by
side with what this implementation measures, plus Pinocchio as an outside reference.

    .venv/bin/python bench/bench_dynamics.py [--rounds R] [--quick]

Writes ``bench/out/dynamics.json`` and ``bench/out/dynamics.png`` (``--quick``:
``dynamics_quick.*``). The numba cache goes to ``bench/out/numba_cache/<hash of the sources>``
(see :func:`_numba_cache_dir`); the first run after a source change compiles (~20 s).

The RNE's A(q) is counted column by column (qd = 0, qdd = e_j, no gravity; the union of the six
traced passes) with the e_j and qd entries traced as leaves, because the compiled ``RNE.A``
receives them as runtime arrays and executes every one of those operations; the counts with
them as literal constants (package tracer, and folded) are reported next to it.

Counts are measured by tracing the kernels that run (:mod:`puma560_dynamics.opcount`), plus a
second tracer defined here (:class:`Folded`) that also folds multiplications by literal 0 / +-1
and additions of 0 and merges identical subexpressions: what a code generator specialised to
these constants would still have to compute. Sines and cosines are not counted (as the paper).

Timings: every measurement is a ``timeit`` loop calibrated to ~``TARGET_S`` per sample; the
measurements are interleaved (A, B, C, ..., A, B, C, ...) over several rounds and the median of
the rounds is reported, with the interquartile range, so that the noise of a shared machine hits
all of them alike. Compare ratios taken within one run, never absolute times across runs.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import shutil
import sys
import time
import timeit
from pathlib import Path

OUT = Path(__file__).resolve().parent / 'out'


def _numba_cache_dir() -> Path:
    """
    A numba cache directory keyed by the sources of puma560_dynamics and of this file.

    numba's ``cache=True`` revalidates a cached function against the timestamp of the file that
    defines it only, not of the kernels it inlines from other modules (``_tables.py``,
    ``_eq1.py``, ``trig.py``, ``rne.py``...): after an edit of those, the package's own
    ``__pycache__`` can serve stale machine code. Keying the cache on every source keeps the
    benchmark on the current code without touching the package directory.
    """
    spec = importlib.util.find_spec('puma560_dynamics')
    pkg = Path(next(iter(spec.submodule_search_locations)))
    h = hashlib.sha256()
    for f in sorted(pkg.glob('*.py')) + [Path(__file__).resolve()]:
        h.update(f.name.encode() + b'\0' + f.read_bytes())
    root = OUT / 'numba_cache'
    here = root / h.hexdigest()[:16]
    if root.is_dir():
        for old in root.iterdir():
            if old != here and old.is_dir():
                shutil.rmtree(old, ignore_errors=True)
    return here


if 'NUMBA_CACHE_DIR' not in os.environ:  # must be set before numba is imported
    os.environ['NUMBA_CACHE_DIR'] = str(_numba_cache_dir())

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

import puma560_dynamics  # noqa: E402
from puma560_dynamics import RNE, Constants, ExplicitModel  # noqa: E402
from puma560_dynamics import _tables as _T  # noqa: E402
from puma560_dynamics import explicit as _explicit  # noqa: E402
from puma560_dynamics import rne as _rne  # noqa: E402
from puma560_dynamics._eq1 import torque_abbreviated, torque_full  # noqa: E402
from puma560_dynamics.opcount import Traced, count_ops, leaves  # noqa: E402
from puma560_dynamics.rne import PAIRS, rne_torque_kernel  # noqa: E402
from puma560_dynamics.trig import trig  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import benchutil  # noqa: E402
import pinocchio as pin  # noqa: E402
from pinocchio_model import pinocchio_model  # noqa: E402

N_BATCH = 10_000
TARGET_S = 4e-3  # time of one timeit sample
FLOPS = 1e5  # the paper's PDP-11 (Table 2)
SEED = 560

PAPER_T1 = {'rne': 1560, 'full': 1165, 'abbreviated': 305}
PAPER_T1_FULL_SPLIT = (739, 426)  # section 1: 739 multiplications, 426 additions
PAPER_T3 = {'walker_orin': 2737, 'full': 278, 'izaguirre_paul': 58, 'abbreviated': 25}
PAPER_T2 = {'a': (78.0, 78.0), 'b': (50.0, 200.0)}  # (configuration terms, torque) [Hz]


# -- operation counts -------------------------------------------------------------------------
_CONST = (int, float, np.floating, np.integer)


class Folded(Traced):
    """
    A :class:`Traced` that folds x*0 -> 0, x*1 -> x, x*(-1) -> -x, x+0 -> x, and returns the
    same node for the same operation on the same operands (common subexpressions count once,
    also across separate kernel calls that share inputs). Reset :attr:`table` between counts.
    """

    __slots__ = ()
    table: dict = {}

    @classmethod
    def _node(cls, key, value, op, args):
        hit = cls.table.get(key)
        if hit is None:
            hit = cls.table[key] = cls(value, op, args)
        return hit

    @staticmethod
    def _k(x):
        return ('n', id(x)) if isinstance(x, Traced) else ('c', float(x))

    def _pair(self, o):
        return tuple(sorted((self._k(self), self._k(o))))

    def __mul__(self, o):
        if isinstance(o, _CONST):
            if o == 0:
                return 0.0
            if o == 1:
                return self
            if o == -1:
                return -self
        elif not isinstance(o, Traced):
            return NotImplemented
        return Folded._node(('mul', self._pair(o)), self.value * self._v(o), 'mul', (self, o))

    __rmul__ = __mul__

    def __add__(self, o):
        if isinstance(o, _CONST):
            if o == 0:
                return self
        elif not isinstance(o, Traced):
            return NotImplemented
        return Folded._node(('add', self._pair(o)), self.value + self._v(o), 'add', (self, o))

    __radd__ = __add__

    def __sub__(self, o):
        if isinstance(o, _CONST):
            if o == 0:
                return self
        elif not isinstance(o, Traced):
            return NotImplemented
        key = ('sub', self._k(self), self._k(o))
        return Folded._node(key, self.value - self._v(o), 'add', (self, o))

    def __rsub__(self, o):
        if isinstance(o, _CONST) and o == 0:
            return -self
        key = ('sub', self._k(o), self._k(self))
        return Folded._node(key, self._v(o) - self.value, 'add', (o, self))

    def __neg__(self):
        return Folded._node(('neg', self._k(self)), -self.value, 'add', (self,))

    def sin(self):
        return Folded._node(('sin', self._k(self)), np.sin(self.value), 'trig', (self,))

    def cos(self):
        return Folded._node(('cos', self._k(self)), np.cos(self.value), 'trig', (self,))


def folded_leaves(values) -> list[Folded]:
    return [Folded(float(v)) for v in values]


def _generic_state():
    """Values do not change the counts; avoid exact 0 / 1 so nothing folds by accident."""
    return np.full(6, 0.3), np.full(6, 0.2), np.full(6, 0.1)


def rne_counts(P, grav):
    q0, qd0, qdd0 = _generic_state()
    eye = np.eye(6)
    out = {}
    out['torque'] = count_ops(rne_torque_kernel(P, leaves(q0), leaves(qd0), leaves(qdd0), grav))
    Folded.table = {}
    tau = rne_torque_kernel(P, folded_leaves(q0), folded_leaves(qd0), folded_leaves(qdd0), grav)
    out['torque_folded'] = count_ops(tau)
    # A column by column (Walker-Orin method 1): qd = 0, qdd = e_j, no gravity; the union
    # of the six traced passes (they share the q leaves).
    q = leaves(q0)
    cols = [rne_torque_kernel(P, q, leaves(np.zeros(6)), leaves(eye[j]), 0.0) for j in range(6)]
    out['A_leaves'] = count_ops(cols)
    cols = [rne_torque_kernel(P, q, [0.0] * 6, [float(e) for e in eye[j]], 0.0)
            for j in range(6)]  # fmt: skip
    out['A_constants'] = count_ops(cols)
    Folded.table = {}
    q = folded_leaves(q0)
    cols = [rne_torque_kernel(P, q, [0.0] * 6, [float(e) for e in eye[j]], 0.0)
            for j in range(6)]  # fmt: skip
    out['A_folded'] = count_ops(cols)
    Folded.table = {}
    return out


def explicit_counts(model: ExplicitModel):
    """op_counts() of the package, plus the eq. (1) stage alone and the folded counts."""
    out = dict(model.op_counts())
    v = model._v
    # Eq. (1) alone (the servo's velocity / acceleration part), elements as inputs.
    a, b, c, gr = (leaves(np.full(n, 0.7)) for n in (21, 90, 36, 6))
    _, qd0, qdd0 = _generic_state()
    out['eq1'] = count_ops(_explicit._torque_from_elements(v, a, b, c, gr, leaves(qd0),
                                                           leaves(qdd0)))  # fmt: skip
    Folded.table = {}
    q0, qd0, qdd0 = _generic_state()
    k = Constants(*folded_leaves(model.k))
    q = folded_leaves(q0)
    a, b, c, gr = _explicit._elements(v, k, q[1], q[2], q[3], q[4])
    tau = _explicit._torque_from_elements(v, a, b, c, gr, folded_leaves(qd0),
                                          folded_leaves(qdd0))  # fmt: skip
    out['torque_folded'] = count_ops(tau)
    out['A_folded'] = count_ops(a)
    Folded.table = {}
    return out


# -- compiled helpers for the servo multiply and the overhead breakdown ------------------------
_J = np.array([j for j, _ in PAIRS])
_K = np.array([k for _, k in PAIRS])


@njit(cache=True)
def servo_numba(A, B, C, g, qd, qdd, out):
    """Gamma = A qdd + B [qd qd] + C [qd^2] + g, dense, for one state (out: (6,))."""
    for i in range(6):
        s = g[i]
        for j in range(6):
            s += A[i, j] * qdd[j] + C[i, j] * (qd[j] * qd[j])
        p = 0
        for j in range(6):
            for k in range(j + 1, 6):
                s += B[i, p] * (qd[j] * qd[k])
                p += 1
        out[i] = s


@njit(cache=True)
def servo_numba_many(A, B, C, g, QD, QDD, out):
    for n in range(QD.shape[0]):
        servo_numba(A[n], B[n], C[n], g[n], QD[n], QDD[n], out[n])


@njit(cache=True)
def trig_floor_explicit(Q):
    """The explicit model's trig() (12 sines / cosines and 12 products) alone, per state."""
    s = 0.0
    for n in range(Q.shape[0]):
        t = trig(Q[n, 1], Q[n, 2], Q[n, 3], Q[n, 4])
        s += t.S2 + t.C2 + t.S3 + t.C3 + t.S4 + t.C4 + t.S5 + t.C5
        s += t.S23 + t.C23 + t.S223 + t.C223 + t.SS2 + t.CC23 + t.SC4 + t.SS5
    return s


@njit(cache=True)
def trig_floor_rne(Q):
    """The 22 sine / cosine calls of the RNE kernel (6 outward, 5 again inward) alone."""
    s = 0.0
    for n in range(Q.shape[0]):
        for i in range(6):
            s += np.sin(Q[n, i]) + np.cos(Q[n, i])
        for i in range(1, 6):
            x = Q[n, i] * 1.0000001  # a different argument: no common subexpression
            s += np.sin(x) * np.cos(x)
    return s


_SIG1 = 'int64(int64, float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])'


@njit(_SIG1, cache=True)
def noop_same_signature(variant, kv, q, qd, qdd, out):
    """The explicit model's compiled single-state entry, without the work: dispatch only."""
    return 0


# What-if kernels (not the package API): the package's own table kernels, compiled once per
# variant instead of behind a runtime ``variant`` argument, and a single-state entry taking the
# state packed as one (3, 6) array (fewer arrays for numba's dispatcher to unbox).
@njit(cache=True)
def _full_one_state(k, q, qd, qdd):
    t = trig(q[1], q[2], q[3], q[4])
    b = _T.B_full(k, t)
    return torque_full(_T.A_full(k, t), b, _T.C_full(k, t, b), _T.g_full(k, t), qd, qdd)


@njit(cache=True)
def _abbrev_one_state(k, q, qd, qdd):
    t = trig(q[1], q[2], q[3], q[4])
    b = _T.B_abbrev(k, t)
    return torque_abbreviated(_T.A_abbrev(k, t), b, _T.C_abbrev(k, t, b), _T.g_abbrev(k, t),
                              qd, qdd)  # fmt: skip


@njit(cache=True)
def whatif_full_many(kv, Q, QD, QDD, out):
    k = _explicit.constants_from_array(kv)
    for n in range(Q.shape[0]):
        t = _full_one_state(k, Q[n], QD[n], QDD[n])
        for i in range(6):
            out[n, i] = t[i]


@njit(cache=True)
def whatif_abbrev_many(kv, Q, QD, QDD, out):
    k = _explicit.constants_from_array(kv)
    for n in range(Q.shape[0]):
        t = _abbrev_one_state(k, Q[n], QD[n], QDD[n])
        for i in range(6):
            out[n, i] = t[i]


_SIG_PACKED = 'void(float64[::1], float64[:, ::1], float64[::1])'


@njit(_SIG_PACKED, cache=True)
def whatif_full_packed(kv, x, out):
    t = _full_one_state(_explicit.constants_from_array(kv), x[0], x[1], x[2])
    for i in range(6):
        out[i] = t[i]


@njit(_SIG_PACKED, cache=True)
def whatif_abbrev_packed(kv, x, out):
    t = _abbrev_one_state(_explicit.constants_from_array(kv), x[0], x[1], x[2])
    for i in range(6):
        out[i] = t[i]


# -- timing ----------------------------------------------------------------------------------
class Bench:
    """Named timeit loops, calibrated once, then measured in interleaved rounds."""

    def __init__(self, target_s=TARGET_S):
        self.target_s = target_s
        self.tasks = {}  # name -> (timer, number, per)
        self.samples = {}

    def add(self, name, stmt, env, per=1):
        """``stmt`` evaluates one call; ``per`` states per call (time is reported per state)."""
        timer = timeit.Timer(stmt, globals=env)
        timer.timeit(1)  # warm up (compilation, caches)
        number = 1
        while True:
            t = timer.timeit(number)
            if t >= self.target_s or number >= 1 << 20:
                break
            number *= 2 if t <= 0 else max(2, min(10, int(self.target_s / t * 1.2)))
        self.tasks[name] = (timer, number, per)
        self.samples[name] = []

    def run(self, rounds):
        for _ in range(rounds):
            for name, (timer, number, per) in self.tasks.items():
                self.samples[name].append(timer.timeit(number) / number / per)

    def stats(self, name):
        s = np.array(self.samples[name])
        p25, med, p75 = np.percentile(s, [25, 50, 75])
        _, number, per = self.tasks[name]
        return {'median_s': med, 'p25_s': p25, 'p75_s': p75, 'number': number, 'per': per,
                'samples_s': s.tolist()}  # fmt: skip

    def med(self, name):
        return float(np.median(self.samples[name]))

    def ratio(self, num, den):
        """(p25, median, p75) of the per-round ratio num / den."""
        r = np.array(self.samples[num]) / np.array(self.samples[den])
        return tuple(float(x) for x in np.percentile(r, [25, 50, 75]))

    def iqr_pct(self, name):
        p25, p75 = np.percentile(self.samples[name], [25, 75])
        return 100.0 * (p75 - p25) / self.med(name)


def random_states(n, rng):
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    qd = rng.uniform(-2.0, 2.0, (n, 6))
    qdd = rng.uniform(-5.0, 5.0, (n, 6))
    return q, qd, qdd


def python_torque(model, Q, QD, QDD):
    """Torques from the package kernels run as plain Python on floats (no numba)."""
    out = np.empty((Q.shape[0], 6))
    for n in range(Q.shape[0]):
        q, qd, qdd = Q[n], QD[n], QDD[n]
        if isinstance(model, RNE):
            out[n] = rne_torque_kernel(model.P, q, qd, qdd, model.gravity)
        else:
            a, b, c, gr = _explicit._elements(model._v, model.k, q[1], q[2], q[3], q[4])
            out[n] = _explicit._torque_from_elements(model._v, a, b, c, gr, qd, qdd)
    return out


def check_compiled_against_source(models, Q, QD, QDD):
    """Refuse to time compiled code that is not the current source (e.g. a stale cache)."""
    for key, m in models.items():
        want = python_torque(m, Q, QD, QDD)
        got_b = m.torque(Q, QD, QDD)
        got_s = np.array([m.torque(*s) for s in zip(Q, QD, QDD, strict=True)])
        err = max(np.abs(got_b - want).max(), np.abs(got_s - want).max())
        if err > 1e-12:
            raise RuntimeError(
                f'{key}: compiled torque differs from the Python source by {err:g}'
                f' (stale numba cache in {os.environ.get("NUMBA_CACHE_DIR")}?)'
            )


def setup_benchmarks(bench: Bench, models, pmodel, n_batch):
    rng = np.random.default_rng(SEED)
    Q, QD, QDD = random_states(n_batch, rng)
    q, qd, qdd = (np.ascontiguousarray(x[0]) for x in (Q, QD, QDD))
    pdata = pmodel.createData()
    rows = [tuple(np.ascontiguousarray(x[n]) for x in (Q, QD, QDD)) for n in range(n_batch)]
    env = {'q': q, 'qd': qd, 'qdd': qdd, 'Q': Q, 'QD': QD, 'QDD': QDD, 'rows': rows,
           'pm': pmodel, 'pd': pdata, 'rnea': pin.rnea, 'crba': pin.crba}  # fmt: skip
    for key, m in models.items():
        env[key] = m
    # Table 1: torque.
    for key in models:
        bench.add(f'torque.{key}.single', f'{key}.torque(q, qd, qdd)', env)
    bench.add('torque.pin.single', 'rnea(pm, pd, q, qd, qdd)', env)
    for key in models:
        bench.add(f'torque.{key}.batch', f'{key}.torque(Q, QD, QDD)', env, per=n_batch)
    bench.add('torque.pin.loop', 'for a, b, c in rows: rnea(pm, pd, a, b, c)', env, per=n_batch)
    # Table 3: A(q) only.
    for key in models:
        bench.add(f'A.{key}.single', f'{key}.A(q)', env)
    bench.add('A.pin.single', 'crba(pm, pd, q)', env)
    for key in models:
        bench.add(f'A.{key}.batch', f'{key}.A(Q)', env, per=n_batch)
    bench.add('A.pin.loop', 'for a, _, _ in rows: crba(pm, pd, a)', env, per=n_batch)
    # Table 2: configuration terms and the servo's velocity / acceleration multiply.
    for key in ('full', 'abbreviated'):
        bench.add(f'terms.{key}.single', f'{key}.terms(q)', env)
        bench.add(f'terms.{key}.batch', f'{key}.terms(Q)', env, per=n_batch)
    A, B, C, g = models['full'].terms(q)
    AN, BN, CN, gN = models['full'].terms(Q)
    env.update({'A_': A, 'B_': B, 'C_': C, 'g_': g, 'J': _J, 'K': _K, 'out6': np.empty(6),
                'AN': AN, 'BN': BN, 'CN': CN, 'gN': gN, 'outN': np.empty((n_batch, 6)),
                'servo_numba': servo_numba, 'servo_numba_many': servo_numba_many})  # fmt: skip
    bench.add('servo.numpy.single', 'A_ @ qdd + B_ @ (qd[J] * qd[K]) + C_ @ (qd * qd) + g_', env)
    bench.add('servo.numba.single', 'servo_numba(A_, B_, C_, g_, qd, qdd, out6)', env)
    bench.add('servo.numba.batch', 'servo_numba_many(AN, BN, CN, gN, QD, QDD, outN)', env,
              per=n_batch)  # fmt: skip
    # Where the time of a single-state call goes.
    full = models['full']
    env.update({'torque_one_explicit': _explicit._torque_one, 'torque_one_rne': _rne._torque_one,
                'noop': noop_same_signature, 'v': full._v, 'kv': full._kv, 'P': models['rne'].P,
                'grav': models['rne'].gravity, 'empty': np.empty})  # fmt: skip
    bench.add('overhead.full.compiled_entry', 'torque_one_explicit(v, kv, q, qd, qdd, out6)', env)
    bench.add('overhead.rne.compiled_entry', 'torque_one_rne(P, q, qd, qdd, grav, out6)', env)
    env['Q1'] = np.ascontiguousarray(Q[:1])
    bench.add('overhead.full.batch_call_n1', 'full.torque(Q1, Q1, Q1)', env)
    bench.add('overhead.rne.batch_call_n1', 'rne.torque(Q1, Q1, Q1)', env)
    bench.add('overhead.noop_dispatch', 'noop(v, kv, q, qd, qdd, out6)', env)
    bench.add('overhead.np_empty6', 'empty(6)', env)
    bench.add('overhead.python_call', 'noop', env)  # name lookup only: the loop floor
    # The compiled code against the package's own kernels run as plain Python (the sources),
    # then the what-if kernels against the same.
    check_compiled_against_source(models, Q[:50], QD[:50], QDD[:50])
    x = np.ascontiguousarray(np.stack([q, qd, qdd]))
    env.update({'x3': x, 'outN2': np.empty((n_batch, 6)), 'wf_many': whatif_full_many,
                'wa_many': whatif_abbrev_many, 'wf_packed': whatif_full_packed,
                'wa_packed': whatif_abbrev_packed, 'kv_full': models['full']._kv,
                'kv_abb': models['abbreviated']._kv})  # fmt: skip
    for key, many, packed, kv in (('full', whatif_full_many, whatif_full_packed, 'kv_full'),
                                  ('abbreviated', whatif_abbrev_many, whatif_abbrev_packed,
                                   'kv_abb')):  # fmt: skip
        out = np.empty((50, 6))
        many(env[kv], Q[:50], QD[:50], QDD[:50], out)
        np.testing.assert_allclose(out, python_torque(models[key], Q[:50], QD[:50], QDD[:50]),
                                   rtol=0, atol=1e-12)  # fmt: skip
        o6 = np.empty(6)
        packed(env[kv], x, o6)
        np.testing.assert_allclose(o6, python_torque(models[key], q[None], qd[None],
                                                     qdd[None])[0], rtol=0, atol=1e-12)  # fmt: skip
    bench.add('whatif.full.batch', 'wf_many(kv_full, Q, QD, QDD, outN2)', env, per=n_batch)
    bench.add('whatif.abbreviated.batch', 'wa_many(kv_abb, Q, QD, QDD, outN2)', env,
              per=n_batch)  # fmt: skip
    bench.add('whatif.full.packed', 'wf_packed(kv_full, x3, out6)', env)
    bench.add('whatif.abbreviated.packed', 'wa_packed(kv_abb, x3, out6)', env)
    env.update({'trig_floor_explicit': trig_floor_explicit, 'trig_floor_rne': trig_floor_rne})
    bench.add('floor.trig.explicit', 'trig_floor_explicit(Q)', env, per=n_batch)
    bench.add('floor.trig.rne', 'trig_floor_rne(Q)', env, per=n_batch)
    return env


# -- printing --------------------------------------------------------------------------------
def fmt_table(headers, rows, title=None):
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = '  '.join('-' * w for w in widths)

    def render(r):
        return '  '.join(c.ljust(w) if i == 0 else c.rjust(w)
                         for i, (c, w) in enumerate(zip(r, widths, strict=True)))  # fmt: skip

    out = [] if title is None else [title]
    out += [render(cells[0]), line] + [render(r) for r in cells[1:]]
    return '\n'.join(out)


def us(t):
    return f'{t * 1e6:.3f}'


def machine_info():
    """benchutil's machine description, plus the versions and cache this benchmark uses."""
    info = benchutil.machine_info()
    info.update({
        'numba_cache_dir': os.environ.get('NUMBA_CACHE_DIR'),
        'numpy': np.__version__,
        'numba': numba.__version__,
        'pinocchio': pin.__version__,
        'puma560_dynamics': puma560_dynamics.__version__,
    })  # fmt: skip
    return info


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=41, help='interleaved rounds (default 41)')
    ap.add_argument(
        '--quick',
        action='store_true',
        help='smoke run: 5 rounds, N = 1000, writes dynamics_quick.*',
    )
    args = ap.parse_args(argv)
    rounds = 5 if args.quick else args.rounds
    n_batch = 1000 if args.quick else N_BATCH
    t_start = time.perf_counter()

    machine = machine_info()
    print('Machine')
    for k, v in machine.items():
        print(f'  {k:17s} {v}')
    print()

    models = {
        'rne': RNE(),
        'full': ExplicitModel('full', 'measured'),
        'abbreviated': ExplicitModel('abbreviated', 'measured'),
    }
    pmodel = pinocchio_model()

    # Counts.
    counts = {'rne': rne_counts(models['rne'].P, models['rne'].gravity)}
    for key in ('full', 'abbreviated'):
        counts[key] = explicit_counts(models[key])

    # Timings.
    bench = Bench()
    setup_benchmarks(bench, models, pmodel, n_batch)
    t_cal = time.perf_counter()
    bench.run(rounds)
    t_run = time.perf_counter() - t_cal
    med = bench.med
    iqr = bench.iqr_pct

    names = {'rne': 'RNE', 'full': 'full explicit', 'abbreviated': 'abbreviated explicit'}
    report = {
        'machine': machine,
        'settings': {
            'rounds': rounds,
            'n_batch': n_batch,
            'target_sample_s': TARGET_S,
            'seed': SEED,
            'note': 'medians of interleaved rounds on a shared machine; compare ratios only',
        },
    }
    report['counts'] = counts
    report['timings'] = {name: bench.stats(name) for name in bench.tasks}

    # ---- Table 1 ------------------------------------------------------------------------
    rows = []
    for key in ('rne', 'full', 'abbreviated'):
        c = counts[key]['torque']
        rows.append(
            [
                names[key],
                PAPER_T1[key],
                c['mul'],
                c['add'],
                c['total'],
                counts[key]['torque_folded']['total'],
                us(med(f'torque.{key}.single')),
                f'{iqr(f"torque.{key}.single"):.0f}%',
                us(med(f'torque.{key}.batch')),
                f'{iqr(f"torque.{key}.batch"):.0f}%',
            ]
        )
    rows.append(
        [
            'pinocchio rnea (python)',
            '-',
            '-',
            '-',
            '-',
            '-',
            us(med('torque.pin.single')),
            f'{iqr("torque.pin.single"):.0f}%',
            us(med('torque.pin.loop')) + ' (loop)',
            f'{iqr("torque.pin.loop"):.0f}%',
        ]
    )
    t1 = fmt_table(
        [
            'Table 1: torque',
            'paper',
            'mul',
            'add',
            'total',
            'folded',
            'single us',
            'IQR',
            f'batch us/state (N={n_batch})',
            'IQR',
        ],
        rows,
        title='Table 1. Calculations and time to compute the torque (inverse dynamics).',
    )
    print(t1)
    print(
        f'  paper: full = {PAPER_T1_FULL_SPLIT[0]} mul + {PAPER_T1_FULL_SPLIT[1]} add; '
        "'folded' = count with x*0, x*1, x+0 folded and common subexpressions merged"
    )
    s_rne, s_full, s_abb, s_pin = (med(f'torque.{k}.single')
                                   for k in ('rne', 'full', 'abbreviated', 'pin'))  # fmt: skip
    b_rne, b_full, b_abb = (med(f'torque.{k}.batch') for k in ('rne', 'full', 'abbreviated'))
    c_rne, c_full, c_abb = (counts[k]['torque']['total'] for k in ('rne', 'full', 'abbreviated'))

    def rr(num, den):
        """Paired ratio num/den, one per round (the two were measured next to each other)."""
        r = bench.ratio(num, den)
        return f'{r[1]:.2f} [{r[0]:.2f}-{r[2]:.2f}]'

    ratio_rows = [
        ['RNE / full', f'{1560 / 1165:.2f}', f'{c_rne / c_full:.2f}',
         rr('torque.rne.single', 'torque.full.single'),
         rr('torque.rne.batch', 'torque.full.batch')],
        ['RNE / abbreviated', f'{1560 / 305:.2f}', f'{c_rne / c_abb:.2f}',
         rr('torque.rne.single', 'torque.abbreviated.single'),
         rr('torque.rne.batch', 'torque.abbreviated.batch')],
        ['pin.rnea / full', '-', '-', rr('torque.pin.single', 'torque.full.single'),
         rr('torque.pin.loop', 'torque.full.batch')],
        ['pin.rnea / abbreviated', '-', '-', rr('torque.pin.single', 'torque.abbreviated.single'),
         rr('torque.pin.loop', 'torque.abbreviated.batch')],
        ['pin.rnea / RNE', '-', '-', rr('torque.pin.single', 'torque.rne.single'),
         rr('torque.pin.loop', 'torque.rne.batch')],
    ]  # fmt: skip
    print()
    print(fmt_table(['Table 1 ratios (x faster)', 'paper counts', 'our counts',
                     'single median [IQR]', 'batch median [IQR]'], ratio_rows))  # fmt: skip
    print('  time ratios are per-round paired ratios (median and interquartile range over rounds)')
    goal_specs = [
        ('full >= 1.3x faster than RNE, single-state', 'torque.rne.single', 'torque.full.single',
         1.3),
        ('full >= 1.3x faster than RNE, batched', 'torque.rne.batch', 'torque.full.batch', 1.3),
        ('abbreviated >= 5x faster than RNE, single-state', 'torque.rne.single',
         'torque.abbreviated.single', 5.0),
        ('abbreviated >= 5x faster than RNE, batched', 'torque.rne.batch',
         'torque.abbreviated.batch', 5.0),
        ('full single-state no slower than pin.rnea', 'torque.pin.single', 'torque.full.single',
         1.0),
        ('abbreviated single-state no slower than pin.rnea', 'torque.pin.single',
         'torque.abbreviated.single', 1.0),
    ]  # fmt: skip
    goals = {}
    print('\nGoals (time ratios, > 1 means the explicit model is faster; MET if the ratio is at')
    print('least the target in 3 rounds of 4 (its 25th percentile), NOT MET if in at most 1 of 4,')
    print('else WITHIN NOISE):')
    for label, slow, fast, target in goal_specs:
        p25, p50, p75 = bench.ratio(slow, fast)
        status = 'MET' if p25 >= target else 'NOT MET' if p75 < target else 'WITHIN NOISE'
        goals[label] = {'target': target, 'ratio_median': p50, 'ratio_p25': p25,
                        'ratio_p75': p75, 'status': status, 'numerator': slow,
                        'denominator': fast}  # fmt: skip
        print(
            f'  [{status:12s}] {label}: {p50:.2f}x [{p25:.2f}-{p75:.2f}] (target >= '
            f'{target:g}x; {us(med(fast))} vs {us(med(slow))} us)'
        )
    report['goals'] = goals

    # Where single-state time goes.
    o_entry_full = med('overhead.full.compiled_entry')
    o_entry_rne = med('overhead.rne.compiled_entry')
    o_noop = med('overhead.noop_dispatch')
    o_empty = med('overhead.np_empty6')
    o_floor = med('overhead.python_call')
    rows = [
        ['public torque(q, qd, qdd), (6,) arrays', us(s_full), us(s_rne)],
        ['compiled entry _torque_one(out preallocated)', us(o_entry_full), us(o_entry_rne)],
        ['  of which: numba dispatch (no-op, same signature)', us(o_noop), us(o_noop)],
        ['  of which: kernel (batched time per state)', us(b_full), us(b_rne)],
        [
            '    of which: sin/cos (trig alone, batched per state)',
            us(med('floor.trig.explicit')),
            us(med('floor.trig.rne')),
        ],
        ['np.empty(6) (done by torque())', us(o_empty), us(o_empty)],
        ['timeit loop floor (name lookup)', us(o_floor), us(o_floor)],
        [
            'batched torque() call with N = 1 (fixed cost per batch call)',
            us(med('overhead.full.batch_call_n1')),
            us(med('overhead.rne.batch_call_n1')),
        ],
    ]
    print()
    print(fmt_table(['Single-state torque: where the time goes', 'full us', 'RNE us'], rows))
    print(
        f'  -> the arithmetic is {100 * b_full / s_full:.0f}% (full) and '
        f'{100 * b_rne / s_rne:.0f}% (RNE) of a public single-state call; '
        f'the rest is call overhead'
    )
    print(
        f'  -> a batched call pays ~{us(med("overhead.full.batch_call_n1"))} us once '
        f'(= {med("overhead.full.batch_call_n1") / n_batch * 1e6:.3f} us/state at N = {n_batch})'
    )

    # What-if.
    rows = []
    for key in ('full', 'abbreviated'):
        rows.append(
            [
                names[key],
                us(med(f'torque.{key}.batch')),
                us(med(f'whatif.{key}.batch')),
                f'{b_rne / med(f"whatif.{key}.batch"):.2f}',
                us(med(f'torque.{key}.single')),
                us(med(f'whatif.{key}.packed')),
                f'{s_rne / med(f"whatif.{key}.packed"):.2f}',
                f'{s_pin / med(f"whatif.{key}.packed"):.2f}',
            ]
        )
    print()
    print(
        fmt_table(
            [
                'What-if (bench-side kernels, same tables)',
                'batch us',
                'spec. batch',
                'RNE/spec',
                'single us',
                'spec. packed',
                'RNE/spec',
                'pin/spec',
            ],
            rows,
        )
    )
    print(
        '  spec. = the package kernels compiled per variant (no runtime variant branch); packed '
        '= single-state entry taking one (3, 6) state array and a preallocated out'
    )

    # ---- Table 3 ------------------------------------------------------------------------
    rows = []
    a_rne = counts['rne']
    rows.append(
        [
            'RNE column by column (Walker-Orin 1)',
            PAPER_T3['walker_orin'],
            a_rne['A_leaves']['mul'],
            a_rne['A_leaves']['add'],
            a_rne['A_leaves']['total'],
            a_rne['A_folded']['total'],
            us(med('A.rne.single')),
            us(med('A.rne.batch')),
        ]
    )
    for key in ('full', 'abbreviated'):
        c = counts[key]['A']
        rows.append(
            [
                f'{names[key]} A',
                PAPER_T3[key],
                c['mul'],
                c['add'],
                c['total'],
                counts[key]['A_folded']['total'],
                us(med(f'A.{key}.single')),
                us(med(f'A.{key}.batch')),
            ]
        )
    rows.append(
        [
            'Izaguirre-Paul simplified (not implemented)',
            PAPER_T3['izaguirre_paul'],
            '-',
            '-',
            '-',
            '-',
            '-',
            '-',
        ]
    )
    rows.append(
        [
            'pinocchio crba (python)',
            '-',
            '-',
            '-',
            '-',
            '-',
            us(med('A.pin.single')),
            us(med('A.pin.loop')) + ' (loop)',
        ]
    )
    print()
    print(
        fmt_table(
            [
                'Table 3: A(q) only',
                'paper',
                'mul',
                'add',
                'total',
                'folded',
                'single us',
                f'batch us/state (N={n_batch})',
            ],
            rows,
            title='Table 3. Calculations and time to compute the kinetic energy matrix.',
        )
    )
    print(
        '  RNE count: union of the 6 traced passes (qd = 0, qdd = e_j, no gravity) with the '
        'e_j and qd entries traced as leaves'
    )
    print(
        f'  (the compiled RNE.A passes them as runtime arrays, so it executes all of these); '
        f'as plain constants with the package tracer: {a_rne["A_constants"]["total"]} '
        f'(it folds constant*constant only, not x*0); folded (x*0, x*1, CSE): '
        f'{a_rne["A_folded"]["total"]}'
    )
    sa = {k: med(f'A.{k}.single') for k in ('rne', 'full', 'abbreviated', 'pin')}
    ba = {k: med(f'A.{k}.batch') for k in ('rne', 'full', 'abbreviated')}
    ba['pin'] = med('A.pin.loop')
    print(
        f'  ratios (x faster): RNE/full single {sa["rne"] / sa["full"]:.1f} batch '
        f'{ba["rne"] / ba["full"]:.1f}; RNE/abbrev single {sa["rne"] / sa["abbreviated"]:.1f}'
        f' batch {ba["rne"] / ba["abbreviated"]:.1f}; crba/full single '
        f'{sa["pin"] / sa["full"]:.2f}; crba/abbrev single {sa["pin"] / sa["abbreviated"]:.2f}'
        f'; counts WO/full paper {2737 / 278:.1f}, ours '
        f'{a_rne["A_leaves"]["total"] / counts["full"]["A"]["total"]:.1f}'
    )

    # ---- Table 2 ------------------------------------------------------------------------
    t_servo_np = med('servo.numpy.single')
    t_servo_nb = med('servo.numba.single')
    t_servo_nbb = med('servo.numba.batch')
    rows = []
    table2 = {}
    dense_servo = {'mul': 36 + 90 + 36 + 15 + 6, 'add': 30 + 84 + 30 + 18}
    dense_servo['total'] = dense_servo['mul'] + dense_servo['add']
    for key in ('full', 'abbreviated'):
        t_tau = med(f'torque.{key}.single')
        t_terms = med(f'terms.{key}.single')
        cases = {
            'single, numpy servo': (1 / t_tau, 1 / (t_terms / 4 + t_servo_np)),
            'single, numba servo': (1 / t_tau, 1 / (t_terms / 4 + t_servo_nb)),
            'batched kernels': (
                1 / med(f'torque.{key}.batch'),
                1 / (med(f'terms.{key}.batch') / 4 + t_servo_nbb),
            ),
        }
        c = counts[key]
        fl_a = FLOPS / c['torque']['total']
        fl_b = FLOPS / (c['terms']['total'] / 4 + c['eq1']['total'])
        fl_b_dense = FLOPS / (c['terms']['total'] / 4 + dense_servo['total'])
        cases['flops model, our counts (sparse eq. 1)'] = (fl_a, fl_b)
        cases['flops model, our counts (dense servo)'] = (fl_a, fl_b_dense)
        table2[key] = {}
        for case, (ra, rb) in cases.items():
            table2[key][case] = {'a_torque_hz': ra, 'b_terms_hz': rb / 4, 'b_torque_hz': rb,
                                 'b_over_a': rb / ra}  # fmt: skip
            hz = '{:.0f}'.format if 'flops' in case else '{:,.0f}'.format
            rows.append([f'{key}: {case}', hz(ra), hz(ra), hz(rb / 4), hz(rb), f'{rb / ra:.2f}'])
    rows.append(['paper (full model, 100 kFLOPS)', '78', '78', '50', '200', f'{200 / 78:.2f}'])
    print()
    print(fmt_table(['Table 2: rates [Hz]', '(a) terms', '(a) torque', '(b) terms',
                     '(b) torque', '(b)/(a)'], rows,
                    title='Table 2. Evaluation rates: (a) full model every iteration; (b) A, B, '
                          'C, g once per four torque computations.'))  # fmt: skip
    print(
        f'  (a) = 1 / t(torque); (b) torque = 1 / (t(terms) / 4 + t(servo)); t(servo) numpy '
        f'{us(t_servo_np)} us, numba {us(t_servo_nb)} us, numba batched '
        f'{us(t_servo_nbb)} us/state'
    )
    print(
        f'  t(terms) single: full {us(med("terms.full.single"))} us, abbreviated '
        f'{us(med("terms.abbreviated.single"))} us; batched full '
        f'{us(med("terms.full.batch"))}, abbreviated {us(med("terms.abbreviated.batch"))}'
        ' us/state'
    )
    print(
        f'  flops model: counts torque / terms / eq. (1) = full '
        f'{counts["full"]["torque"]["total"]} / {counts["full"]["terms"]["total"]} / '
        f'{counts["full"]["eq1"]["total"]}, abbreviated '
        f'{counts["abbreviated"]["torque"]["total"]} / '
        f'{counts["abbreviated"]["terms"]["total"]} / {counts["abbreviated"]["eq1"]["total"]}'
        f'; dense servo {dense_servo["total"]}; paper 1e5/1165 = {1e5 / 1165:.0f} Hz vs '
        'printed 78 Hz'
    )
    report['table2'] = table2
    report['dense_servo_counts'] = dense_servo

    elapsed = time.perf_counter() - t_start
    print(
        f'\nTimings are medians of {rounds} interleaved rounds (IQR = interquartile range / '
        'median) on a shared, noisy machine; compare ratios within this run only. '
        f'Measured {t_run:.0f} s, total {elapsed:.0f} s.'
    )
    report['elapsed_s'] = elapsed

    OUT.mkdir(parents=True, exist_ok=True)
    stem = 'dynamics_quick' if args.quick else 'dynamics'
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1))
    plot(bench, OUT / f'{stem}.png', n_batch, rounds)
    print(f'Wrote {OUT / (stem + ".json")} and {OUT / (stem + ".png")}')


def plot(bench: Bench, path, n_batch, rounds):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    groups = [
        ('torque\nsingle', 'torque.{}.single'),
        (f'torque\nbatch/state\n(N={n_batch})', 'torque.{}.batch'),
        ('A(q)\nsingle', 'A.{}.single'),
        ('A(q)\nbatch/state', 'A.{}.batch'),
    ]
    series = [
        ('rne', 'RNE (project)'),
        ('full', 'full explicit'),
        ('abbreviated', 'abbreviated explicit'),
        ('pin', 'Pinocchio (python)'),
    ]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5), width_ratios=[3, 1.3])
    width = 0.2
    for s, (key, label) in enumerate(series):
        xs, ys, lo, hi = [], [], [], []
        for g, (_, pattern) in enumerate(groups):
            name = pattern.format(key)
            if key == 'pin' and 'batch' in name:
                name = name.replace('batch', 'loop')
            if name not in bench.samples:
                continue
            st = bench.stats(name)
            xs.append(g + (s - 1.5) * width)
            ys.append(st['median_s'] * 1e6)
            lo.append((st['median_s'] - st['p25_s']) * 1e6)
            hi.append((st['p75_s'] - st['median_s']) * 1e6)
        bars = ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, label=label)
        ax.bar_label(bars, fmt='%.2f', fontsize=7, padding=2)
    ax.set_xticks(range(len(groups)), [g for g, _ in groups])
    ax.set_yscale('log')
    ax.set_ylabel('time per evaluation [us] (log)')
    ax.set_title('PUMA 560 dynamics: time per evaluation')
    ax.legend(fontsize=8)
    names = [
        ('terms.full.single', 'terms full\nsingle'),
        ('terms.abbreviated.single', 'terms abbr.\nsingle'),
        ('servo.numpy.single', 'servo\nnumpy'),
        ('servo.numba.single', 'servo\nnumba'),
        ('servo.numba.batch', 'servo numba\nbatch/state'),
    ]
    vals = [bench.stats(n) for n, _ in names]
    bars = ax2.bar(range(len(names)), [v['median_s'] * 1e6 for v in vals], color='tab:gray')
    ax2.bar_label(bars, fmt='%.2f', fontsize=7, padding=2)
    ax2.set_xticks(range(len(names)), [lbl for _, lbl in names], fontsize=8)
    ax2.set_yscale('log')
    ax2.set_title('Table 2 pieces [us]')
    from matplotlib.ticker import FormatStrFormatter

    for a in (ax, ax2):
        a.yaxis.set_major_formatter(FormatStrFormatter('%g'))
        a.yaxis.set_minor_formatter(FormatStrFormatter(''))
    fig.suptitle(f'medians of {rounds} interleaved rounds (bars: IQR), shared machine',
                 fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == '__main__':
    main()
