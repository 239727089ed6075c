"""One start of Algorithm 1 (docs/method.md §8): its initial gains, the iterations, and the
verification of the gains it ends with (:mod:`mrdesign.design.algorithm` describes the whole)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from mrdesign.checks.verify import verify
from mrdesign.design.result import DesignResult
from mrdesign.design.run import Run
from mrdesign.errors import SolverError
from mrdesign.linalg.blas import one_blas_thread
from mrdesign.methods.initial import initial_feedback, initial_observer
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.plant.scaling import plant_scaling, scale_plant, unscale_gains, unscale_lyapunov
from mrdesign.plant.wellposed import check_well_posed
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import ckernel
from mrdesign.solvers.backends import backend_for_solver

#: progress(i, i_max, γ_i) is called after each analysis step
Progress = Callable[[int, int, float], None]

#: phase(text) is called when a long step without iterations starts ("verifying", ...)
Phase = Callable[[str], None]

#: bound() is the optimality bound γ* once it is known, else None
Bound = Callable[[], "float | None"]

#: bound_gains() waits for the optimality bound and returns the observer-based readings of
#: its controller, a list of (F, L) in the spec's plant coordinates (perhaps empty)
BoundGains = Callable[[], "list[tuple[np.ndarray, np.ndarray]]"]

#: :func:`run_start`'s ``gains`` when start 1 solves the bound's SDP itself
OWN = "own"


@dataclass(frozen=True)
class Hooks:
    """What a start reports to, and learns from, its caller while it runs."""

    progress: Progress | None = None
    phase: Phase | None = None
    bound: Bound | None = None


NO_HOOKS = Hooks()


@dataclass(frozen=True)
class Stopping:
    """When the iterations end, besides trouble: ``i_max`` iterations; ``rtol``
    (design.rtol) on one iteration's fall; ``auto`` (design.iterations: auto) also at
    ``settings.algorithm.auto_gap`` of the bound; ``flat`` (rtol, why) on the fall over
    ``settings.algorithm.auto_window`` iterations."""

    i_max: int
    rtol: float = 0.0
    auto: bool = False
    flat: tuple[float, str] | None = None


@dataclass
class Trace:
    """The iterates so far: their exact γ, analysis γ, (F, L, P), Problem 1 statuses."""

    history: list[float] = field(default_factory=list)
    lmi_history: list[float] = field(default_factory=list)
    iterates: list[tuple] = field(default_factory=list)
    p1_statuses: list[str] = field(default_factory=list)

    def add(self, gamma: float, gamma_lmi: float, F, L, P, p1_status: str | None = None):
        self.history.append(gamma)
        self.lmi_history.append(gamma_lmi)
        self.iterates.append((F, L, P))
        if p1_status is not None:
            self.p1_statuses.append(p1_status)

    def complete(self) -> int:
        """The iterates whose every entry is recorded, after a Ctrl-C at any point: the
        longer lists are cut to that many."""
        done = min(len(self.history), len(self.lmi_history), len(self.iterates),
                   len(self.p1_statuses) + 1)
        self.cut(done)
        return done

    def cut(self, n: int) -> None:
        """Keep the first ``n`` iterates."""
        del self.history[n:], self.lmi_history[n:], self.iterates[n:]
        del self.p1_statuses[n - 1:]


def start_weights(N_d: int, start: int, settings: Settings = DEFAULTS) -> np.ndarray:
    """The state weights of start j: ones for j = 0 (the initial gains of Theorems 5.2 and
    5.3 as the paper has them), else exp(σ z), z standard normal drawn from seed j, σ =
    ``settings.starts.start_spread``: the theorems weight every state with I, so other weights give
    other initial gains, and Algorithm 1 another path to another local optimum."""
    if start == 0:
        return np.ones(N_d)
    z = np.random.default_rng(start).standard_normal(N_d)
    return np.exp(settings.starts.start_spread * z)


def worker_init() -> None:
    """A worker process (Problem 1's blocks, or a start of ``design.starts``): one BLAS
    thread, and Ctrl-C left to the parent (which keeps the iterations done so far)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_blas_thread()


def _bound_gains(plant, E1k, E2k, backend: str, settings: Settings = DEFAULTS):
    """The observer-based readings of the optimality bound's controller on ``plant``
    (:func:`mrdesign.design.bound.observer_starts`); none when the bound does not apply
    (E12 ≠ 0) or its SDP fails."""
    from mrdesign.design.bound import observer_starts
    from mrdesign.methods.bound import bound
    from mrdesign.errors import MrDesignError

    try:
        r = bound(plant, E1k, E2k, backend=backend, settings=settings)
    except MrDesignError:
        return []
    return observer_starts(plant, r, settings)


def _from_bound(run: Run, d: np.ndarray, gains, F, L, gamma: float, settings: Settings):
    """Start 1's gains: the optimality bound's controller read as observer-based (exactly,
    else approximately), the first reading whose norm is below the theorems' gains' and whose
    loop one of the structured method's forms solves, without Clarabel (the bound's own loop
    can be too ill-conditioned for the analysis LMI: corpus ac8); else the weighted theorems'
    ``F``, ``L``. (F, L, γ, γ_LMI or None, P or None, "bound" or "theorems")."""
    if isinstance(gains, str):              # OWN
        gains = _bound_gains(run.plant, run.E1k, run.E2k, run.be, settings)
    else:                                   # x = D x_b: F_b = F D, L_b = D⁻¹ L
        gains = [(Fg * d[None, None, :], Lg / d[None, :, None]) for Fg, Lg in gains or []]
    for Fg, Lg in gains:
        gamma_g = run.norm(Fg, Lg)
        if not gamma_g < gamma:
            continue
        try:
            gamma_lmi, P = run.analysis(Fg, Lg, gamma_g, 0, quick="all")
        except SolverError as exc:
            run.retries.append({"iteration": 0, "step": "analysis", "status": exc.status,
                                "outcome": "a reading of the bound's controller not "
                                "analysed; not used as the start"})
            continue
        return Fg, Lg, gamma_g, gamma_lmi, P, "bound"
    return F, L, gamma, None, None, "theorems"


def _fall(history: list[float], w: int) -> float | None:
    """The relative fall of γ over the last ``w`` iterations, (γ_{i-w} - γ_i) / γ_{i-w}; None
    before ``w`` iterations."""
    if len(history) <= w:
        return None
    return (history[-1 - w] - history[-1]) / history[-1 - w]


def _no_proposal(run: Run, i: int, gamma: float, history, settings: Settings):
    """(status, reason) when Problem 1 proposed nothing at iteration ``i``."""
    if run.converged:
        return "converged", (f"iteration {i}: Problem 1 finds no gains with γ below "
                             f"{gamma:.6g} (relative {settings.algorithm.settled_rtol:g}) for the "
                             f"analysis P: Algorithm 1 has converged")
    w = settings.algorithm.flat_window
    fall = _fall(history, w)
    if fall is not None and fall <= settings.algorithm.flat_rtol:
        return "converged", (f"iteration {i}: Problem 1 finds no gains with γ below "
                             f"{gamma:.6g}, and γ fell by {fall:.1e} (relative) over the last "
                             f"{w} iterations: Algorithm 1 has converged")
    return "stopped_early", (f"iteration {i}: Problem 1 proposed no gains with γ below "
                             f"{gamma:.6g} (see solver.retries); kept the best gains")


def _analysed(run: Run, i: int, Fn, Ln, gn: float):
    """(F, L, γ, γ_LMI, P, error) of a proposal after its analysis; the line search's gains
    whose loop the structured method cannot analyse (ill-conditioned where Problem 1's own
    proposal is not) give way to that proposal. When no analysis succeeds, γ_LMI and P are
    None and ``error`` is the SolverError."""
    if run.unextended is not None:
        try:
            gn_lmi, Pn = run.analysis(Fn, Ln, gn, i + 1, quick=True)
            return Fn, Ln, gn, gn_lmi, Pn, None
        except SolverError as exc:
            run.retries.append({"iteration": i + 1, "step": "analysis", "status": exc.status,
                                "outcome": "the line search's gains not analysed; Problem 1's "
                                "proposal kept"})
            Fn, Ln, gn = run.unextended
            run.methods["line search"]["retreated"] += 1
    try:
        gn_lmi, Pn = run.analysis(Fn, Ln, gn, i + 1)
    except SolverError as exc:
        return Fn, Ln, gn, None, None, exc
    return Fn, Ln, gn, gn_lmi, Pn, None


def _stopped(trace: Trace, stop: Stopping, hooks: Hooks, i: int, previous: float,
             settings: Settings) -> str | None:
    """The reason the iterations end after iteration ``i + 1`` converged, or None."""
    gamma = trace.history[-1]
    w = settings.algorithm.auto_window
    fall = _fall(trace.history, w)
    if stop.flat is not None and fall is not None and fall <= stop.flat[0]:
        change = (f"γ fell by {fall:.1e} (relative)" if fall > 0 else
                  f"γ did not fall (it rose by {-fall:.1e}, relative)" if fall < 0 else
                  "γ did not change")
        return f"{change} over the last {w} iterations, below {stop.flat[0]:g} ({stop.flat[1]})"
    gamma_star = hooks.bound() if stop.auto and hooks.bound is not None else None
    if gamma_star is not None and gamma <= gamma_star * (1 + settings.algorithm.auto_gap):
        return (f"γ = {gamma:.6g} is within {settings.algorithm.auto_gap:g} (relative) of the "
                f"optimality bound γ* = {gamma_star:.6g} (design.iterations: auto)")
    if stop.rtol > 0 and previous - gamma <= stop.rtol * previous:
        return (f"relative decrease of γ {((previous - gamma) / previous):.2e} at iteration "
                f"{i + 1} is below design.rtol = {stop.rtol:g}")
    return None


def iterate(run: Run, trace: Trace, stop: Stopping, hooks: Hooks, settings: Settings):
    """Steps (a) and (b) of Algorithm 1 from the last iterate of ``trace`` until
    ``stop.i_max``, convergence or trouble; appends to ``trace``. Returns (status, reason)."""
    status, reason = "completed", f"ran all {stop.i_max} iterations"
    if stop.auto:
        reason = (f"ran {stop.i_max} iterations, the most design.iterations: auto runs, and "
                  f"γ was still falling")
    for i in range(stop.i_max):
        F, L, P = trace.iterates[-1]
        gamma = trace.history[-1]
        proposal = run.propose(P, gamma, i, F, L)
        if proposal is None:
            return _no_proposal(run, i, gamma, trace.history, settings)
        Fn, Ln, gn, p1_status = proposal
        Fn, Ln, gn, gn_lmi, Pn, error = _analysed(run, i, Fn, Ln, gn)
        if error is not None:
            # the new gains are good (their norm is known) but give no P to continue with
            trace.add(gn, float("nan"), Fn, Ln, P, p1_status)
            return "stopped_early", f"iteration {i + 1}: {error}; kept the best gains"
        trace.add(gn, gn_lmi, Fn, Ln, Pn, p1_status)
        if hooks.progress:
            hooks.progress(i + 1, stop.i_max, gn)
        why = _stopped(trace, stop, hooks, i, gamma, settings)
        if why is not None:
            return "converged", why
    return status, reason


def stopping(spec, iterations, start: int, settings: Settings) -> Stopping:
    """The stopping rules of this start: the starts after the first run beside it and cost
    the design their wall time, so they stop when γ no longer falls by
    ``settings.starts.start_rtol``, within i_max (also with auto)."""
    i_max = spec.design.iterations if iterations is None else iterations
    auto = i_max == "auto"
    if auto:
        i_max = settings.algorithm.auto_max_iterations
    flat = ((settings.starts.start_rtol, "a start after the first")
            if start > 0 and settings.starts.flat_starts
            else (settings.algorithm.auto_rtol, "design.iterations: auto") if auto else None)
    return Stopping(i_max=i_max, rtol=spec.design.rtol, auto=auto, flat=flat)


def _verified(run: Run, spec_plant, trace: Trace, status: str, reason: str, d, hooks: Hooks,
              settings: Settings):
    """The last iterate verified (:func:`mrdesign.checks.verify.verify`) in the spec's plant
    coordinates (``spec_plant``: (plant, E1k, E2k)); when it has no certificate, the iterates
    1, 2, 4 ... back until one does (status ``stopped_early``). (F, L, P, verification,
    status, reason)."""
    plant, E1k, E2k = spec_plant
    deadline = time.perf_counter() + settings.verify.budget_s

    def final(j):
        Fj, Lj = unscale_gains(trace.iterates[j][0], trace.iterates[j][1], d)
        Pj = trace.iterates[j][2]
        Pj = unscale_lyapunov(Pj, np.tile(d, 2 if Pj.ndim == 3 else 2 * plant.M))
        return Fj, Lj, Pj, verify(plant, Fj, Lj, E1k, E2k, gamma_lmi=trace.lmi_history[j],
                                  backend=run.be, P_hint=Pj if Pj.ndim == 3 else None,
                                  deadline=deadline, settings=settings)

    last = len(trace.iterates) - 1
    if hooks.phase:
        hooks.phase("verifying")
    F, L, P, ver = final(last)
    if ver.ok or not ver.stability.stable or last == 0:
        return F, L, P, ver, status, reason
    # keep the best *verified* gains: step back through the iterates (1, 2, 4 iterations
    # back) to the last one whose certificate verifies
    why = (f"no certificate verifies within {ver.rtol:g} of the exact norm "
           f"{ver.lifted_hinf_norm:.6g} (certificate: {ver.certificate.status})")
    back, tries = 1, 0
    while last - back >= 0 and tries < settings.algorithm.fallback_tries:
        tries += 1
        j = last - back
        if hooks.phase:
            hooks.phase(f"verifying iteration {j}")
        cand = final(j)
        if cand[3].ok:
            trace.cut(j + 1)
            reason = (f"the gains of iteration {last} ({reason}) could not be certified: "
                      f"{why}; reverted to iteration {j}, whose certificate verifies")
            return (*cand, "stopped_early", reason)
        back *= 2
    return F, L, P, ver, status, reason


def _initial(run: Run, start: int, gains, d, settings: Settings):
    """The start's initial gains, their norm and, when start 1 takes the bound's
    controller, its analysis. (F, L, γ, γ_LMI or None, P or None, initial, γ_L, γ_F)."""
    # start j > 0 (design.starts): Theorems 5.2 and 5.3 in other state weights
    w = start_weights(run.plant.N_d, start, settings)
    plant_w, E1k_w = scale_plant(run.plant, run.E1k, w)
    L, gamma_L, info = initial_observer(plant_w, run.be, settings)
    run.note("initial", info)
    F, gamma_F, info = initial_feedback(plant_w, E1k_w, run.E2k, run.be, settings)
    run.note("initial", info)
    F, L = unscale_gains(F, L, w)
    gamma = run.norm(F, L)
    found = (F, L, gamma, None, None, "theorems")
    if start == 1 and settings.starts.bound_start:
        found = _from_bound(run, d, gains, F, L, gamma, settings)
    return (*found, gamma_L, gamma_F)


def run_start(spec, *, iterations=None, backend: str | None = None, start: int = 0,
              gains=OWN, hooks: Hooks = NO_HOOKS, pool=None, n_workers: int = 1,
              settings: Settings = DEFAULTS) -> DesignResult:
    """One start of Algorithm 1 on a validated spec. ``gains``: start 1's candidate gains
    from the bound, a list of (F, L) in the spec's plant coordinates; :data:`OWN` solves the
    bound's SDP here. ``pool``: worker processes for Problem 1's blocks (``n_workers``)."""
    t0 = time.perf_counter()
    stop = stopping(spec, iterations, start, settings)
    be = backend or backend_for_solver(spec.design.solver)
    plant, schedule, E1k, E2k = plant_from_spec(spec)
    check_well_posed(spec, plant, settings)
    # solve in balanced state coordinates x = D x_b (mrdesign.plant.scaling)
    d = plant_scaling(plant, E1k)
    plant_b, E1k_b = scale_plant(plant, E1k, d)
    run = Run(plant_b, E1k_b, E2k, be, spec.design.formulation, spec.design.fast, settings)
    run.pool = pool
    F, L, gamma, gamma_lmi, P, initial, gamma_L, gamma_F = _initial(run, start, gains, d,
                                                                    settings)
    t_init = time.perf_counter()
    if not np.isfinite(gamma):
        raise SolverError("initial gains (Theorems 5.2, 5.3)", "unstable",
                          "the initial closed loop is not stable")
    if P is None:
        gamma_lmi, P = run.analysis(F, L, gamma, 0)
    trace = Trace()
    trace.add(gamma, gamma_lmi, F, L, P)
    if hooks.progress:
        hooks.progress(0, stop.i_max, gamma)
    try:
        status, reason = iterate(run, trace, stop, hooks, settings)
    except KeyboardInterrupt:
        # Ctrl-C between or inside iterations: every completed iterate is kept, and the best
        # one is verified below like any other result
        done = trace.complete()
        status = "interrupted"
        reason = (f"interrupted during iteration {done} of {stop.i_max}; kept the gains of "
                  f"iteration {done - 1}")
    t_iter = time.perf_counter()
    F, L, P, ver, status, reason = _verified(run, (plant, E1k, E2k), trace, status, reason, d,
                                             hooks, settings)
    t_end = time.perf_counter()
    timings = {"initial_gains_s": t_init - t0, "iterations_s": t_iter - t_init,
               "verification_s": t_end - t_iter, "total_s": t_end - t0,
               "workers": n_workers}
    return DesignResult(
        spec=spec, plant=plant, schedule=schedule, E1k=E1k, E2k=E2k, F=F, L=L, P=P,
        gamma_history=trace.history, gamma_lmi_history=trace.lmi_history,
        gamma_observer0=gamma_L, gamma_feedback0=gamma_F, status=status, stop_reason=reason,
        problem1_status=trace.p1_statuses,
        solver_statuses={k: dict(v) for k, v in run.counts.items()},
        retries=run.retries, methods={k: dict(v) for k, v in run.methods.items()},
        verification=ver, timings=timings, barrier_kernel=ckernel.name(),
        iterations_requested="auto" if stop.auto else stop.i_max, initial=initial)
