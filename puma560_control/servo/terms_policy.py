"""
Which configuration terms a period uses (:class:`TermsPolicy`): the newest received ones,
checked once on arrival, while they are fresh; the local model's otherwise. No ROS.

The configuration node computes A, B, C, g (the paper's Table 2 decomposition: at a slower
rate than the servo) and, for Cartesian references, the task terms J, Lambda, D, E, Jbar in
the same message (:mod:`puma560_control.wire.task_terms`), trusted when their source (tool
offset, damping schedule) is this servo's. Terms stamped more than ``stale_after`` [s] from
the state (older, or ahead of it) are stale: the period evaluates the model here until fresh
ones return, and each stale episode is logged once with its return (:class:`Freshness`).
With ``local_model`` the period always evaluates them here.
"""

from __future__ import annotations

import numpy as np

from puma560_control.servo.validation import RejectionLog
from puma560_control.wire import task_terms as task_msg
from puma560_control.wire.terms_msg import DynamicsTerms, check_terms, parse, unpack_terms
from puma560_dynamics import ExplicitModel
from puma560_dynamics.operational import (
    SingularityThresholds,
    TaskTerms,
    task_terms,
)
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['Freshness', 'TermsPolicy', 'FLAP_S']

FLAP_S = 0.5  # [s] of state time: a stale episode after a shorter fresh spell is only counted


class Freshness:
    """
    Stale episodes of one stream of terms (``what``: 'dynamics_terms' or 'task_terms'):
    :meth:`fresh` says whether terms stamped ``stamp`` may be used at the state time t, and
    logs each stale episode once with its return (``log.warn``, ``log.info``). Episodes that
    follow a fresh spell shorter than :data:`FLAP_S` (terms flapping on a loaded machine)
    are only counted, and the count is reported with the next logged one. Each episode adds
    1 to ``stats[event_key]``.
    """

    def __init__(self, what: str, instead: str, log, stats: dict, event_key: str):
        self.what = what
        self.instead = instead  # what the servo does meanwhile (the log line)
        self.log = log
        self.stats = stats
        self.event_key = event_key
        self.stale = False
        self.logged = False
        self.unlogged = 0
        self.fresh_since: float | None = None

    def fresh(self, stamp: float | None, t: float, stale_after: float) -> bool:
        # terms stamped ahead of the state by more than the same margin are not trusted
        if stamp is not None and abs(t - stamp) <= stale_after:
            if self.stale:
                self.stale = False
                self.fresh_since = t
                if self.logged:
                    self.log.info(f'fresh {self.what} again: using them')
            return True
        if not self.stale:
            self.stale = True
            self.stats[self.event_key] += 1
            self.logged = self.fresh_since is None or t - self.fresh_since >= FLAP_S
            if self.logged:
                if stamp is None:
                    age = 'none received'
                elif stamp > t:
                    age = f'stamped {stamp - t:.3f} s ahead of the joint state'
                else:
                    age = f'{t - stamp:.3f} s old'
                flaps = (f' ({self.unlogged} short episodes since the last report)'
                         if self.unlogged else '')  # fmt: skip
                self.unlogged = 0
                self.log.warn(f'{self.what} stale ({age}): {self.instead}{flaps}')
            else:
                self.unlogged += 1
        return False


class TermsPolicy:
    """
    The received terms and the choice between them and the local model (module docstring).

    model: the local model (swapped by :meth:`set_model`); kin: the servo's tool kinematics;
    onset, max_damping: its damping schedule (received task terms must match it); local_model:
    always evaluate here; stale_after [s]; log: (info, warn, error); stats: the servo's
    counters; rejections: where refused terms are reported.

    Attributes read by the node and the tests: ``terms`` (the newest DynamicsTerms or None),
    ``task`` and ``task_stamp`` [s] (the newest task terms), ``local_model``, ``stale_after``.
    """

    def __init__(self, model: ExplicitModel, kin: ToolKinematics, onset: SingularityThresholds,
                 max_damping: float, local_model: bool, stale_after: float, log, stats: dict,
                 rejections: RejectionLog):  # fmt: skip
        self.model = model
        self.kin = kin
        self.onset = onset
        self.max_damping = max_damping
        self.local_model = bool(local_model)
        self.stale_after = float(stale_after)
        self.stats = stats
        self.rejections = rejections
        # what received task terms must have been computed for (their source blocks)
        self.source = task_msg.TaskSource.of(kin.tool, onset, max_damping).values()
        self.terms: DynamicsTerms | None = None
        self.task: TaskTerms | None = None
        self.task_stamp: float | None = None
        self._dyn = Freshness('dynamics_terms', 'evaluating the model locally until fresh '
                              'terms return', log, stats, 'stale_events')  # fmt: skip
        self._task = Freshness('task_terms', 'evaluating the task terms locally until fresh '
                               'ones return', log, stats, 'task_stale_events')  # fmt: skip

    # -- receipt -------------------------------------------------------------------------
    def accept_terms(self, msg) -> bool:
        """A dynamics_terms message (layout and values checked); False if rejected."""
        try:
            terms = unpack_terms(msg)
        except ValueError as exc:
            self._reject_terms(str(exc))
            return False
        return self._take(terms)

    def accept_terms_data(self, data: np.ndarray) -> bool:
        """The values of a dynamics_terms message in one of the expected layouts
        (:class:`terms_msg.TermsReader`; a fresh array, kept): checked; False if rejected."""
        try:
            terms = parse(data)
        except ValueError as exc:
            self._reject_terms(str(exc))
            return False
        return self._take(terms)

    def take_terms(self, terms: DynamicsTerms) -> bool:
        """Terms from a configuration node in this process: checked as a message would be
        (``terms.task``, if given, with its ``source``). False if rejected."""
        try:
            check_terms(terms.A, terms.B, terms.C, terms.g, terms.q, terms.stamp)
        except ValueError as exc:
            self._reject_terms(str(exc))
            return False
        if terms.task is not None:
            try:
                task_msg.check(terms.task, terms.stamp)
            except ValueError as exc:
                self.terms = terms
                self._reject_task(str(exc))
                return False
        return self._take(terms)

    def _take(self, terms: DynamicsTerms) -> bool:
        """Checked terms: the joint-space ones taken; the task ones only if computed for
        this servo's tool offset and damping schedule (their source)."""
        self.terms = terms
        if terms.task is None:
            return True
        why = ('task terms without their source (tool, damping schedule)'
               if terms.source is None
               else task_msg.source_mismatch(np.asarray(terms.source, dtype=float), self.source))
        if why is not None:
            self._reject_task(why)
            return False
        self.task, self.task_stamp = terms.task, terms.stamp
        return True

    def _reject_terms(self, reason: str) -> None:
        self.stats['rejected_terms'] += 1
        self.rejections.reject('dynamics_terms', reason, '; keeping the previous terms')

    def _reject_task(self, reason: str) -> None:
        self.stats['rejected_task_terms'] += 1
        self.rejections.reject('task_terms', reason, '; keeping the previous task terms')

    # -- the period's choice -----------------------------------------------------------
    def current(self, q: np.ndarray, t: float):
        """(A, B, C, g) for the period at state time t [s]: received and fresh, or the
        local model's at q (counted in ``local_evaluations``)."""
        if not self.local_model:
            tr = self.terms
            if self._dyn.fresh(None if tr is None else tr.stamp, t, self.stale_after):
                return tr.A, tr.B, tr.C, tr.g
        self.stats['local_evaluations'] += 1
        return self.model.terms(q)

    def current_task(self, q: np.ndarray, t: float) -> TaskTerms:
        """The task terms for the period: received and fresh, or evaluated here from the
        model's A(q) (counted in ``task_local_evaluations``). ValueError if the local
        evaluation fails (max_damping 0 at a singularity)."""
        if not self.local_model and self._task.fresh(self.task_stamp, t, self.stale_after):
            return self.task
        self.stats['task_local_evaluations'] += 1
        return self.local_task(self.model.A(q), q)

    def local_task(self, A: np.ndarray, q: np.ndarray) -> TaskTerms:
        """The task terms at q from A(q) (6, 6): this servo's kinematics and schedule."""
        return task_terms(self.kin, A, q, self.onset, self.max_damping)
