"""Algorithm 1 (METHOD §8): initial gains, then alternate analysis (A) and Problem 1.

    L⁰ from Theorem 5.2, F⁰ from Theorem 5.3
    for i = 0 .. i_max-1:  (a) analysis of (F^i, L^i) → γ_i, P^i;  (b) Problem 1 with P^i
    γ_{i_max} = analysis of the last gains

Problem 1 only proposes gains; the analysis of the proposal is step (a) of the next iteration,
an accurate solve (anything else is an error). A proposal is accepted when its verified γ is not
above the previous one by more than :data:`ACCEPT_RTOL` (solver accuracy), which keeps the γ
history monotone. An inaccurate Problem 1 solve is recorded and retried once with stronger
regularisation; a proposal that still does not verify ends the run early with the best gains
(status ``stalled``), as does the optional ``design.rtol`` rule (status ``converged``).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .analysis import Verification, verify
from .lmi import AnalysisLMI, Problem1, SolveInfo, initial_feedback, initial_observer
from .periodic import DesignPlant, closed_loop, plant_from_spec
from .schedule import Schedule
from .spec import Spec

#: a proposal whose verified γ exceeds the previous γ by more than this (relative) is refused
ACCEPT_RTOL = 1e-7

#: solver options for Problem 1, first try and retry. Problem 1's optimum is degenerate (a face
#: of optimal gains, the old gains on its boundary): with Clarabel's default regularisation
#: (1e-8) about two thirds of its solves on the paper's example end "AlmostSolved"; with 1e-7,
#: none do. The default is the retry.
_PROBLEM1_OPTIONS = {"CLARABEL": ({"static_regularization_constant": 1e-7}, {}),
                     "SCS": ({}, {"eps": 1e-7})}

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
    P: np.ndarray
    gamma: float
    gamma_history: list[float]
    gamma_observer0: float
    gamma_feedback0: float
    status: str                     # completed | converged | stalled
    stop_reason: str
    problem1_status: list[str]      # one per Problem 1 solve that produced the accepted step
    solver_statuses: dict[str, dict[str, int]]
    retries: list[dict]
    verification: Verification
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        return len(self.gamma_history) - 1

    @property
    def ok(self) -> bool:
        return self.verification.ok


def synthesize(spec: Spec, progress: Progress | None = None,
               iterations: int | None = None) -> DesignResult:
    """Run Algorithm 1 on a validated spec; raises SolverError when an SDP fails."""
    t0 = time.perf_counter()
    opts = spec.design
    i_max = opts.iterations if iterations is None else iterations
    solver = opts.solver
    plant, schedule, E1k, E2k = plant_from_spec(spec)
    counts: dict[str, Counter] = {"initial": Counter(), "analysis": Counter(),
                                  "problem1": Counter()}

    def note(kind: str, info: SolveInfo) -> None:
        counts[kind][info.status] += 1

    L, gamma_L, info = initial_observer(plant, solver)
    note("initial", info)
    F, gamma_F, info = initial_feedback(plant, E1k, E2k, solver)
    note("initial", info)
    t_init = time.perf_counter()

    analysis = AnalysisLMI(E1k, E2k, solver=solver)
    problem1 = Problem1(plant, E1k, E2k, solver=solver)
    t_build = time.perf_counter()

    Acl, Bcl = closed_loop(plant, F, L)
    gamma, P, info = analysis.solve(Acl, Bcl, what="analysis LMI (A), iteration 0")
    note("analysis", info)
    ref = gamma  # the γ_ref of the margin P was computed with
    history = [gamma]
    p1_statuses: list[str] = []
    retries: list[dict] = []
    if progress:
        progress(0, i_max, gamma)
    status, reason = "completed", f"ran all {i_max} iterations"
    for i in range(i_max):
        accepted = None
        for attempt, extra in enumerate(_PROBLEM1_OPTIONS[solver]):
            Fn, Ln, _bound, info = problem1.solve(P, ref, what=f"Problem 1, iteration {i}",
                                                  **extra)
            note("problem1", info)
            Acl, Bcl = closed_loop(plant, Fn, Ln)
            gn, Pn, ainfo = analysis.solve(Acl, Bcl, min(gamma, ref),
                                           what=f"analysis LMI (A), iteration {i + 1}")
            note("analysis", ainfo)
            if gn <= gamma * (1 + ACCEPT_RTOL):
                ref = min(gamma, ref)
                accepted = (Fn, Ln, gn, Pn, info.status)
                if attempt:
                    retries[-1]["outcome"] = "accepted"
                break
            retries.append({"iteration": i, "problem1_status": info.status,
                            "gamma_previous": gamma, "gamma_proposed": gn,
                            "outcome": "retrying" if attempt == 0 else "refused"})
        if accepted is None:
            status = "stalled"
            reason = (f"iteration {i}: the gains proposed by Problem 1 did not verify below "
                      f"γ = {gamma:.6g} (solver accuracy limit); kept the best gains")
            break
        F, L, gamma_new, P, p1_status = accepted
        p1_statuses.append(p1_status)
        previous, gamma = gamma, gamma_new
        history.append(gamma)
        if progress:
            progress(i + 1, i_max, gamma)
        if opts.rtol > 0 and previous - gamma <= opts.rtol * previous:
            status = "converged"
            reason = (f"relative decrease of γ {((previous - gamma) / previous):.2e} at "
                      f"iteration {i + 1} is below design.rtol = {opts.rtol:g}")
            break
    t_iter = time.perf_counter()

    ver = verify(plant, F, L, E1k, E2k, gamma, P)
    t_end = time.perf_counter()
    timings = {"initial_gains_s": t_init - t0, "build_s": t_build - t_init,
               "iterations_s": t_iter - t_build, "verification_s": t_end - t_iter,
               "total_s": t_end - t0}
    return DesignResult(
        spec=spec, plant=plant, schedule=schedule, E1k=E1k, E2k=E2k, F=F, L=L, P=P,
        gamma=gamma, gamma_history=history, gamma_observer0=gamma_L, gamma_feedback0=gamma_F,
        status=status, stop_reason=reason, problem1_status=p1_statuses,
        solver_statuses={k: dict(v) for k, v in counts.items()}, retries=retries,
        verification=ver, timings=timings)
