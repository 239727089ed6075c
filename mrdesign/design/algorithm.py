"""Algorithm 1 (docs/method.md §8): initial gains, then alternate analysis (A) and Problem 1.

    L⁰ from Theorem 5.2, F⁰ from Theorem 5.3
    for i = 0 .. i_max-1:  (a) analysis of (F^i, L^i) → γ_i, P^i;  (b) Problem 1 with P^i
    γ_{i_max} = analysis of the last gains

How each step is made trustworthy:

* γ_i, the optimum of the analysis LMI, *is* the l2-induced norm of iterate i (Theorem 5.1 is
  necessary and sufficient). The interior-point value is accurate to about 1e-7 at best and
  solves of H∞ LMIs at their optimum often end "AlmostSolved", so the γ history records the
  norm computed exactly by lifting (docs/method.md §9); the LMI solver's own value and
  status are kept alongside (``gamma_lmi_history``, ``solver_statuses``).
* The analysis LMI is still solved every iteration: its P^i is what Problem 1 needs. A P from
  an inaccurate solve may be used, because Problem 1 only *proposes* gains: a proposal is
  accepted only if its exact norm is not above γ_i by more than ``settings.accept_rtol``, which keeps
  the history monotone up to that tolerance. A failed or refused Problem 1 is retried with other
  Clarabel settings, then with a well-centred P (the margin-maximising solution of (A) at
  γ_i (1 + 1e-5)), then with SCS (``settings.fallback_backend``), last with another structured
  form's P (:meth:`mrdesign.design.run.Run.propose`); a failed analysis is retried with SCS. If nothing
  helps, the run ends with the best gains: ``converged`` when Problem 1 was solved and found
  nothing below γ for the analysis P, or when γ had stopped falling (by less than
  ``settings.flat_rtol`` over ``settings.flat_window`` iterations); ``stopped_early`` otherwise.
  ``design.rtol`` stops it when γ decreases by less than that (status ``converged``);
  ``design.iterations: auto`` when γ fell by less than ``settings.auto_rtol`` over
  ``settings.auto_window`` iterations. Every retry and refusal is recorded in ``retries``.
* An accepted proposal is extended by a line search along its step while the exact norm
  falls (:meth:`mrdesign.design.run.Run.extrapolate`); the extended gains are the iterate.
* ``design.starts`` > 1 runs Algorithm 1 from several initial gains in parallel
  (:mod:`mrdesign.design.starts`, :func:`start_weights`) and keeps the best verified design;
  the starts after the first stop when γ fell by less than ``settings.start_rtol`` over
  ``settings.auto_window`` iterations (``settings.flat_starts``).
* Problem 1's M blocks share no variable once P is fixed and are solved as M small SDPs
  (:func:`mrdesign.solvers.problem1.problem1`), in worker processes for large problems
  (:func:`default_workers`).
* The problem is solved in balanced state coordinates (:mod:`mrdesign.plant.scaling`), so the
  result does not depend on the units of the states; the gains are mapped back.
* ``design.formulation: cyclic`` solves the same two steps with the paper's dense cyclic LMIs
  (one full P̃ of size 2 N_d M; slow, for small M and for checking the periodic form).
* The final γ is a *certificate*: an LMI (A) solution at γ_c slightly above the exact norm,
  checked by numpy eigenvalues (:func:`mrdesign.checks.verify.verify`). When the last iterate has
  none, the run falls back to the last iterate that verifies (status ``stopped_early``).
* Ctrl-C during the iterations ends them: the iterates done so far are verified as usual and
  returned with status ``interrupted`` (a second Ctrl-C aborts).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Callable

import numpy as np

from mrdesign.checks.verify import verify
from mrdesign.design.result import DesignResult
from mrdesign.design.run import Run
from mrdesign.errors import SolverError
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.plant.scaling import plant_scaling, scale_plant, unscale_gains, unscale_lyapunov
from mrdesign.plant.wellposed import check_well_posed
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import ckernel
from mrdesign.solvers.backends import backend_for_solver
from mrdesign.solvers.blas import one_blas_thread
from mrdesign.solvers.initial import initial_feedback, initial_observer
from mrdesign.spec import Spec


#: progress(i, i_max, γ_i) is called after each analysis step
Progress = Callable[[int, int, float], None]


#: phase(text) is called when a long step without iterations starts ("verifying", ...)
Phase = Callable[[str], None]


#: bound() is the optimality bound γ* once it is known, else None
Bound = Callable[[], "float | None"]


#: bound_gains() waits for the optimality bound and returns the observer-based readings of
#: its controller, a list of (F, L) in the spec's plant coordinates (perhaps empty)
BoundGains = Callable[[], "list[tuple[np.ndarray, np.ndarray]]"]

#: _synthesize's ``gains`` when start 1 solves the bound's SDP itself
OWN = "own"


def default_workers(M: int, N_d: int, fast: bool = False, settings: Settings = DEFAULTS) -> int:
    """Worker processes for Problem 1's blocks: the CPUs for large problems, else 1; always
    1 with the barrier method (``fast``), which solves all blocks in one batched computation
    in less time than a pool takes to start."""
    if fast:
        return 1
    if M * N_d < settings.parallel_min_size:
        return 1
    return max(1, min(os.cpu_count() or 1, M))


def synthesize(spec: Spec, progress: Progress | None = None, iterations: int | None = None,
               backend: str | None = None, workers: int | str = 1,
               phase: Phase | None = None, bound: Bound | None = None,
               bound_gains: BoundGains | None = None,
               settings: Settings = DEFAULTS) -> DesignResult:
    """Run Algorithm 1 on a validated spec, every tolerance and heuristic from ``settings``.

    Raises SolverError when the initial gains or the first analysis cannot be computed.
    ``backend`` overrides the one of ``design.solver`` (see :data:`mrdesign.solvers.backends.BACKENDS`).
    ``workers`` processes solve Problem 1's independent blocks: 1 (default) in this process,
    ``"auto"`` for :func:`default_workers` (what ``mrdesign synth`` uses). The result does
    not depend on it. Workers are *spawned*: a script that asks for them must guard its
    entry point with ``if __name__ == "__main__":``. ``progress(i, i_max, γ_i)`` is called
    after each iteration, ``phase(text)`` when the verification of the final gains starts
    ("verifying"; "verifying iteration j" when it steps back): on large loops it can take
    longer than the iterations. ``design.starts`` > 1 runs that many starts in parallel
    (:mod:`mrdesign.design.starts`; Problem 1 then in each start's own process).
    ``bound()`` returns the optimality bound γ* once it is known (None before; computed
    beside the design by :func:`mrdesign.api.synthesize_with_bound`):
    ``design.iterations: auto`` then also stops when γ is within ``settings.auto_gap`` of it
    (start 0 only).
    ``bound_gains()`` gives start 1 the observer-based readings of the bound's controller
    once the bound is done (without it, start 1 solves the bound's SDP itself).
    """
    plant = plant_from_spec(spec)[0]
    fast = (spec.design.fast and (backend or backend_for_solver(spec.design.solver)) == "clarabel"
            and spec.design.formulation == "periodic")
    n = (default_workers(plant.M, plant.N_d, fast, settings) if workers == "auto"
         else max(1, int(workers)))
    with one_blas_thread():
        if spec.design.starts > 1:
            from mrdesign.design.starts import synthesize_starts

            return synthesize_starts(spec, spec.design.starts, progress, iterations, backend,
                                     phase, settings, bound, bound_gains)
        if n == 1 or spec.design.formulation == "cyclic":
            return _synthesize(spec, progress, iterations, backend, None, 1, phase, settings,
                               bound=bound)
        return _synthesize_pool(spec, progress, iterations, backend, n, phase, settings, bound)


def start_weights(N_d: int, start: int, settings: Settings = DEFAULTS) -> np.ndarray:
    """The state weights of start j: ones for j = 0 (the initial gains of Theorems 5.2 and
    5.3 as the paper has them), else exp(σ z), z standard normal drawn from seed j, σ =
    ``settings.start_spread``: the theorems weight every state with I, so other weights give
    other initial gains, and Algorithm 1 another path to another local optimum."""
    if start == 0:
        return np.ones(N_d)
    z = np.random.default_rng(start).standard_normal(N_d)
    return np.exp(settings.start_spread * z)


def _worker_init() -> None:
    """A worker process (Problem 1's blocks, or a start of ``design.starts``): one BLAS
    thread, and Ctrl-C left to the parent (which keeps the iterations done so far)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_blas_thread()


def _synthesize_pool(spec, progress, iterations, backend, n: int, phase=None,
                     settings: Settings = DEFAULTS, bound=None) -> DesignResult:
    import multiprocessing

    # spawn, not fork: the parent may hold solver or BLAS threads
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_worker_init) as pool:
        return _synthesize(spec, progress, iterations, backend, pool, n, phase, settings,
                           bound=bound)


def _synthesize(spec, progress, iterations, backend, pool, n_workers,
                phase=None, settings: Settings = DEFAULTS, start: int = 0,
                bound=None, gains=OWN) -> DesignResult:
    """One start of Algorithm 1. ``gains``: start 1's candidate gains from the bound, a list
    of (F, L) in the spec's plant coordinates; :data:`OWN` solves the bound's SDP here."""
    t0 = time.perf_counter()
    opts = spec.design
    i_max = opts.iterations if iterations is None else iterations
    auto = i_max == "auto"
    if auto:
        i_max = settings.auto_max_iterations
    # the starts after the first run beside it and cost the design their wall time: they
    # stop when γ no longer falls by settings.start_rtol, within i_max (also with auto)
    flat = ((settings.start_rtol, "a start after the first")
            if start > 0 and settings.flat_starts
            else (settings.auto_rtol, "design.iterations: auto") if auto else None)
    be = backend or backend_for_solver(opts.solver)
    plant, schedule, E1k, E2k = plant_from_spec(spec)
    check_well_posed(spec, plant, settings)
    # solve in balanced state coordinates x = D x_b (mrdesign.plant.scaling)
    d = plant_scaling(plant, E1k)
    plant_b, E1k_b = scale_plant(plant, E1k, d)
    run = Run(plant_b, E1k_b, E2k, be, opts.formulation, opts.fast, settings)
    run.pool = pool

    # start j > 0 (design.starts): Theorems 5.2 and 5.3 in other state weights
    w = start_weights(plant.N_d, start, settings)
    plant_w, E1k_w = scale_plant(plant_b, E1k_b, w)
    L, gamma_L, info = initial_observer(plant_w, be, settings)
    run.note("initial", info)
    F, gamma_F, info = initial_feedback(plant_w, E1k_w, E2k, be, settings)
    run.note("initial", info)
    F, L = unscale_gains(F, L, w)
    gamma = run.norm(F, L)
    initial, P = "theorems", None
    if start == 1 and settings.bound_start:
        # start 1: the optimality bound's controller read as observer-based (exactly, else
        # approximately), the first reading whose norm is below the theorems' gains' and
        # whose loop one of the structured method's forms solves, without Clarabel (the
        # bound's own loop can be too ill-conditioned for the analysis LMI: corpus ac8);
        # else the weighted theorems, as for the starts after it
        if isinstance(gains, str):              # OWN
            gains = _bound_gains(plant_b, E1k_b, E2k, be, settings)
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
            F, L, gamma, initial = Fg, Lg, gamma_g, "bound"
            break
    t_init = time.perf_counter()

    if not np.isfinite(gamma):
        raise SolverError("initial gains (Theorems 5.2, 5.3)", "unstable",
                          "the initial closed loop is not stable")
    if P is None:
        gamma_lmi, P = run.analysis(F, L, gamma, 0)
    history, lmi_history = [gamma], [gamma_lmi]
    iterates = [(F, L, P)]          # iterate i's gains and P, for falling back at the end
    p1_statuses: list[str] = []
    if progress:
        progress(0, i_max, gamma)
    try:
        status, reason, F, L, gamma, P = _iterate(
            run, progress, i_max, opts.rtol, settings, F, L, gamma, P,
            history, lmi_history, iterates, p1_statuses, auto, bound, flat)
    except KeyboardInterrupt:
        # Ctrl-C between or inside iterations: every completed iterate is kept, and the best
        # one is verified below like any other result
        done = min(len(history), len(lmi_history), len(iterates), len(p1_statuses) + 1)
        del history[done:], lmi_history[done:], iterates[done:], p1_statuses[done - 1:]
        status = "interrupted"
        reason = (f"interrupted during iteration {done} of {i_max}; kept the gains of "
                  f"iteration {done - 1}")
    t_iter = time.perf_counter()
    deadline = t_iter + settings.verify_budget_s

    def final(j):
        Fj, Lj = unscale_gains(iterates[j][0], iterates[j][1], d)
        Pj = iterates[j][2]
        Pj = unscale_lyapunov(Pj, np.tile(d, 2 if Pj.ndim == 3 else 2 * plant.M))
        return Fj, Lj, Pj, verify(plant, Fj, Lj, E1k, E2k, gamma_lmi=lmi_history[j], backend=be,
                                  P_hint=Pj if Pj.ndim == 3 else None, deadline=deadline,
                                  settings=settings)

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
        while last - back >= 0 and tries < settings.fallback_tries:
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
        timings=timings, barrier_kernel=ckernel.name(),
        iterations_requested="auto" if auto else i_max, initial=initial)


def _bound_gains(plant, E1k, E2k, backend: str, settings: Settings = DEFAULTS):
    """The observer-based readings of the optimality bound's controller on ``plant``
    (:func:`mrdesign.design.bound.observer_starts`); none when the bound does not apply
    (E12 ≠ 0) or its SDP fails."""
    from mrdesign.design.bound import bound, observer_starts
    from mrdesign.errors import MrDesignError

    try:
        r = bound(plant, E1k, E2k, backend=backend, settings=settings)
    except MrDesignError:
        return []
    return observer_starts(plant, r, settings)


def _fall(history: list[float], w: int) -> float | None:
    """The relative fall of γ over the last ``w`` iterations, (γ_{i-w} - γ_i) / γ_{i-w}; None
    before ``w`` iterations."""
    if len(history) <= w:
        return None
    return (history[-1 - w] - history[-1]) / history[-1 - w]


def _iterate(run, progress, i_max, rtol, settings, F, L, gamma, P, history, lmi_history,
             iterates, p1_statuses, auto: bool = False, bound=None,
             flat: tuple[float, str] | None = None):
    """Steps (a) and (b) of Algorithm 1 until i_max, convergence or trouble; appends to the
    histories in place. ``auto`` (design.iterations: auto): also until γ is within
    ``settings.auto_gap`` of ``bound()`` (γ*, when known); ``flat`` (rtol, why): until γ fell
    by less than rtol over ``settings.auto_window`` iterations (``settings.auto_rtol`` with
    auto, ``settings.start_rtol`` for the starts after the first). Returns
    (status, reason, F, L, γ, P) of the last iterate."""
    status, reason = "completed", f"ran all {i_max} iterations"
    if auto:
        reason = (f"ran {i_max} iterations, the most design.iterations: auto runs, and γ was "
                  f"still falling")
    for i in range(i_max):
        proposal = run.propose(P, gamma, i, F, L)
        if proposal is None and run.converged:
            status = "converged"
            reason = (f"iteration {i}: Problem 1 finds no gains with γ below {gamma:.6g} "
                      f"(relative {settings.settled_rtol:g}) for the analysis P: Algorithm 1 "
                      f"has converged")
            return status, reason, F, L, gamma, P
        w = settings.flat_window
        fall = _fall(history, w)
        if proposal is None and fall is not None and fall <= settings.flat_rtol:
            status = "converged"
            reason = (f"iteration {i}: Problem 1 finds no gains with γ below {gamma:.6g}, and γ "
                      f"fell by {fall:.1e} (relative) over the last {w} iterations: "
                      f"Algorithm 1 has converged")
            return status, reason, F, L, gamma, P
        if proposal is None:
            status = "stopped_early"
            reason = (f"iteration {i}: Problem 1 proposed no gains with γ below "
                      f"{gamma:.6g} (see solver.retries); kept the best gains")
            return status, reason, F, L, gamma, P
        Fn, Ln, gn, p1_status = proposal
        try:
            Pn = None
            if run.unextended is not None:
                try:
                    gn_lmi, Pn = run.analysis(Fn, Ln, gn, i + 1, quick=True)
                except SolverError as exc:
                    # the line search's gains: a loop the structured method cannot analyse
                    # (ill-conditioned where Problem 1's own proposal is not); the iterate is
                    # that proposal
                    run.retries.append({"iteration": i + 1, "step": "analysis",
                                        "status": exc.status, "outcome": "the line search's "
                                        "gains not analysed; Problem 1's proposal kept"})
                    Fn, Ln, gn = run.unextended
                    run.methods["line search"]["retreated"] += 1
            if Pn is None:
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
            return status, reason, F, L, gamma, P
        previous = gamma
        F, L, gamma, gamma_lmi, P = Fn, Ln, gn, gn_lmi, Pn
        history.append(gamma)
        lmi_history.append(gamma_lmi)
        iterates.append((F, L, P))
        p1_statuses.append(p1_status)
        if progress:
            progress(i + 1, i_max, gamma)
        w = settings.auto_window
        fall = _fall(history, w)
        if flat is not None and fall is not None and fall <= flat[0]:
            status = "converged"
            change = (f"γ fell by {fall:.1e} (relative)" if fall > 0 else
                      f"γ did not fall (it rose by {-fall:.1e}, relative)" if fall < 0 else
                      "γ did not change")
            reason = (f"{change} over the last {w} iterations, below {flat[0]:g} "
                      f"({flat[1]})")
            return status, reason, F, L, gamma, P
        gamma_star = bound() if auto and bound is not None else None
        if gamma_star is not None and gamma <= gamma_star * (1 + settings.auto_gap):
            status = "converged"
            reason = (f"γ = {gamma:.6g} is within {settings.auto_gap:g} (relative) of the "
                      f"optimality bound γ* = {gamma_star:.6g} (design.iterations: auto)")
            return status, reason, F, L, gamma, P
        if rtol > 0 and previous - gamma <= rtol * previous:
            status = "converged"
            reason = (f"relative decrease of γ {((previous - gamma) / previous):.2e} at "
                      f"iteration {i + 1} is below design.rtol = {rtol:g}")
            return status, reason, F, L, gamma, P
    return status, reason, F, L, gamma, P
