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
  accepted only if its exact norm is not above γ_i by more than ``settings.algorithm.accept_rtol``, which keeps
  the history monotone up to that tolerance. A failed or refused Problem 1 is retried with other
  Clarabel settings, then with a well-centred P (the margin-maximising solution of (A) at
  γ_i (1 + 1e-5)), then with SCS (``settings.clarabel.fallback_backend``), last with another structured
  form's P (:meth:`mrdesign.design.run.Run.propose`); a failed analysis is retried with SCS. If nothing
  helps, the run ends with the best gains: ``converged`` when Problem 1 was solved and found
  nothing below γ for the analysis P, or when γ had stopped falling (by less than
  ``settings.algorithm.flat_rtol`` over ``settings.algorithm.flat_window`` iterations); ``stopped_early`` otherwise.
  ``design.rtol`` stops it when γ decreases by less than that (status ``converged``);
  ``design.iterations: auto`` when γ fell by less than ``settings.algorithm.auto_rtol`` over
  ``settings.algorithm.auto_window`` iterations. Every retry and refusal is recorded in ``retries``.
* An accepted proposal is extended by a line search along its step while the exact norm
  falls (:meth:`mrdesign.design.run.Run.extrapolate`); the extended gains are the iterate.
* ``design.starts`` > 1 runs Algorithm 1 from several initial gains in parallel
  (:mod:`mrdesign.design.starts`, :func:`start_weights`) and keeps the best verified design;
  the starts after the first stop when γ fell by less than ``settings.starts.start_rtol`` over
  ``settings.algorithm.auto_window`` iterations (``settings.starts.flat_starts``).
* Problem 1's M blocks share no variable once P is fixed and are solved as M small SDPs
  (:func:`mrdesign.methods.problem1.problem1`), in worker processes for large problems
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

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

from mrdesign.design.result import DesignResult
from mrdesign.errors import SolverError
from mrdesign.design.start import (Bound, BoundGains, Hooks, Phase, Progress, run_start,
    worker_init)
from mrdesign.linalg.blas import one_blas_thread
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.backends import backend_for_solver
from mrdesign.spec import Spec
from mrdesign.spec.continuous import continuous_hint


def default_workers(M: int, N_d: int, fast: bool = False, settings: Settings = DEFAULTS) -> int:
    """Worker processes for Problem 1's blocks: the CPUs for large problems, else 1; always
    1 with the barrier method (``fast``), which solves all blocks in one batched computation
    in less time than a pool takes to start."""
    if fast:
        return 1
    if M * N_d < settings.algorithm.parallel_min_size:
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
    ``design.iterations: auto`` then also stops when γ is within ``settings.algorithm.auto_gap`` of it
    (start 0 only).
    ``bound_gains()`` gives start 1 the observer-based readings of the bound's controller
    once the bound is done (without it, start 1 solves the bound's SDP itself).
    """
    plant = plant_from_spec(spec)[0]
    fast = (spec.design.fast and (backend or backend_for_solver(spec.design.solver)) == "clarabel"
            and spec.design.formulation == "periodic")
    n = (default_workers(plant.M, plant.N_d, fast, settings) if workers == "auto"
         else max(1, int(workers)))
    if multiprocessing.current_process().daemon:
        n = 1                   # a daemonic process (a Dask worker's) cannot start processes
    with one_blas_thread():
        hooks = Hooks(progress=progress, phase=phase, bound=bound)
        try:
            if spec.models or spec.design.max_rho is not None:
                from mrdesign.design.family import synthesize_family

                return synthesize_family(spec, iterations=iterations, backend=backend,
                                         hooks=hooks, settings=settings)
            if spec.design.starts > 1:
                from mrdesign.design.starts import synthesize_starts

                return synthesize_starts(spec, iterations=iterations, backend=backend,
                                         hooks=hooks, bound_gains=bound_gains,
                                         settings=settings)
            if n == 1 or spec.design.formulation == "cyclic":
                return run_start(spec, iterations=iterations, backend=backend, hooks=hooks,
                                 settings=settings)
            return _synthesize_pool(spec, iterations, backend, n, hooks, settings)
        except SolverError as exc:
            hint = exc.hint or continuous_hint(spec, settings.numerics.continuous_hint_radius)
            if not hint:
                raise
            raise SolverError(exc.what, exc.status, exc.detail, hint) from None


def _synthesize_pool(spec, iterations, backend, n: int, hooks: Hooks,
                     settings: Settings = DEFAULTS) -> DesignResult:
    """One start with Problem 1's blocks in ``n`` worker processes."""
    # spawn, not fork: the parent may hold solver or BLAS threads
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                             initializer=worker_init) as pool:
        return run_start(spec, iterations=iterations, backend=backend, hooks=hooks, pool=pool,
                         n_workers=n, settings=settings)


