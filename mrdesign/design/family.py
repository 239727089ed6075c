"""Algorithm 1 for a family of plants (``models:``): one set of periodic gains F_k, L_k that
minimises the worst l2-induced norm over the models.

The paper's structure carries over model by model: step (a) is the analysis LMI (Theorem 5.1)
of each model's loop, each with its own P^(j); step (b) is Problem 1 with every P^(j) fixed, an
LMI in the shared gains (:mod:`mrdesign.methods.family`). γ_i is the worst exact lifted norm
over the models, and a proposal is accepted only when it does not raise it, so the history is
non-increasing as for one plant. The initial gains are Theorems 5.2 and 5.3 of the nominal
plant (start j > 0 of ``design.starts``: in other state weights, as for one plant); they must
stabilise every model. Every model is verified on its own (stability, exact norm, certificate);
the design verifies when all do.

``design.max_rho`` (a decay-rate requirement ρ(Φ) < r, for one plant too: a family of one) is
kept by every step: each model's decay-rate LMI (:mod:`mrdesign.lmi.decay`) with its Q for the
current gains joins Problem 1, the line search stops where a loop would miss it, and the
initial gains are the theorems' for the plant scaled by r^(-1/M) per step.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from mrdesign.checks.verify import verify
from mrdesign.design.result import DesignResult, ModelCheck
from mrdesign.design.run import Run
from mrdesign.design.start import NO_HOOKS, Hooks, Trace, iterate, start_weights, stopping
from mrdesign.errors import SolverError, SpecError
from mrdesign.linalg.blas import shared_threads
from mrdesign.lmi.decay import DecayLMI
from mrdesign.lmi.problem1 import Problem1
from mrdesign.methods.family import family_barrier, family_problem1
from mrdesign.methods.initial import initial_feedback, initial_observer
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.plant.scaling import (decay_factor, decay_scaled, plant_scaling, scale_plant,
    unscale_gains, unscale_lyapunov)
from mrdesign.plant.wellposed import check_well_posed
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import ckernel
from mrdesign.solvers.backends import backend_for_solver
from mrdesign.solvers.barrier import Split
from mrdesign.solvers.conic import OPTIMAL


class FamilyRun:
    """One Algorithm 1 run on a family: a :class:`Run` per model (its analyses, counters and
    retries), Problem 1 over all of them, and the worst norm. It answers what
    :func:`mrdesign.design.start.iterate` asks of a run; its P is the tuple of the models'."""

    def __init__(self, runs: list[Run], names: list[str], fast: bool = True,
                 rho0: float = 1.0, settings: Settings = DEFAULTS):
        self.runs, self.names, self.settings = runs, names, settings
        #: ``design.max_rho``: each model's decay-rate LMI, kept by every step (else none)
        self.decay = [DecayLMI(r.plant, rho0) for r in runs] if rho0 != 1.0 else []
        #: design.fast: Problem 1 by the barrier method first, then Clarabel
        self.fast = fast
        self.be = runs[0].be
        self.methods = {"analysis": Counter(), "problem1": Counter(),
                        "line search": Counter()}
        self.counts = {"problem1": Counter()}
        self.retries: list[dict] = []
        self.converged = False
        self.unextended = None
        self._norms: dict = {}
        #: threads for the models' analyses and Problem 1's blocks (a ThreadPoolExecutor), or
        #: None: one after another
        self.pool = None
        self.threads = 1

    def norms(self, F, L) -> list[float]:
        """Each model's exact norm of these gains' loop (the last few are remembered)."""
        key = (F.tobytes(), L.tobytes())
        if key not in self._norms:
            if len(self._norms) > 8:
                self._norms.clear()
            self._norms[key] = [r.norm(F, L) for r in self.runs]
        return self._norms[key]

    def norm(self, F, L) -> float:
        """The worst exact norm over the models."""
        return max(self.norms(F, L))

    def analysis(self, F, L, gamma_ref: float, i: int, quick: bool | str = False):
        """(worst γ_LMI, the models' P) of the analysis LMI of every model's loop, side by
        side in :attr:`pool`'s threads when there is one (each model's run is its own)."""
        def one(run_gamma):
            run, g = run_gamma
            return run.analysis(F, L, g, i, quick=quick)

        pairs = list(zip(self.runs, self.norms(F, L)))
        out = list(self.pool.map(one, pairs)) if self.pool is not None else [one(p) for p in pairs]
        return max(g for g, _ in out), tuple(P for _, P in out)

    def propose(self, P, gamma: float, i: int, F, L):
        """Problem 1 over the family, by the barrier method (``design.fast``), then by
        Clarabel with each of ``settings.clarabel.problem1_options`` in turn: (F, L, γ, status) of the first proposal whose worst norm is not above γ (then
        extended by the line search), else None (:attr:`converged` when an optimal solve
        found no decrease)."""
        s = self.settings
        refs = self.norms(F, L)
        probs = [Problem1(r.plant, r.E1k, r.E2k, Pj, g, F, L)
                 for r, Pj, g in zip(self.runs, P, refs)]
        decay = [(lmi, lmi.certificate(r.loop(F, L).Acl)) for lmi, r in zip(self.decay, self.runs)]
        if any(Q is None for _, Q in decay):
            return None                 # the current gains miss the requirement: no step
        what = f"Problem 1, iteration {i}"
        ladder = [None] * self.fast + list(s.clarabel.problem1_options["clarabel"])
        for attempt, opts in enumerate(ladder):
            record = {"iteration": i, "step": "problem1", "attempt": attempt + 1,
                      "backend": "clarabel (family)" if opts is not None else "barrier",
                      "gamma_previous": gamma}
            try:
                split = Split(self.pool, self.threads) if self.pool is not None else None
                Fn, Ln, _, info = (family_barrier(probs, what, s, decay, split)
                                   if opts is None else
                                   family_problem1(probs, what, opts, settings=s, decay=decay))
            except SolverError as exc:
                self.counts["problem1"][exc.status] += 1
                self.retries.append({**record, "problem1_status": exc.status,
                                     "outcome": "failed"})
                continue
            self.counts["problem1"][info.status] += 1
            gn = self.norm(Fn, Ln) if self.decay_met(Fn, Ln) else float("inf")
            record.update(problem1_status=info.status,
                          gamma_proposed=gn if np.isfinite(gn) else None)
            if gn <= gamma * (1 + s.algorithm.accept_rtol):
                if attempt:
                    self.retries.append({**record, "outcome": "accepted"})
                self.methods["problem1"][info.method] += 1
                Fn, Ln, gn = self.extrapolate(F, L, Fn, Ln, gn)
                return Fn, Ln, gn, info.status
            if info.status == OPTIMAL and gn <= gamma * (1 + s.algorithm.settled_rtol):
                self.converged = True
                self.retries.append({**record, "outcome": "refused, converged"})
                return None
            self.retries.append({**record, "outcome": "refused"})
        return None

    def extrapolate(self, F, L, Fn, Ln, gn: float):
        """The line search of :meth:`Run.extrapolate` on the worst norm
        (``settings.algorithm.family_extrapolation_steps`` doublings at most)."""
        best = (Fn, Ln, gn)
        t = 1.0
        for _ in range(self.settings.algorithm.family_extrapolation_steps):
            t *= 2.0
            Ft, Lt = F + t * (Fn - F), L + t * (Ln - L)
            if not self.decay_met(Ft, Lt):
                break
            gt = self.norm(Ft, Lt)
            if not gt < best[2]:
                break
            best = (Ft, Lt, gt)
        if self.settings.algorithm.family_extrapolation_steps:
            self.methods["line search"]["extended" if best[2] < gn else "proposal"] += 1
        return best

    def decay_met(self, F, L) -> bool:
        """Whether every model's loop meets ``design.max_rho`` (True without one)."""
        return all(lmi.met(r.loop(F, L).Acl) for lmi, r in zip(self.decay, self.runs))

    def statuses(self) -> dict[str, dict[str, int]]:
        """Every solve's status, the models' runs and the family's Problem 1 together."""
        total = {k: Counter() for k in ("initial", "analysis", "problem1")}
        for r in self.runs:
            for k, c in r.counts.items():
                total[k].update(c)
        total["problem1"].update(self.counts["problem1"])
        return {k: dict(v) for k, v in total.items()}

    def all_methods(self) -> dict[str, dict[str, int]]:
        out = {k: Counter(v) for k, v in self.methods.items()}
        for r in self.runs:
            out["analysis"].update(r.methods["analysis"])
        return {k: dict(v) for k, v in out.items()}


def _members(spec, settings: Settings):
    """Each model's (name, plant, E1k, E2k), checked for well-posedness; and the schedule."""
    out, schedule = [], None
    for name in spec.model_names:
        member = spec.model(name)
        plant, schedule, E1k, E2k = plant_from_spec(member)
        try:
            check_well_posed(member, plant, settings)
        except SpecError as exc:
            raise SpecError([f"models: {name}: {p}" for p in exc.problems], spec.path) from None
        out.append((name, plant, E1k, E2k))
    return out, schedule


def _initial(fam: FamilyRun, start: int, settings: Settings):
    """Theorems 5.2 and 5.3 on the nominal plant (in start ``start``'s weights): (F, L, γ_L,
    γ_F), with every model's loop stable, else SolverError naming the first that is not."""
    nominal = fam.runs[0]
    rho0 = fam.decay[0].rho0 if fam.decay else 1.0
    w = start_weights(nominal.plant.N_d, start, settings)
    plant_w, E1k_w = scale_plant(decay_scaled(nominal.plant, rho0), nominal.E1k, w)
    try:
        L, gamma_L, info = initial_observer(plant_w, fam.be, settings)
        nominal.note("initial", info)
        F, gamma_F, info = initial_feedback(plant_w, E1k_w, nominal.E2k, fam.be, settings)
        nominal.note("initial", info)
    except SolverError as exc:
        if rho0 == 1.0:
            raise
        raise SolverError(exc.what, exc.status, exc.detail,
                          f"with design.max_rho = {fam.decay[0].r:g} the plant's modes must be "
                          f"observable and controllable faster than that through the schedule: "
                          f"the requirement may be out of reach") from None
    F, L = unscale_gains(F, rho0 * L, w)
    what = "initial gains (Theorems 5.2, 5.3 of the nominal plant)"
    for name, g, lmi, run in zip(fam.names, fam.norms(F, L), fam.decay or [None] * len(fam.runs),
                                 fam.runs):
        if not np.isfinite(g):
            raise SolverError(what, "unstable", f"they do not stabilise model {name}")
        if lmi is not None and not lmi.met(run.loop(F, L).Acl):
            raise SolverError(what, "infeasible", f"their loop on model {name} has ρ(Φ) ≥ "
                              f"design.max_rho = {lmi.r:g}: the requirement may be out of "
                              f"reach for this schedule")
    return F, L, gamma_L, gamma_F


def _verify_family(fam: FamilyRun, members, trace: Trace, d, deadline: float,
                   settings: Settings):
    """Every model's verification of the last iterate in the spec's coordinates: (F, L, the
    models' P, [ModelCheck])."""
    F, L, Ps = trace.iterates[-1]
    F, L = unscale_gains(F, L, d)
    checks, P_out = [], []
    for (name, plant, E1k, E2k), run, Pb in zip(members, fam.runs, Ps):
        P = unscale_lyapunov(Pb, np.tile(d, 2))
        ver = verify(plant, F, L, E1k, E2k, backend=fam.be, P_hint=P, deadline=deadline,
                     settings=settings)
        checks.append(ModelCheck(name=name, verification=ver))
        P_out.append(P)
    return F, L, P_out, checks


def run_family(spec, *, iterations=None, backend: str | None = None, start: int = 0,
               hooks: Hooks = NO_HOOKS, settings: Settings = DEFAULTS) -> DesignResult:
    """One start of Algorithm 1 on a spec with ``models:``; the result's γ, history and
    verification are the worst model's, every model's check is in ``models``."""
    t0 = time.perf_counter()
    stop = stopping(spec, iterations, start, settings)
    be = backend or backend_for_solver(spec.design.solver)
    members, schedule = _members(spec, settings)
    threads = min(len(members), settings.algorithm.family_threads or os.cpu_count() or 1)
    if threads > 1:
        settings = shared_threads(settings, threads)
    d = plant_scaling(members[0][1], members[0][2])          # the nominal's balancing, for all
    rho0 = decay_factor(spec.design.max_rho, members[0][1].M)
    runs = []
    for _, plant, E1k, E2k in members:
        plant_b, E1k_b = scale_plant(plant, E1k, d)
        runs.append(Run(plant_b, E1k_b, E2k, be, "periodic", spec.design.fast, settings))
    fam = FamilyRun(runs, [m[0] for m in members], spec.design.fast, rho0, settings)
    with ThreadPoolExecutor(threads, thread_name_prefix="mrdesign-model") as pool:
        if threads > 1:
            fam.pool, fam.threads = pool, threads
        return _run(spec, fam, members, schedule, d, stop, start, hooks, settings, t0)


def _run(spec, fam: FamilyRun, members, schedule, d, stop, start: int, hooks: Hooks,
         settings: Settings, t0: float) -> DesignResult:
    """:func:`run_family` once its runs are built."""
    runs = fam.runs
    F, L, gamma_L, gamma_F = _initial(fam, start, settings)
    gamma = fam.norm(F, L)
    gamma_lmi, P = fam.analysis(F, L, gamma, 0)
    t_init = time.perf_counter()
    trace = Trace()
    trace.add(gamma, gamma_lmi, F, L, P)
    if hooks.progress:
        hooks.progress(0, stop.i_max, gamma)
    try:
        status, reason = iterate(fam, trace, stop, Hooks(progress=hooks.progress), settings)
    except KeyboardInterrupt:
        done = trace.complete()
        status, reason = "interrupted", (f"interrupted during iteration {done} of "
                                         f"{stop.i_max}; kept the gains of iteration {done - 1}")
    t_iter = time.perf_counter()
    if hooks.phase:
        hooks.phase("verifying every model")
    F, L, Ps, checks = _verify_family(fam, members, trace, d,
                                      time.perf_counter() + settings.verify.budget_s, settings)
    worst = max(range(len(checks)), key=lambda j: (not checks[j].verification.ok,
                                                   checks[j].gamma))
    t_end = time.perf_counter()
    _, plant, E1k, E2k = members[0]
    return DesignResult(
        spec=spec, plant=plant, schedule=schedule, E1k=E1k, E2k=E2k, F=F, L=L, P=Ps[worst],
        gamma_history=trace.history, gamma_lmi_history=trace.lmi_history,
        gamma_observer0=gamma_L, gamma_feedback0=gamma_F, status=status, stop_reason=reason,
        problem1_status=trace.p1_statuses, solver_statuses=fam.statuses(),
        retries=fam.retries + [x for r in runs for x in r.retries],
        methods=fam.all_methods(), verification=checks[worst].verification,
        timings={"initial_gains_s": t_init - t0, "iterations_s": t_iter - t_init,
                 "verification_s": t_end - t_iter, "total_s": t_end - t0,
                 "workers": fam.threads},
        barrier_kernel=ckernel.name(), iterations_requested="auto" if stop.auto else stop.i_max,
        models=checks if len(checks) > 1 else [],
        worst_model=checks[worst].name if len(checks) > 1 else None)


def synthesize_family(spec, *, iterations=None, backend: str | None = None,
                      hooks: Hooks = NO_HOOKS, settings: Settings = DEFAULTS) -> DesignResult:
    """Algorithm 1 on a family with ``design.starts`` starts, one after the other (start
    j > 0 from the theorems in other state weights); the verified design of the lowest worst
    γ is kept (:func:`mrdesign.design.starts.best`), every start's outcome in ``starts``."""
    from mrdesign.design.starts import best, summary

    results = []
    for j in range(spec.design.starts):
        t0 = time.perf_counter()
        try:
            r = run_family(spec, iterations=iterations, backend=backend, start=j, hooks=hooks,
                           settings=settings)
        except SolverError as exc:
            if spec.design.starts == 1:
                raise
            results.append((j, None, summary(j, None, time.perf_counter() - t0, str(exc))))
            continue
        results.append((j, r, summary(j, r, time.perf_counter() - t0)))
    if all(r is None for _, r, _ in results):
        raise SolverError("every start of the family design", "failed", results[0][2]["error"])
    k = best([(j, r) for j, r, _ in results])
    kept = results[k][1]
    if spec.design.starts > 1:
        kept.starts, kept.start = [line for *_, line in results], results[k][0]
    return kept
