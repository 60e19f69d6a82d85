"""
The compiled values check of dynamics_terms (puma560_control.wire.terms_check) against the
Python checks it stands in for (terms_msg.check_terms, task_terms.check, the source's
finiteness): on random valid messages both accept; on each class of bad message the
compiled test refuses and parse raises the Python checks' reason, word for word; near the
margins (A or Lambda almost singular or almost asymmetric, J Jbar almost 1e-6 from I) the
compiled test never accepts what the Python checks refuse, and what it refuses but they
accept is accepted by parse. No ROS.

Seeds are fixed. The near-singular matrices have a scaled smallest eigenvalue from -1e-8 to
1e-8 (LAPACK's Cholesky decides near 5e-15: both verdicts are drawn), the near-asymmetric
ones differ from their transpose by (1 +- 1e-3) x the 1e-9 tolerance.
"""

import numpy as np
import pytest

from puma560_control.wire import task_terms as task_msg
from puma560_control.wire.blocks import split
from puma560_control.wire.terms_check import PD_MARGIN, terms_ok
from puma560_control.wire.terms_msg import LAYOUT, TASK_LAYOUT, check_terms, parse, terms_data
from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import DAMPING_ONSET, MAX_DAMPING, task_terms
from puma560_dynamics.tool_kinematics import ToolKinematics

MODEL = ExplicitModel('full', 'table_a3')
KIN = ToolKinematics()
SOURCE = task_msg.TaskSource.of(KIN.tool, DAMPING_ONSET, MAX_DAMPING)
Q0 = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
STRIDE = {label: (stride, size) for label, size, stride in TASK_LAYOUT}


def message(q, task=True, stamp=3.25):
    A, B, C, g = MODEL.terms(q)
    tt = task_terms(KIN, A, q, DAMPING_ONSET, MAX_DAMPING) if task else None
    return terms_data(A, B, C, g, q, stamp, tt, SOURCE if task else None)


def python_reason(data):
    """The Python checks alone, as parse ran them before the compiled test: None if they
    accept ``data``, else their message."""
    parts = split(data, TASK_LAYOUT if data.shape == (429,) else LAYOUT)
    stamp = float(parts['stamp'][0])
    try:
        check_terms(parts['A'].reshape(6, 6), parts['B'].reshape(6, 15),
                    parts['C'].reshape(6, 6), parts['g'], parts['q'], stamp)  # fmt: skip
        if data.shape == (429,):
            tt, source = task_msg.from_data(data[175:], parts['q'])
            task_msg.check(tt, stamp)
            if not np.isfinite(source).all():
                raise ValueError('the task terms source (tool, damping_onset, max_damping) '
                                 'contains NaN or infinite values')
    except ValueError as exc:
        return str(exc)
    return None


def parse_reason(data):
    try:
        parse(data.copy())
    except ValueError as exc:
        return str(exc)
    return None


def block(data, label):
    at, n = STRIDE[label]
    return data[at:at + n]


def random_configurations(rng, n):
    """n configurations over the joints' ranges, a third of them near a singularity (wrist
    q5 ~ 0, elbow stretched, wrist centre over the shoulder), where the damping is on."""
    q = rng.uniform(-np.pi, np.pi, (n, 6)) * [0.8, 0.6, 0.7, 0.9, 0.5, 0.9]
    near = rng.integers(0, 4, n)
    q[near == 1, 4] = rng.normal(0.0, 0.05, (near == 1).sum())
    q[near == 2, 2] = np.pi / 2 + rng.normal(0.0, 0.03, (near == 2).sum())
    return q


def test_random_valid_messages_pass_both_checks():
    """Valid messages (both layouts, damping on and off) pass the compiled test itself, so
    parse skips the Python checks for them, and the Python checks accept them too."""
    rng = np.random.default_rng(17)
    damped = 0
    for q in random_configurations(rng, 300):
        for task in (False, True):
            data = message(q, task)
            assert terms_ok(data), (q, task)
            assert python_reason(data) is None
            assert parse_reason(data) is None
            damped += task and block(data, 'damping')[0] > 0.0
    assert damped >= 20  # the damped branch (no J Jbar test) was drawn too


def _set(label, k, value):
    def mutate(d):
        block(d, label)[k] = value

    return mutate


def _add(label, k, value):
    def mutate(d):
        block(d, label)[k] += value

    return mutate


def _indefinite(label):
    """The block made symmetric indefinite: one eigenvalue flipped negative."""

    def mutate(d):
        M = block(d, label).reshape(6, 6)
        w, V = np.linalg.eigh(M)
        w[0] = -0.5 * w[0]
        M[:] = (V * w) @ V.T
        M[:] = 0.5 * (M + M.T)

    return mutate


BAD = ([(f'NaN in {label}', _set(label, n // 2, np.nan), f'{label} contains NaN')
        for label, n, _ in TASK_LAYOUT
        if label not in ('stamp', 'damping', 'tool', 'damping_onset', 'max_damping')]
       + [(f'inf in {label}', _set(label, 0, -np.inf), 'source')
          for label in ('tool', 'damping_onset', 'max_damping')]
       + [('NaN stamp', _set('stamp', 0, np.nan), 'stamp must be finite'),
          ('NaN damping', _set('damping', 0, np.nan), 'damping must be finite'),
          ('A not symmetric', _add('A', 1, 1e-3), 'A is not symmetric'),
          ('A indefinite', _indefinite('A'), 'A is not positive definite'),
          ('A negative diagonal', _set('A', 0, -1.0), 'A is not'),
          ('Lambda not symmetric', _add('Lambda', 6 * 4 + 1, 1e-3), 'Lambda is not symmetric'),
          ('Lambda indefinite', _indefinite('Lambda'), 'Lambda is not positive definite'),
          ('damping < 0', _set('damping', 0, -1e-300), 'damping must be finite and >= 0'),
          ('measures < 0', _set('measures', 2, -1e-9), 'measures must be >= 0'),
          ('J Jbar != I', _add('Jbar', 7, 2e-6), 'J Jbar differs from I')])  # fmt: skip


@pytest.mark.parametrize('what, mutate, words', BAD, ids=[b[0] for b in BAD])
def test_bad_messages_refused_with_the_python_reason(what, mutate, words):
    data = message(Q0)
    assert block(data, 'damping')[0] == 0.0  # so the J Jbar test applies
    mutate(data)
    assert not terms_ok(data)
    reason = python_reason(data)
    assert reason is not None and words in reason
    assert parse_reason(data) == reason
    if (data[:175] != message(Q0)[:175]).any():  # a joint-space block: refused alike there
        joint = data[:175].copy()
        assert not terms_ok(joint)
        assert parse_reason(joint) == python_reason(joint) is not None


def _scaled_spd(rng, lam_min, n=6):
    """A symmetric 6 x 6 with a unit-ish diagonal scaling, smallest eigenvalue of its
    diagonally scaled form about ``lam_min``, then rescaled by random diagonal factors."""
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    w = np.concatenate([[lam_min], rng.uniform(0.2, 2.0, n - 1)])
    H = (V * w) @ V.T
    H = 0.5 * (H + H.T)
    s = 10.0 ** rng.uniform(-3, 3, n)
    return (H * s).T * s


@pytest.mark.parametrize('label', ['A', 'Lambda'])
def test_near_singular_never_more_permissive(label):
    """Near-singular A or Lambda (random, both sides of LAPACK's verdict): whenever the
    compiled test accepts, np.linalg.cholesky and the Python checks do; what it refuses
    and they accept, parse accepts (their verdict)."""
    rng = np.random.default_rng(560)
    base = message(Q0)
    verdicts = {(True, True): 0, (False, True): 0, (False, False): 0}
    for _ in range(3000):
        lam = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-17, -8)
        data = base.copy()
        block(data, label)[:] = _scaled_spd(rng, lam).ravel()
        compiled, reason = terms_ok(data), python_reason(data)
        assert not (compiled and reason is not None), (lam, reason)
        verdicts[(bool(compiled), reason is None)] += 1
        assert parse_reason(data) == reason
    # both verdicts of each were drawn: the margin is tested from both sides
    assert min(verdicts.values()) >= 100, verdicts


def test_scaled_margin_is_what_the_docstring_says():
    """A scaled smallest eigenvalue well above PD_MARGIN passes, well below it does not
    (LAPACK still accepts those: the Python checks then decide)."""
    rng = np.random.default_rng(3)
    for lam, ok in ((100 * PD_MARGIN, True), (0.01 * PD_MARGIN, False)):
        for _ in range(50):
            data = message(Q0)
            block(data, 'A')[:] = _scaled_spd(rng, lam).ravel()
            assert bool(terms_ok(data)) is ok
            assert python_reason(data) is None and parse_reason(data) is None


@pytest.mark.parametrize('label', ['A', 'Lambda'])
def test_near_asymmetric_never_more_permissive(label):
    """An off-diagonal pair differing by (1 +- 1e-3) x the tolerance: the same verdict."""
    rng = np.random.default_rng(9)
    base = message(Q0)
    refused = 0
    for _ in range(400):
        data = base.copy()
        M = block(data, label).reshape(6, 6)
        i, j = rng.choice(6, 2, replace=False)
        tol = 1e-9 * max(1.0, np.abs(M).max())
        M[i, j] = M[j, i] + rng.choice([-1.0, 1.0]) * tol * (1.0 + rng.uniform(-1e-3, 1e-3))
        reason = python_reason(data)
        assert bool(terms_ok(data)) == (reason is None)  # the same operations
        assert parse_reason(data) == reason
        refused += reason is not None
    assert 50 <= refused <= 350  # both sides drawn


def test_j_jbar_margin_never_more_permissive():
    """Jbar perturbed so that J Jbar is about 1e-6 from I (damping 0): whenever the
    compiled test accepts, the Python check does."""
    rng = np.random.default_rng(1986)
    base = message(Q0)
    J = block(base, 'J').reshape(6, 6)
    Jinv = np.linalg.inv(J)
    verdicts = {(True, True): 0, (False, True): 0, (False, False): 0}
    for _ in range(2000):
        data = base.copy()
        i, j = rng.integers(0, 6, 2)
        E = np.zeros((6, 6))
        E[i, j] = rng.choice([-1.0, 1.0]) * 1e-6 * (1.0 + rng.uniform(-1e-4, 1e-4))
        if rng.uniform() < 0.3:
            E[i, j] *= 0.5  # well inside
        block(data, 'Jbar')[:] = (Jinv @ (np.eye(6) + E)).ravel()
        compiled, reason = terms_ok(data), python_reason(data)
        assert not (compiled and reason is not None), reason
        verdicts[(bool(compiled), reason is None)] += 1
        assert parse_reason(data) == reason
    assert verdicts[(True, True)] >= 100 and verdicts[(False, False)] >= 100, verdicts


def test_not_float64_goes_the_python_way():
    data = message(Q0).astype(np.float32)
    assert parse_reason(data) is None


@pytest.mark.parametrize('label', ['A', 'Lambda'])
def test_pd_on_one_triangle_only_is_refused(label):
    """Asymmetric within the 1e-9 tolerance (a large diagonal, a small 2 x 2 corner),
    positive definite as read from one triangle only: numpy's Cholesky reads the lower one;
    the compiled test, certifying both, refuses either way, and parse gives the Python
    verdict."""
    for lower, upper in ((0.5e-6, 1.2e-6), (1.2e-6, 0.5e-6)):
        data = message(Q0)
        M = np.eye(6)
        M[0, 0] = 1000.0  # the symmetry tolerance: 1e-6
        M[4, 4] = M[5, 5] = 1e-6
        M[5, 4], M[4, 5] = lower, upper
        block(data, label)[:] = M.ravel()
        assert not terms_ok(data)
        reason = python_reason(data)
        assert (reason is None) == (lower < upper)  # the lower triangle is PD
        assert parse_reason(data) == reason


def test_source_mismatch_same_verdicts_with_its_equal_bytes_shortcut():
    """Equal bytes answer at once; rounding (1e-13, -0.0 for 0.0) is still the same source;
    beyond 1e-12 the reason names the block."""
    own = SOURCE.values()
    assert task_msg.source_mismatch(own.copy(), own) is None
    rounded = own + 1e-13
    rounded[own == 0.0] = -0.0
    assert rounded.tobytes() != own.tobytes()
    assert task_msg.source_mismatch(rounded, own) is None
    for k, words in ((3, 'tool frame'), (13, 'damping schedule'), (15, 'damping schedule')):
        other = own.copy()
        other[k] += 1e-9
        assert words in task_msg.source_mismatch(other, own)
    parsed = parse(message(Q0)).source
    assert parsed.shape == (16,) and task_msg.source_mismatch(parsed, own) is None
