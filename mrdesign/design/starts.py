"""Several starts of Algorithm 1 (``design.starts``), run in parallel; the best verified
design is kept.

Algorithm 1 is a descent method on a non-convex problem: from other initial gains it ends at
another local optimum, and on some plants (the corpus' aircraft models) the best of a few
starts is much closer to γ* than the first. Start 1 starts from the optimality bound's
controller written as observer-based (:func:`mrdesign.design.bound.observer_starts`: exactly,
so at γ*, else approximately) when the bound applies, those gains have the lower norm and one
of the structured analysis' forms solves their loop; the others (and start 1 otherwise) take
their initial gains from Theorems 5.2 and 5.3 in other state weights
(:func:`mrdesign.design.algorithm.start_weights`); everything after is the same algorithm.

Start 0 runs in this process (with the progress callbacks and Ctrl-C handling of a single
start); the others run in spawned worker processes beside it, so on a machine with as many
cores as starts a multi-start design costs about the time of its slowest start. The result is
start j's design with the lowest certified γ among those that verify (the lowest γ when none
does), with ``starts`` listing every start's outcome.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

from mrdesign.design.result import DesignResult
from mrdesign.design.start import NO_HOOKS, OWN, Hooks, run_start, worker_init
from mrdesign.linalg.blas import shared_threads
from mrdesign.settings import DEFAULTS, Settings


def _one(spec, iterations, backend, settings, start, gains=OWN) -> DesignResult:
    return run_start(spec, iterations=iterations, backend=backend, start=start, gains=gains,
                     settings=settings)


def _warm() -> None:
    """A worker's imports, done before its start arrives."""
    import mrdesign.design.start  # noqa: F401


def summary(j: int, r: DesignResult | None, seconds: float, error: str | None = None) -> dict:
    """One start's line in ``DesignResult.starts``."""
    if r is None:
        return {"start": j, "gamma": None, "status": "error", "verified": False,
                "iterations": None, "time_s": seconds, "error": error}
    return {"start": j, "gamma": float(r.gamma), "status": r.status, "verified": bool(r.ok),
            "iterations": r.iterations, "time_s": seconds, "initial": r.initial}


def best(results: list[tuple[int, DesignResult | None]]) -> int:
    """The index (into ``results``) of the verified design with the lowest γ; of the lowest γ
    when none verifies."""
    done = [(i, r) for i, (_, r) in enumerate(results) if r is not None]
    verified = [(i, r) for i, r in done if r.ok]
    pool = verified or done
    return min(pool, key=lambda ir: ir[1].gamma)[0]


def synthesize_starts(spec, *, iterations=None, backend=None, hooks: Hooks = NO_HOOKS,
                      bound_gains=None, settings: Settings = DEFAULTS) -> DesignResult:
    """``spec.design.starts`` starts of Algorithm 1 (module docstring); the kept design carries
    ``starts`` (each start's γ, status, verification, iterations and time) and
    ``start``, its own index. ``bound_gains()`` (blocking: the observer-based readings of
    the bound's controller, perhaps none) gives start 1's candidates; start 1 is submitted
    once it returns. Without it start 1 solves the bound's SDP itself."""
    from mrdesign.errors import MrDesignError

    starts = spec.design.starts
    workers = max(1, min(starts - 1, (os.cpu_count() or 1) - 1))
    settings = shared_threads(settings, workers + 1)
    if not settings.starts.bound_start:
        bound_gains = None
    if multiprocessing.current_process().daemon:
        # a daemonic process (a Dask worker's, a pool's) cannot start processes
        return _in_turn(spec, iterations, backend, hooks, bound_gains, settings)
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=worker_init)
    t0 = time.perf_counter()
    futures = {j: pool.submit(_one, spec, iterations, backend, settings, j)
               for j in range(2 if bound_gains is not None else 1, starts)}
    waiter = None
    if bound_gains is not None:
        # start 1 waits for the bound computed beside the design, in a thread of this process;
        # its worker starts now (spawned from this thread, its imports done while it waits)
        pool.submit(_warm)
        waiter = ThreadPoolExecutor(1, thread_name_prefix="mrdesign-start-1")
        futures = {1: waiter.submit(lambda: pool.submit(_one, spec, iterations, backend,
                                                        settings, 1, bound_gains()).result()),
                   **futures}
    try:
        first = run_start(spec, iterations=iterations, backend=backend, hooks=hooks,
                          settings=settings)
        t_first = time.perf_counter() - t0
        if first.status == "interrupted":
            for f in futures.values():
                f.cancel()
            first.starts = [summary(0, first, t_first)]
            return first
        results, lines = [(0, first)], [summary(0, first, t_first)]
        if hooks.phase and futures:
            hooks.phase(f"waiting for {len(futures)} other start(s)")
        for j, f in futures.items():
            try:
                r = f.result()
                results.append((j, r))
                lines.append(summary(j, r, time.perf_counter() - t0))
            except MrDesignError as exc:          # a start whose initial gains fail
                results.append((j, None))
                lines.append(summary(j, None, time.perf_counter() - t0, str(exc)))
    finally:
        # every start done: the workers are idle and exit cleanly (a pool left to the
        # interpreter's exit leaks its semaphores, and the resource tracker warns about them);
        # else (Ctrl-C, an error) they are stopped here, since they ignore Ctrl-C and an
        # interrupted design does not wait for the other starts
        if all(f.done() for f in futures.values()):
            pool.shutdown(wait=True)
            if waiter is not None:
                waiter.shutdown(wait=True)
        else:
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            if waiter is not None:
                waiter.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()
    return _chosen(results, lines, t0, workers)


def _chosen(results, lines, t0: float, workers: int) -> DesignResult:
    """The kept start's design (:func:`best`) with every start's line."""
    k = best(results)
    chosen = results[k][1]
    chosen.starts = lines
    chosen.start = results[k][0]
    chosen.timings = {**chosen.timings, "total_s": time.perf_counter() - t0,
                      "starts_workers": workers}
    return chosen


def _in_turn(spec, iterations, backend, hooks: Hooks, bound_gains, settings: Settings):
    """The starts one after the other in this process, for a process that cannot start
    others: the same starts with the same settings, so the same designs as in parallel."""
    from mrdesign.errors import MrDesignError

    t0 = time.perf_counter()
    first = run_start(spec, iterations=iterations, backend=backend, hooks=hooks,
                      settings=settings)
    results, lines = [(0, first)], [summary(0, first, time.perf_counter() - t0)]
    if first.status == "interrupted":
        first.starts = lines
        return first
    for j in range(1, spec.design.starts):
        if hooks.phase:
            hooks.phase(f"start {j} of {spec.design.starts - 1} more, in this process")
        gains = bound_gains() if j == 1 and bound_gains is not None else OWN
        try:
            r = _one(spec, iterations, backend, settings, j, gains)
            results.append((j, r))
            lines.append(summary(j, r, time.perf_counter() - t0))
        except MrDesignError as exc:              # a start whose initial gains fail
            results.append((j, None))
            lines.append(summary(j, None, time.perf_counter() - t0, str(exc)))
    return _chosen(results, lines, t0, 0)
