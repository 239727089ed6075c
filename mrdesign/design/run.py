"""One Algorithm 1 run's steps: the analysis of an iterate and Problem 1's proposal, each with
its retry ladder (other Clarabel options, a centred P, SCS last), and the counters that record
how every solve went.

Problem 1's optimum is degenerate (a face of optimal gains, the old gains on its boundary):
with Clarabel's default regularisation (1e-8) about two thirds of its solves on the paper's
example end "AlmostSolved"; with 1e-7 none do, and asking for feasibility to 1e-7 (its gains
are only a proposal, verified by the exact norm) saves 30 % of the solve
(``Settings.clarabel.problem1_options``). The solver tried last, when every attempt with the spec's own
solver failed, is a first-order method (``Settings.clarabel.fallback_backend``, SCS), robust where an
interior-point method stalls; its less accurate answers are safe here, since Problem 1's gains
are verified by the exact norm and the analysis P only feeds Problem 1. A Problem 1 solved to
optimality whose proposal is refused but within ``algorithm.settled_rtol`` of γ has converged for that P,
and the other solvers of the same problem are not tried.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.plant.cyclic import cyclic_closed_loop
from mrdesign.plant.lifting import lifted_gain_at, lifted_peak
from mrdesign.plant.periodic import closed_loop
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import (AnalysisMethod, Hints, analysis_lmi, certificate_lmi,
    cyclic_analysis_lmi)
from mrdesign.solvers.backends import SolveInfo
from mrdesign.solvers.conic import OPTIMAL, SolverCache
from mrdesign.lmi.problem1 import Problem1
from mrdesign.methods.problem1 import cyclic_problem1, problem1, problem1_attempts


class Run:
    """The state of one Algorithm 1 run: counters and the solves that record into them."""

    def __init__(self, plant, E1k, E2k, backend, formulation: str = "periodic",
                 fast: bool = True, settings: Settings = DEFAULTS):
        self.plant, self.E1k, self.E2k, self.be = plant, E1k, E2k, backend
        self.settings = settings
        self.cyclic = formulation == "cyclic"
        #: design.fast: Problem 1 by mrdesign.solvers.barrier first (from the analysis P, then a
        #: centred one; Clarabel if both fail), the
        #: analysis without its implied P_k ≽ μI cones
        self.fast = fast
        self.barrier = fast and backend == "clarabel" and not self.cyclic
        #: which method solved each analysis and each accepted Problem 1, and whether the
        #: line search beyond a proposal (:meth:`extrapolate`) extended it
        self.methods: dict[str, Counter] = {"analysis": Counter(), "problem1": Counter(),
                                            "line search": Counter()}
        self.pool = None            # a process pool for Problem 1's blocks, or None
        #: consecutive analyses the structured method failed (Clarabel solved them); at
        #: settings.algorithm.structured_give_up it is no longer tried in this run
        self.structured_failures = 0
        #: the form of the last structured analysis (analysis_lmi): the next tries it first
        self.structured_form: str | None = None
        #: the method of the last analysis (its SolveInfo.method)
        self.last_method: str | None = None
        #: one Clarabel solver for the run's analyses (``hints.reuse`` of
        #: :func:`mrdesign.methods.analysis.analysis_lmi`)
        self.analysis_solver = SolverCache()
        #: what Problem 1's barrier needs that does not depend on P (``cache`` of
        #: :func:`mrdesign.methods.problem1.problem1`)
        self.problem1_cache: dict = {}
        self.counts: dict[str, Counter] = {"initial": Counter(), "analysis": Counter(),
                                           "problem1": Counter()}
        self.retries: list[dict] = []
        #: the last analysis P: the reference of the next analysis' congruence-scaled remedy
        #: when Clarabel gives no point to start from (``hints.P_prev``)
        self.last_P: np.ndarray | None = None
        #: after a proposal of None: Problem 1 converged (solved, no decrease) at the analysis P
        self.converged = False
        #: Problem 1's own proposal (F, L, γ) when the line search extended it, else None: the
        #: iterate to fall back to when the extended one's analysis fails
        self.unextended = None
        #: the peak frequency of the last exact norm (:meth:`peak`): the next one's hint
        self.omega: float | None = None

    def note(self, kind: str, info: SolveInfo) -> None:
        self.counts[kind][info.status] += 1

    def norm(self, F, L) -> float:
        """The exact norm of the gains' loop (:meth:`peak`'s)."""
        return self._peak(F, L, None)[0]

    def peak(self, F, L, hint: float | None = None) -> tuple[float, float]:
        """(exact norm, peak frequency) of the gains' loop (:func:`lifted_peak`), the search
        starting also at ``hint`` (default: the last peak found, :attr:`omega`)."""
        return self._peak(F, L, hint)

    def _peak(self, F, L, hint):
        Acl, Bcl = closed_loop(self.plant, F, L)
        g, w = lifted_peak(Acl, Bcl, self.E1k, self.E2k,
                           hint=self.omega if hint is None else hint, settings=self.settings)
        if np.isfinite(w):
            self.omega = w
        return g, w

    def gain_at(self, F, L, omega: float) -> float:
        """A lower bound of the gains' exact norm: the gain at ω (:func:`lifted_gain_at`)."""
        Acl, Bcl = closed_loop(self.plant, F, L)
        return lifted_gain_at(Acl, Bcl, self.E1k, self.E2k, omega)

    def _analysis(self, F, L, gamma_ref: float, i: int, backend: str, options=None,
                  quick: bool | str = False):
        if self.cyclic:
            return cyclic_analysis_lmi(
                *cyclic_closed_loop(self.plant, F, L, self.E1k, self.E2k), gamma_ref,
                backend=backend, what=f"cyclic analysis LMI, iteration {i}",
                allow_inaccurate=True, options=options, settings=self.settings)
        hints = Hints(stable=self.fast and bool(np.isfinite(gamma_ref)),
                      structured=self.structured_failures < self.settings.algorithm.structured_give_up,
                      P_prev=self.last_P, structured_first=self.structured_form,
                      structured_only=quick, reuse=self.analysis_solver)
        return analysis_lmi(self.loop(F, L), gamma_ref, backend=backend,
                            what=f"analysis LMI (A), iteration {i}", allow_inaccurate=True,
                            options=options, hints=hints, settings=self.settings)

    def loop(self, F, L) -> Loop:
        """The closed loop of these gains."""
        return Loop(*closed_loop(self.plant, F, L), self.E1k, self.E2k)

    def analysis(self, F, L, gamma_ref: float, i: int, quick: bool | str = False):
        """(γ_LMI, P) of the analysis LMI; an inaccurate solve is kept. A failed one is
        retried with ``settings.clarabel.fallback_backend``; if that fails too, SolverError.
        ``quick``: when the structured method applies and its first form (``"all"``: each
        of its forms) fails, SolverError at once (no Clarabel, no fallback): the caller has
        another iterate to analyse."""
        fallback = self.settings.clarabel.fallback_backend
        try:
            g, P, info = self._analysis(F, L, gamma_ref, i, self.be, quick=quick)
        except SolverError as exc:
            self.counts["analysis"][exc.status] += 1
            if self.be == fallback or quick:
                raise
            record = {"iteration": i, "step": "analysis", "backend": self.be,
                      "status": exc.status}
            try:
                g, P, info = self._analysis(F, L, gamma_ref, i, fallback,
                                            self.settings.clarabel.fallback_options)
            except SolverError as exc2:
                self.counts["analysis"][exc2.status] += 1
                self.retries.append({**record, "outcome": f"failed, and with "
                                     f"{fallback}: {exc2.status}"})
                raise
            self.retries.append({**record, "outcome": f"solved with {fallback} "
                                 f"({info.status})"})
        self.note("analysis", info)
        self.last_method = info.method
        if not self.cyclic:
            self.last_P = P
        self.methods["analysis"][info.method if self.be == "clarabel" else self.be] += 1
        method = AnalysisMethod.named(info.method)
        if method is not None and method.structured:
            self.structured_failures = 0
            self.structured_form = method
        elif method is not None and method.after_structured:
            self.structured_failures += 1
        return g, P

    def centred_P(self, F, L, gamma: float):
        """A well-centred P for the current gains at γ (1 + ``settings.algorithm.centred_rtol``): the
        maximiser of the eigenvalue margin of (A) (:func:`certificate_lmi`), or None, also
        when its solve takes more than ``settings.algorithm.centred_time_limit_s`` (the dense LMI of a
        loop with 20 or more states can take minutes, and then often fails)."""
        if self.cyclic:
            return None
        try:
            P, t, _ = certificate_lmi(self.loop(F, L), gamma * (1 + self.settings.algorithm.centred_rtol),
                                      self.be,
                                      time_limit=self.settings.algorithm.centred_time_limit_s,
                                      settings=self.settings)
        except SolverError:
            return None
        return P if t > 0 else None

    def other_form_P(self, F, L, gamma: float, P):
        """The analysis P of the current gains in another form of the structured method
        (:func:`analysis_lmi`'s forms) than the one that gave ``P``, or None: its optimal
        face is wide, and the forms' points on it differ; a Problem 1 that fails from one can
        succeed from another. Tried with the barrier method, after every other attempt,
        when the structured method gave the analysis P."""
        last = AnalysisMethod.named(self.last_method)
        if self.cyclic or last is None or not last.structured:
            return None
        loop = self.loop(F, L)
        for form in self.settings.algorithm.other_forms:
            if form == self.last_method:
                continue
            try:
                _, Pn, info = analysis_lmi(loop, gamma, settings=self.settings,
                                           hints=Hints(stable=True, P_prev=P,
                                                       structured_first=form,
                                                       structured_only=True))
            except SolverError:
                continue
            if info.method == form:
                return Pn
        return None

    def _problem1(self, P, gamma: float, F, L, i: int, backend: str, options,
                  use_barrier: bool):
        """(F, L, info) of one Problem 1 solve for this P (the cyclic form's when the run is
        cyclic), from the current gains F, L."""
        what = f"Problem 1, iteration {i}"
        if self.cyclic:
            Fn, Ln, _, info = cyclic_problem1(self.plant, self.E1k, self.E2k, P, gamma,
                                              backend=backend, options=options, what=what,
                                              settings=self.settings)
            return Fn, Ln, info
        Fn, Ln, _, info = problem1(Problem1(self.plant, self.E1k, self.E2k, P, gamma, F, L),
                                   backend=backend, options=options, what=what,
                                   executor=self.pool, use_barrier=use_barrier,
                                   cache=self.problem1_cache, settings=self.settings)
        return Fn, Ln, info

    def extrapolate(self, F, L, Fn, Ln, gn: float, omega: float | None = None):
        """The line search beyond an accepted proposal: the gains F + t(Fn - F), L + t(Ln - L)
        for t = 2, 4, ... (``settings.algorithm.extrapolation_steps`` doublings at most) while their
        exact norm keeps falling. Problem 1's step stops where the analysis P stops
        certifying, which is often well short of where the norm stops falling; the structural
        zeros stay exact zeros (both gains have them). (F, L, γ) of the best.

        A step whose gain at the best gains' peak frequency (``omega`` for the proposal) is
        already not below their γ is refused without its exact norm: that gain is a lower
        bound of the norm, so the decision is the one the norm would give, at the cost of
        one complex solve instead of the norm's search."""
        best = (Fn, Ln, gn)
        self.unextended = None
        t = 1.0
        for _ in range(self.settings.algorithm.extrapolation_steps):
            t *= 2.0
            Ft, Lt = F + t * (Fn - F), L + t * (Ln - L)
            if (omega is not None and np.isfinite(omega)
                    and not self.gain_at(Ft, Lt, omega) < best[2]):
                break
            gt, omega_t = self.peak(Ft, Lt, hint=omega)
            if not gt < best[2]:
                break
            best, omega = (Ft, Lt, gt), omega_t
        if self.settings.algorithm.extrapolation_steps:
            self.methods["line search"]["extended" if best[2] < gn else "proposal"] += 1
        if best[2] < gn:
            self.unextended = (Fn, Ln, gn)
        return best

    def propose(self, P, gamma: float, i: int, F, L):
        """Problem 1 with P^i: by the barrier method when enabled (``design.fast``), first
        from P^i, then from a centred P (:meth:`centred_P`); then, if those fail or are
        refused, by Clarabel with each of its settings, then with a centred P, then with
        ``settings.clarabel.fallback_backend``, which is for solves that fail: it is skipped when an
        interior-point solve of the same P was refused only for not lowering γ (its less
        accurate answer would not do better); last, by the barrier method, from the analysis P
        of another form of the structured method (:meth:`other_form_P`), unless Problem 1
        converged at P^i. A solve the same as one made (no centred P: P^i instead) is not
        made again.
        (F, L, γ, status) of an accepted proposal, or None; then :attr:`converged` says
        whether Problem 1 solved from the analysis P and found no decrease (Algorithm 1 has
        converged) rather than every solve failing or being refused."""
        s = self.settings
        fallback = s.clarabel.fallback_backend
        attempts = problem1_attempts(self.be, self.barrier, s)
        Ps = {"analysis": P}
        settled = set()                 # the Ps whose Problem 1 is solved and gives no decrease
        refused = set()                 # the Ps with a refused interior-point proposal
        tried = set()                   # (backend, options, P, barrier) of the solves made
        for attempt, (backend, opts, which, use_barrier) in enumerate(attempts):
            if which == "other form" and "analysis" in settled:
                continue                # converged at the analysis P: nothing to remedy
            if which not in Ps:
                Ps[which] = (self.centred_P(F, L, gamma) if which == "centred"
                             else self.other_form_P(F, L, gamma, P))
            if Ps[which] is None:
                which = "analysis"
            # the same solve again (no centred P: the analysis one instead) gives the same
            key = (backend, repr(opts), which, use_barrier)
            if (which in settled or (backend == fallback and which in refused)
                    or key in tried):
                continue
            tried.add(key)
            record = {"iteration": i, "step": "problem1", "attempt": attempt + 1,
                      "backend": "barrier" if use_barrier else backend, "P": which,
                      "gamma_previous": gamma}
            try:
                Fn, Ln, info = self._problem1(Ps[which], gamma, F, L, i, backend, opts,
                                              use_barrier)
            except SolverError as exc:
                self.counts["problem1"][exc.status] += 1
                self.retries.append({**record, "problem1_status": exc.status,
                                     "outcome": "failed"})
                continue
            self.note("problem1", info)
            gn, omega = self.peak(Fn, Ln)
            record.update(problem1_status=info.status,
                          gamma_proposed=gn if np.isfinite(gn) else None)
            if gn <= gamma * (1 + s.algorithm.accept_rtol):
                if attempt:
                    self.retries.append({**record, "outcome": "accepted"})
                self.methods["problem1"][info.method if backend == "clarabel" else backend] += 1
                Fn, Ln, gn = self.extrapolate(F, L, Fn, Ln, gn, omega)
                return Fn, Ln, gn, info.status
            if info.status == OPTIMAL and gn <= gamma * (1 + s.algorithm.settled_rtol):
                settled.add(which)
                self.retries.append({**record, "outcome": "refused, converged"})
                continue
            refused.add(which)
            self.retries.append({**record, "outcome": "refused"})
        self.converged = "analysis" in settled
        return None
