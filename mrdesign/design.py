"""Algorithm 1 (METHOD §8): initial gains, then alternate analysis (A) and Problem 1.

    L⁰ from Theorem 5.2, F⁰ from Theorem 5.3
    for i = 0 .. i_max-1:  (a) analysis of (F^i, L^i) → γ_i, P^i;  (b) Problem 1 with P^i
    γ_{i_max} = analysis of the last gains

How each step is made trustworthy:

* γ_i, the optimum of the analysis LMI, *is* the l2-induced norm of iterate i (Theorem 5.1 is
  necessary and sufficient). The interior-point value is accurate to about 1e-7 at best and
  solves of H∞ LMIs at their optimum often end "AlmostSolved", so the γ history records the
  norm computed exactly by lifting (METHOD §9, SLICOT AB13DD); the LMI solver's own value and
  status are kept alongside (``gamma_lmi_history``, ``solver_statuses``).
* The analysis LMI is still solved every iteration: its P^i is what Problem 1 needs. A P from
  an inaccurate solve may be used, because Problem 1 only *proposes* gains: a proposal is
  accepted only if its exact norm is not above γ_i by more than :data:`ACCEPT_RTOL`, which keeps
  the history monotone. A failed or refused Problem 1 is retried with other Clarabel settings,
  then with a well-centred P (the margin-maximising solution of (A) at γ_i (1 + 1e-5)), last
  with SCS (:data:`FALLBACK_BACKEND`); a failed analysis is retried with SCS. If nothing
  helps, the run stops early with the best gains (status ``stopped_early``).
  ``design.rtol`` stops it when γ decreases by less than that (status ``converged``). Every
  retry and refusal is recorded in ``retries``.
* Problem 1's M blocks share no variable once P is fixed and are solved as M small SDPs
  (:func:`mrdesign.lmi.problem1`), in worker processes for large problems
  (:func:`default_workers`).
* The problem is solved in balanced state coordinates (:mod:`mrdesign.scaling`), so the
  result does not depend on the units of the states; the gains are mapped back.
* ``design.formulation: cyclic`` solves the same two steps with the paper's dense cyclic LMIs
  (one full P̃ of size 2 N_d M; slow, for small M and for checking the periodic form).
* The final γ is a *certificate*: an LMI (A) solution at γ_c slightly above the exact norm,
  checked by numpy eigenvalues (:func:`mrdesign.analysis.verify`). When the last iterate has
  none, the run falls back to the last iterate that verifies (status ``stopped_early``).
"""

from __future__ import annotations

import os
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import ckernel
from .analysis import Verification, verify
from .blas import one_blas_thread
from .errors import SolverError
from .lifting import lifted_norm
from .cyclic import cyclic_closed_loop
from .conic import OPTIMAL, SolverCache
from .lmi import (SolveInfo, analysis_lmi, backend_for_solver, certificate_lmi,
                  cyclic_analysis_lmi, cyclic_problem1, initial_feedback, initial_observer, problem1)
from .periodic import DesignPlant, closed_loop, plant_from_spec
from .scaling import plant_scaling, scale_plant, unscale_gains, unscale_lyapunov
from .schedule import Schedule
from .spec import Spec
from .structure import check_well_posed

#: a proposal whose exact γ exceeds the previous γ by more than this (relative) is refused
ACCEPT_RTOL = 1e-7

#: a Problem 1 solved to optimality whose proposal is refused but within this of the previous
#: γ (relative) has found no decrease for that P: Algorithm 1 has converged there, and the
#: other solvers of the same problem are not tried (`paper-output`, session 12: seven
#: Clarabel settings and SCS, 60 s, all within 1e-4 or far worse)
SETTLED_RTOL = 1e-5

#: solver settings for Problem 1, first try and retry. Problem 1's optimum is degenerate (a face
#: of optimal gains, the old gains on its boundary): with Clarabel's default regularisation
#: (1e-8) about two thirds of its solves on the paper's example end "AlmostSolved"; with 1e-7,
#: none do. Its primal residual then creeps along near 1e-8 for half the iterations; asking
#: for 1e-7 (its gains are only a proposal, verified by the exact norm) saves 30 % of the
#: solve. The default settings and then more regularisation are the retries (the hold model
#: with irregular patterns, specs/patterns.yaml, needs 1e-5 now and then).
_PROBLEM1_SETTINGS = {"clarabel": ({"static_regularization_constant": 1e-7, "tol_feas": 1e-7},
                                   {}, {"equilibrate_enable": False},
                                   {"static_regularization_constant": 1e-6, "max_iter": 500},
                                   {"static_regularization_constant": 1e-5, "max_iter": 500}),
                      "cvxpy-clarabel": ({"static_regularization_constant": 1e-7}, {}),
                      "clarabel-expr": ({"static_regularization_constant": 1e-7, "tol_feas": 1e-7},
                                        {}),
                      "cvxpy-scs": ({}, {"eps": 1e-7})}

#: the solver tried last, when every attempt with the spec's own solver failed: a first-order
#: method, robust where an interior-point method stalls (its less accurate answers are safe
#: here: Problem 1's gains are verified by the exact norm, and the analysis P only feeds
#: Problem 1)
FALLBACK_BACKEND = "cvxpy-scs"
_FALLBACK_SETTINGS = {"eps": 1e-8, "max_iters": 50_000}

#: earlier iterates tried (1, 2, 4 iterations back) when the last one has no certificate
FALLBACK_TRIES = 3

#: seconds allowed for the certificate LMI solves of the final verification, fallbacks
#: included (the design's own analysis P is tried first, in numpy, at no cost): a large loop
#: whose γ has no certificate at any rung otherwise takes many minutes (n = 12, M = 12: > 15)
VERIFY_BUDGET_S = 120.0

#: after this many consecutive analyses in which the structured method failed (Clarabel
#: solved them), it is not tried again in the run: on the n = 12, M = 12 sweep case of
#: `make bench` it stalls every time, 2.1-2.4 s before Clarabel's 5.4 s
STRUCTURED_GIVE_UP = 2

#: the centred P of a retry is computed at γ (1 + CENTRED_RTOL): an interior point of (A)
CENTRED_RTOL = 1e-5

#: progress(i, i_max, γ_i) is called after each analysis step
Progress = Callable[[int, int, float], None]
#: phase(text) is called when a long step without iterations starts ("verifying", ...)
Phase = Callable[[str], None]


@dataclass
class DesignResult:
    """Everything Algorithm 1 produced, and its independent verification."""

    spec: Spec
    plant: DesignPlant
    schedule: Schedule
    E1k: np.ndarray
    E2k: np.ndarray
    F: np.ndarray
    L: np.ndarray
    P: np.ndarray                   # the analysis P_k of the final gains
    gamma_history: list[float]      # exact l2-induced norms γ_0 .. γ_i of the iterates
    gamma_lmi_history: list[float]  # the analysis LMI's own optimum for the same iterates
    gamma_observer0: float
    gamma_feedback0: float
    status: str                     # completed | converged | stopped_early
    stop_reason: str
    problem1_status: list[str]      # the Problem 1 status behind each accepted step
    solver_statuses: dict[str, dict[str, int]]
    retries: list[dict]
    #: how the analyses and the accepted Problem 1 steps were solved:
    #: {"analysis": {"clarabel": n}, "problem1": {"barrier": n, "clarabel": n}} (SCS fallbacks
    #: under their backend's name)
    methods: dict[str, dict[str, int]]
    verification: Verification
    timings: dict[str, float] = field(default_factory=dict)
    #: what Problem 1's barrier method ran on: "c" (:mod:`mrdesign.ckernel`; a batch it
    #: reports trouble on still runs in numpy) or "numpy"
    barrier_kernel: str = "numpy"

    @property
    def gamma(self) -> float:
        """The final γ: the LMI-certified bound γ_c (Theorem 5.1), or the exact norm when no
        certificate could be found (then ``ok`` is False)."""
        cert = self.verification.certificate
        return cert.gamma if cert.valid else self.gamma_history[-1]

    @property
    def iterations(self) -> int:
        return len(self.gamma_history) - 1

    @property
    def ok(self) -> bool:
        return self.verification.ok


class _Run:
    """The state of one Algorithm 1 run: counters and the solves that record into them."""

    def __init__(self, plant, E1k, E2k, backend, formulation: str = "periodic",
                 fast: bool = True):
        self.plant, self.E1k, self.E2k, self.be = plant, E1k, E2k, backend
        self.cyclic = formulation == "cyclic"
        #: design.fast: Problem 1 by mrdesign.barrier first (from the analysis P, then a
        #: centred one; Clarabel if both fail), the
        #: analysis without its implied P_k ≽ μI cones
        self.fast = fast
        self.barrier = fast and backend == "clarabel" and not self.cyclic
        #: which method solved each analysis and each accepted Problem 1
        self.methods: dict[str, Counter] = {"analysis": Counter(), "problem1": Counter()}
        self.pool = None            # a process pool for Problem 1's blocks, or None
        #: consecutive analyses the structured method failed (Clarabel solved them); at
        #: STRUCTURED_GIVE_UP it is no longer tried in this run
        self.structured_failures = 0
        #: one Clarabel solver for the run's analyses (lmi.analysis_lmi, ``reuse``)
        self.analysis_solver = SolverCache()
        #: what Problem 1's barrier needs that does not depend on P (lmi.problem1, ``cache``)
        self.problem1_cache: dict = {}
        self.counts: dict[str, Counter] = {"initial": Counter(), "analysis": Counter(),
                                           "problem1": Counter()}
        self.retries: list[dict] = []
        #: the last analysis P: the reference of the next analysis' congruence-scaled remedy
        #: when Clarabel gives no point to start from (lmi.analysis_lmi, ``P_prev``)
        self.last_P: np.ndarray | None = None

    def note(self, kind: str, info: SolveInfo) -> None:
        self.counts[kind][info.status] += 1

    def norm(self, F, L) -> float:
        Acl, Bcl = closed_loop(self.plant, F, L)
        return lifted_norm(Acl, Bcl, self.E1k, self.E2k)

    def _analysis(self, F, L, gamma_ref: float, i: int, backend: str, settings=None):
        if self.cyclic:
            return cyclic_analysis_lmi(
                *cyclic_closed_loop(self.plant, F, L, self.E1k, self.E2k), gamma_ref,
                backend=backend, what=f"cyclic analysis LMI, iteration {i}",
                allow_inaccurate=True, settings=settings)
        Acl, Bcl = closed_loop(self.plant, F, L)
        return analysis_lmi(Acl, Bcl, self.E1k, self.E2k, gamma_ref, backend=backend,
                            what=f"analysis LMI (A), iteration {i}", allow_inaccurate=True,
                            settings=settings, P_prev=self.last_P,
                            stable=self.fast and bool(np.isfinite(gamma_ref)),
                            structured=self.structured_failures < STRUCTURED_GIVE_UP,
                            reuse=self.analysis_solver)

    def analysis(self, F, L, gamma_ref: float, i: int):
        """(γ_LMI, P) of the analysis LMI; an inaccurate solve is kept. A failed one is
        retried with :data:`FALLBACK_BACKEND`; if that fails too, SolverError."""
        try:
            g, P, info = self._analysis(F, L, gamma_ref, i, self.be)
        except SolverError as exc:
            self.counts["analysis"][exc.status] += 1
            if self.be == FALLBACK_BACKEND:
                raise
            record = {"iteration": i, "step": "analysis", "backend": self.be,
                      "status": exc.status}
            try:
                g, P, info = self._analysis(F, L, gamma_ref, i, FALLBACK_BACKEND,
                                            _FALLBACK_SETTINGS)
            except SolverError as exc2:
                self.counts["analysis"][exc2.status] += 1
                self.retries.append({**record, "outcome": f"failed, and with "
                                     f"{FALLBACK_BACKEND}: {exc2.status}"})
                raise
            self.retries.append({**record, "outcome": f"solved with {FALLBACK_BACKEND} "
                                 f"({info.status})"})
        self.note("analysis", info)
        if not self.cyclic:
            self.last_P = P
        self.methods["analysis"][info.method if self.be == "clarabel" else self.be] += 1
        if info.method == "structured":
            self.structured_failures = 0
        elif info.method.startswith("clarabel after structured"):
            self.structured_failures += 1
        return g, P

    def centred_P(self, F, L, gamma: float):
        """A well-centred P for the current gains at γ (1 + :data:`CENTRED_RTOL`): the
        maximiser of the eigenvalue margin of (A) (:func:`certificate_lmi`), or None."""
        if self.cyclic:
            return None
        Acl, Bcl = closed_loop(self.plant, F, L)
        try:
            P, t, _ = certificate_lmi(Acl, Bcl, self.E1k, self.E2k,
                                      gamma * (1 + CENTRED_RTOL), self.be)
        except SolverError:
            return None
        return P if t > 0 else None

    def propose(self, P, gamma: float, i: int, F, L):
        """Problem 1 with P^i: by the barrier method when enabled (``design.fast``), first
        from P^i, then from a centred P (:meth:`centred_P`); then, if those fail or are
        refused, by Clarabel with each of its settings, then with a centred P, last with
        :data:`FALLBACK_BACKEND`, which is for solves that fail: it is skipped when an
        interior-point solve of the same P was refused only for not lowering γ (its less
        accurate answer would not do better; `paper-output`, session 12: 60 s for γ 7170).
        (F, L, γ, status) of an accepted proposal, or None."""
        settings = _PROBLEM1_SETTINGS[self.be]
        attempts = [(self.be, s, "analysis", False) for s in settings]
        attempts += [(self.be, s, "centred", False) for s in settings[:2]]
        if self.be != FALLBACK_BACKEND:
            attempts.append((FALLBACK_BACKEND, _FALLBACK_SETTINGS, "centred", False))
        if self.barrier:
            # the barrier method first; when the analysis P does not certify the old gains
            # strictly (Clarabel's feasibility tolerance), it cannot start, and the centred P
            # (which does, with a margin) is tried with it before Clarabel's Problem 1
            attempts[:0] = [(self.be, settings[0], "analysis", True),
                            (self.be, settings[0], "centred", True)]
        Ps = {"analysis": P}
        settled = set()                 # the Ps whose Problem 1 is solved and gives no decrease
        refused = set()                 # the Ps with a refused interior-point proposal
        for attempt, (backend, opts, which, use_barrier) in enumerate(attempts):
            if which not in Ps:
                Ps[which] = self.centred_P(F, L, gamma)
            if Ps[which] is None:
                which = "analysis"
            if which in settled or (backend == FALLBACK_BACKEND and which in refused):
                continue
            record = {"iteration": i, "step": "problem1", "attempt": attempt + 1,
                      "backend": "barrier" if use_barrier else backend, "P": which,
                      "gamma_previous": gamma}
            try:
                extra = {} if self.cyclic else {"F_old": F, "L_old": L, "executor": self.pool,
                                                "use_barrier": use_barrier,
                                                "cache": self.problem1_cache}
                solve = cyclic_problem1 if self.cyclic else problem1
                Fn, Ln, _bound, info = solve(self.plant, self.E1k, self.E2k, Ps[which], gamma,
                                             backend=backend, settings=opts,
                                             what=f"Problem 1, iteration {i}", **extra)
            except SolverError as exc:
                self.counts["problem1"][exc.status] += 1
                self.retries.append({**record, "problem1_status": exc.status,
                                     "outcome": "failed"})
                continue
            self.note("problem1", info)
            gn = self.norm(Fn, Ln)
            record.update(problem1_status=info.status,
                          gamma_proposed=gn if np.isfinite(gn) else None)
            if gn <= gamma * (1 + ACCEPT_RTOL):
                if attempt:
                    self.retries.append({**record, "outcome": "accepted"})
                self.methods["problem1"][info.method if backend == "clarabel" else backend] += 1
                return Fn, Ln, gn, info.status
            if info.status == OPTIMAL and gn <= gamma * (1 + SETTLED_RTOL):
                settled.add(which)
                self.retries.append({**record, "outcome": "refused, converged"})
                continue
            refused.add(which)
            self.retries.append({**record, "outcome": "refused"})
        return None


#: Problem 1 is solved in worker processes when M·N_d is at least this (below, starting the
#: workers costs more than it saves: about 1 s against 0.035 s per iteration on the paper)
PARALLEL_MIN_SIZE = 100


def default_workers(M: int, N_d: int, fast: bool = False) -> int:
    """Worker processes for Problem 1's blocks: the CPUs for large problems, else 1; always
    1 with the barrier method (``fast``), which solves all blocks in one batched computation
    here faster than a pool can start (m60-n6: 0.1 s per iteration)."""
    if fast:
        return 1
    return max(1, min(os.cpu_count() or 1, M)) if M * N_d >= PARALLEL_MIN_SIZE else 1


def synthesize(spec: Spec, progress: Progress | None = None, iterations: int | None = None,
               backend: str | None = None, workers: int | str = 1,
               phase: Phase | None = None) -> DesignResult:
    """Run Algorithm 1 on a validated spec.

    Raises SolverError when the initial gains or the first analysis cannot be computed.
    ``backend`` overrides the one of ``design.solver`` (see :data:`mrdesign.lmi.BACKENDS`).
    ``workers`` processes solve Problem 1's independent blocks: 1 (default) in this process,
    ``"auto"`` for :func:`default_workers` (what ``mrdesign synth`` uses). The result does
    not depend on it. Workers are *spawned*: a script that asks for them must guard its
    entry point with ``if __name__ == "__main__":``. ``progress(i, i_max, γ_i)`` is called
    after each iteration, ``phase(text)`` when the verification of the final gains starts
    ("verifying"; "verifying iteration j" when it steps back): on large loops it can take
    longer than the iterations.
    """
    plant = plant_from_spec(spec)[0]
    fast = (spec.design.fast and (backend or backend_for_solver(spec.design.solver)) == "clarabel"
            and spec.design.formulation == "periodic")
    n = (default_workers(plant.M, plant.N_d, fast) if workers == "auto"
         else max(1, int(workers)))
    with one_blas_thread():
        if n == 1 or spec.design.formulation == "cyclic":
            return _synthesize(spec, progress, iterations, backend, None, 1, phase)
        return _synthesize_pool(spec, progress, iterations, backend, n, phase)


def _synthesize_pool(spec, progress, iterations, backend, n: int, phase=None) -> DesignResult:
    import multiprocessing

    # spawn, not fork: the parent may hold solver or BLAS threads
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                             initializer=one_blas_thread) as pool:
        return _synthesize(spec, progress, iterations, backend, pool, n, phase)


def _synthesize(spec, progress, iterations, backend, pool, n_workers,
                phase=None) -> DesignResult:
    t0 = time.perf_counter()
    opts = spec.design
    i_max = opts.iterations if iterations is None else iterations
    be = backend or backend_for_solver(opts.solver)
    plant, schedule, E1k, E2k = plant_from_spec(spec)
    check_well_posed(spec, plant)
    # solve in balanced state coordinates x = D x_b (mrdesign.scaling)
    d = plant_scaling(plant, E1k)
    plant_b, E1k_b = scale_plant(plant, E1k, d)
    run = _Run(plant_b, E1k_b, E2k, be, opts.formulation, opts.fast)
    run.pool = pool

    L, gamma_L, info = initial_observer(plant_b, be)
    run.note("initial", info)
    F, gamma_F, info = initial_feedback(plant_b, E1k_b, E2k, be)
    run.note("initial", info)
    t_init = time.perf_counter()

    gamma = run.norm(F, L)
    if not np.isfinite(gamma):
        raise SolverError("initial gains (Theorems 5.2, 5.3)", "unstable",
                          "the initial closed loop is not stable")
    gamma_lmi, P = run.analysis(F, L, gamma, 0)
    history, lmi_history = [gamma], [gamma_lmi]
    iterates = [(F, L, P)]          # iterate i's gains and P, for falling back at the end
    p1_statuses: list[str] = []
    if progress:
        progress(0, i_max, gamma)
    status, reason = "completed", f"ran all {i_max} iterations"
    for i in range(i_max):
        proposal = run.propose(P, gamma, i, F, L)
        if proposal is None:
            status = "stopped_early"
            reason = (f"iteration {i}: Problem 1 proposed no gains with γ below "
                      f"{gamma:.6g} (see solver.retries); kept the best gains")
            break
        Fn, Ln, gn, p1_status = proposal
        try:
            gn_lmi, Pn = run.analysis(Fn, Ln, gn, i + 1)
        except SolverError as exc:
            # the new gains are good (their norm is known) but give no P to continue with
            F, L = Fn, Ln
            history.append(gn)
            lmi_history.append(float("nan"))
            iterates.append((F, L, P))
            p1_statuses.append(p1_status)
            status = "stopped_early"
            reason = f"iteration {i + 1}: {exc}; kept the best gains"
            break
        previous = gamma
        F, L, gamma, gamma_lmi, P = Fn, Ln, gn, gn_lmi, Pn
        history.append(gamma)
        lmi_history.append(gamma_lmi)
        iterates.append((F, L, P))
        p1_statuses.append(p1_status)
        if progress:
            progress(i + 1, i_max, gamma)
        if opts.rtol > 0 and previous - gamma <= opts.rtol * previous:
            status = "converged"
            reason = (f"relative decrease of γ {((previous - gamma) / previous):.2e} at "
                      f"iteration {i + 1} is below design.rtol = {opts.rtol:g}")
            break
    t_iter = time.perf_counter()
    deadline = t_iter + VERIFY_BUDGET_S

    def final(j):
        Fj, Lj = unscale_gains(iterates[j][0], iterates[j][1], d)
        Pj = iterates[j][2]
        Pj = unscale_lyapunov(Pj, np.tile(d, 2 if Pj.ndim == 3 else 2 * plant.M))
        return Fj, Lj, Pj, verify(plant, Fj, Lj, E1k, E2k, gamma_lmi=lmi_history[j], backend=be,
                                  P_hint=Pj if Pj.ndim == 3 else None, deadline=deadline)

    last = len(iterates) - 1
    if phase:
        phase("verifying")
    F, L, P, ver = final(last)
    if not ver.ok and ver.stability.stable and last > 0:
        # keep the best *verified* gains: step back through the iterates (1, 2, 4
        # iterations back) to the last one whose certificate verifies
        why = (f"no certificate verifies within {ver.rtol:g} of the exact norm "
               f"{ver.lifted_hinf_norm:.6g} (certificate: {ver.certificate.status})")
        back, tries = 1, 0
        while last - back >= 0 and tries < FALLBACK_TRIES:
            tries += 1
            j = last - back
            if phase:
                phase(f"verifying iteration {j}")
            cand = final(j)
            if cand[3].ok:
                F, L, P, ver = cand
                del history[j + 1:], lmi_history[j + 1:], p1_statuses[j:]
                status = "stopped_early"
                reason = (f"the gains of iteration {last} ({reason}) could not be certified: "
                          f"{why}; reverted to iteration {j}, whose certificate verifies")
                break
            back *= 2
    t_end = time.perf_counter()
    timings = {"initial_gains_s": t_init - t0, "iterations_s": t_iter - t_init,
               "verification_s": t_end - t_iter, "total_s": t_end - t0,
               "workers": n_workers}
    return DesignResult(
        spec=spec, plant=plant, schedule=schedule, E1k=E1k, E2k=E2k, F=F, L=L, P=P,
        gamma_history=history, gamma_lmi_history=lmi_history, gamma_observer0=gamma_L,
        gamma_feedback0=gamma_F, status=status, stop_reason=reason,
        problem1_status=p1_statuses, solver_statuses={k: dict(v) for k, v in run.counts.items()},
        retries=run.retries, methods={k: dict(v) for k, v in run.methods.items()},
        verification=ver,
        timings=timings, barrier_kernel=ckernel.name())
