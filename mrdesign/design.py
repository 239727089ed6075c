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
  the history monotone; otherwise Problem 1 is retried once with other solver settings, and if
  that does not help either, the run stops early with the best gains (status ``stopped_early``).
  ``design.rtol`` stops it when γ decreases by less than that (status ``converged``). Every
  retry and refusal is recorded in ``retries``.
* ``design.formulation: cyclic`` solves the same two steps with the paper's dense cyclic LMIs
  (one full P̃ of size 2 N_d M; slow, for small M and for checking the periodic form).
* The final γ is a *certificate*: an LMI (A) solution at γ_c slightly above the exact norm,
  checked by numpy eigenvalues (:func:`mrdesign.analysis.verify`).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .analysis import Verification, verify
from .errors import SolverError
from .lifting import lifted_norm
from .cyclic import cyclic_closed_loop
from .lmi import (SolveInfo, analysis_lmi, backend_for_solver, cyclic_analysis_lmi,
                  cyclic_problem1, initial_feedback, initial_observer, problem1)
from .periodic import DesignPlant, closed_loop, plant_from_spec
from .schedule import Schedule
from .spec import Spec
from .structure import check_well_posed

#: a proposal whose exact γ exceeds the previous γ by more than this (relative) is refused
ACCEPT_RTOL = 1e-7

#: solver settings for Problem 1, first try and retry. Problem 1's optimum is degenerate (a face
#: of optimal gains, the old gains on its boundary): with Clarabel's default regularisation
#: (1e-8) about two thirds of its solves on the paper's example end "AlmostSolved"; with 1e-7,
#: none do. Its primal residual then creeps along near 1e-8 for half the iterations; asking
#: for 1e-7 (its gains are only a proposal, verified by the exact norm) saves 30 % of the
#: solve. The default settings are the retry.
_PROBLEM1_SETTINGS = {"clarabel": ({"static_regularization_constant": 1e-7, "tol_feas": 1e-7},
                                   {}, {"equilibrate_enable": False},
                                   {"static_regularization_constant": 1e-6, "max_iter": 500}),
                      "cvxpy-clarabel": ({"static_regularization_constant": 1e-7}, {}),
                      "cvxpy-scs": ({}, {"eps": 1e-7})}

#: progress(i, i_max, γ_i) is called after each analysis step
Progress = Callable[[int, int, float], None]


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
    verification: Verification
    timings: dict[str, float] = field(default_factory=dict)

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

    def __init__(self, plant, E1k, E2k, backend, formulation: str = "periodic"):
        self.plant, self.E1k, self.E2k, self.be = plant, E1k, E2k, backend
        self.cyclic = formulation == "cyclic"
        self.counts: dict[str, Counter] = {"initial": Counter(), "analysis": Counter(),
                                           "problem1": Counter()}
        self.retries: list[dict] = []

    def note(self, kind: str, info: SolveInfo) -> None:
        self.counts[kind][info.status] += 1

    def norm(self, F, L) -> float:
        Acl, Bcl = closed_loop(self.plant, F, L)
        return lifted_norm(Acl, Bcl, self.E1k, self.E2k)

    def analysis(self, F, L, gamma_ref: float, i: int):
        """(γ_LMI, P) of the analysis LMI; an inaccurate solve is kept, a failed one raises."""
        if self.cyclic:
            g, P, info = cyclic_analysis_lmi(
                *cyclic_closed_loop(self.plant, F, L, self.E1k, self.E2k), gamma_ref,
                backend=self.be, what=f"cyclic analysis LMI, iteration {i}",
                allow_inaccurate=True)
        else:
            Acl, Bcl = closed_loop(self.plant, F, L)
            g, P, info = analysis_lmi(Acl, Bcl, self.E1k, self.E2k, gamma_ref, backend=self.be,
                                      what=f"analysis LMI (A), iteration {i}",
                                      allow_inaccurate=True)
        self.note("analysis", info)
        return g, P

    def propose(self, P, gamma: float, i: int):
        """Problem 1 with P^i, retried once; (F, L, γ, status) of an accepted proposal or None."""
        for attempt, settings in enumerate(_PROBLEM1_SETTINGS[self.be]):
            record = {"iteration": i, "attempt": attempt + 1, "gamma_previous": gamma}
            try:
                solve = cyclic_problem1 if self.cyclic else problem1
                Fn, Ln, _bound, info = solve(self.plant, self.E1k, self.E2k, P, gamma,
                                             backend=self.be, settings=settings,
                                             what=f"Problem 1, iteration {i}")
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
                return Fn, Ln, gn, info.status
            self.retries.append({**record, "outcome": "refused"})
        return None


def synthesize(spec: Spec, progress: Progress | None = None, iterations: int | None = None,
               backend: str | None = None) -> DesignResult:
    """Run Algorithm 1 on a validated spec.

    Raises SolverError when the initial gains or the first analysis cannot be computed.
    ``backend`` overrides the one of ``design.solver`` (see :data:`mrdesign.lmi.BACKENDS`).
    """
    t0 = time.perf_counter()
    opts = spec.design
    i_max = opts.iterations if iterations is None else iterations
    be = backend or backend_for_solver(opts.solver)
    plant, schedule, E1k, E2k = plant_from_spec(spec)
    check_well_posed(spec, plant)
    run = _Run(plant, E1k, E2k, be, opts.formulation)

    L, gamma_L, info = initial_observer(plant, be)
    run.note("initial", info)
    F, gamma_F, info = initial_feedback(plant, E1k, E2k, be)
    run.note("initial", info)
    t_init = time.perf_counter()

    gamma = run.norm(F, L)
    if not np.isfinite(gamma):
        raise SolverError("initial gains (Theorems 5.2, 5.3)", "unstable",
                          "the initial closed loop is not stable")
    gamma_lmi, P = run.analysis(F, L, gamma, 0)
    history, lmi_history = [gamma], [gamma_lmi]
    p1_statuses: list[str] = []
    if progress:
        progress(0, i_max, gamma)
    status, reason = "completed", f"ran all {i_max} iterations"
    for i in range(i_max):
        proposal = run.propose(P, gamma, i)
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
            p1_statuses.append(p1_status)
            status = "stopped_early"
            reason = f"iteration {i + 1}: {exc}; kept the best gains"
            break
        previous = gamma
        F, L, gamma, gamma_lmi, P = Fn, Ln, gn, gn_lmi, Pn
        history.append(gamma)
        lmi_history.append(gamma_lmi)
        p1_statuses.append(p1_status)
        if progress:
            progress(i + 1, i_max, gamma)
        if opts.rtol > 0 and previous - gamma <= opts.rtol * previous:
            status = "converged"
            reason = (f"relative decrease of γ {((previous - gamma) / previous):.2e} at "
                      f"iteration {i + 1} is below design.rtol = {opts.rtol:g}")
            break
    t_iter = time.perf_counter()

    ver = verify(plant, F, L, E1k, E2k, gamma_lmi=lmi_history[-1], backend=be)
    t_end = time.perf_counter()
    timings = {"initial_gains_s": t_init - t0, "iterations_s": t_iter - t_init,
               "verification_s": t_end - t_iter, "total_s": t_end - t0}
    return DesignResult(
        spec=spec, plant=plant, schedule=schedule, E1k=E1k, E2k=E2k, F=F, L=L, P=P,
        gamma_history=history, gamma_lmi_history=lmi_history, gamma_observer0=gamma_L,
        gamma_feedback0=gamma_F, status=status, stop_reason=reason,
        problem1_status=p1_statuses, solver_statuses={k: dict(v) for k, v in run.counts.items()},
        retries=run.retries, verification=ver, timings=timings)
