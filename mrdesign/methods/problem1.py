"""Problem 1 solved: the batched barrier method, or one Clarabel SDP per block (in worker processes
when given a pool), old gains kept for a block that fails; the cyclic form."""

from __future__ import annotations

import time
from concurrent.futures.process import BrokenProcessPool
from typing import Mapping, NamedTuple

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.lmi.analysis import congruence
from mrdesign.lmi.blocks import margin_for, scatter
from mrdesign.lmi.cyclic import cyclic_problem1_expr
from mrdesign.lmi.problem1 import Problem1, Problem1Structure
from mrdesign.plant.periodic import DesignPlant
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import barrier
from mrdesign.solvers.backends import SolveInfo, make_backend
from mrdesign.solvers.conic import OPTIMAL, OPTIMAL_INACCURATE, solve_psd_conic
from mrdesign.solvers.solution import INFEASIBLE_START
from mrdesign.solvers.ladder import scalar, solve_once


def problem1_barrier(prob: Problem1, ks, structure: Problem1Structure | None = None,
                     settings: Settings = DEFAULTS):
    """Problem 1's blocks ``ks`` by the batched barrier method (:mod:`mrdesign.solvers.barrier`),
    started from the old gains: {k: (F_k, L_k, γ_k², whether it reached the tolerance)}.
    ``structure`` (:class:`Problem1Structure` of these ``ks``) saves building it. Raises
    SolverError (the barrier method's status)."""
    plant, P, F_old, L_old = prob.plant, prob.P, prob.F_old, prob.L_old
    gamma_ref, mu = prob.gamma_ref, prob.mu(settings.lmi.margin_rel)
    N = plant.N_d
    n2, nd = 2 * N, plant.n_d
    o = n2 + nd
    st = structure if structure is not None else Problem1Structure(plant, ks)
    S0 = prob.x0(st.ks, mu)
    a = np.zeros_like(st.b)
    a[:, :, o:] = st.U @ np.swapaxes(P[(st.ks + 1) % plant.M], 1, 2)     # the P_j u_i
    b = st.b
    theta0 = st.gather(F_old, L_old)
    try:
        sol = barrier.problem1_blocks(S0, a, b, slice(n2, o), theta0, st.active,
                                      float(gamma_ref) ** 2, settings)
    except SolverError as exc:
        if exc.status != INFEASIBLE_START:
            raise
        # an ill-conditioned P (`paper-output`: eigenvalues from 1e-6 to 4e5). The slack's
        # margin μI covers its P_j block too, which (A) does not ask for: by the Schur
        # complement on P_j - μI it takes W'P_j(P_j - μI)⁻¹P_jW instead of W'P_jW, a
        # difference of the order of (A)'s own margin where P_j has eigenvalues near 1e-6,
        # so the old gains, inside (A) with its margin μ, are outside. Here the margin is
        # μ/2 on the rows of (A) and none on P_j (the proposal is judged by its exact norm,
        # the margin only keeps the problem strict). And the blocks are solved after the
        # congruence D = diag(T_k, I, T_j) (T'PT = I, :func:`congruence`):
        # D'(slack)D = D'S0D + γ²Jγ - Σθ(D'a b'D + D'b a'D), the same set and, the log-det
        # barrier being invariant under congruence, the same Newton steps in exact
        # arithmetic, with the Cholesky factors of a well-scaled matrix
        S0 = S0.copy()
        S0[:, :o, :o] += 0.5 * mu * np.eye(o)
        S0[:, o:, o:] += mu * np.eye(n2)
        T, _ = congruence(P, settings.analysis.congruence_floor)
        D = np.zeros_like(S0)
        D[:, :n2, :n2] = T[st.ks]
        D[:, n2:o, n2:o] = np.eye(nd)
        D[:, o:, o:] = T[(st.ks + 1) % plant.M]
        sol = barrier.problem1_blocks(np.swapaxes(D, 1, 2) @ S0 @ D, a @ D, b @ D,
                                      slice(n2, o), theta0, st.active,
                                      float(gamma_ref) ** 2, settings)
    g2, theta, done = sol.x[:, 0], sol.x[:, 1:], sol.info["finished"]
    F, L = st.scatter(theta, F_old.shape, L_old.shape)
    return {k: (F[k], L[k], float(g2[r]), bool(done[r])) for r, k in enumerate(st.ks.tolist())}


class Attempt(NamedTuple):
    """One solve of Problem 1 in a run's ladder: the backend and its options, from which P
    (``"analysis"``: the analysis' own, ``"centred"``: the margin-maximising one at γ,
    ``"other form"``: another form of the structured method's), by the barrier method or not."""

    backend: str
    options: Mapping
    P: str
    barrier: bool


def problem1_attempts(backend: str, barrier: bool,
                      settings: Settings = DEFAULTS) -> list[Attempt]:
    """The order in which Algorithm 1 tries Problem 1 at an iteration (the caller skips the
    ones a previous attempt made pointless): with ``barrier`` the barrier method from the
    analysis P, then from a centred P (the analysis P may not certify the old gains strictly:
    Clarabel's feasibility tolerance); then the backend with each of
    ``settings.clarabel.problem1_options``, from the analysis P, then its first two from a
    centred P; then ``settings.clarabel.fallback_backend`` from a centred P; last, with
    ``barrier``, the barrier method from another structured form's P."""
    fallback = settings.clarabel.fallback_backend
    ladder = settings.clarabel.problem1_options[backend]
    attempts = [Attempt(backend, o, "analysis", False) for o in ladder]
    attempts += [Attempt(backend, o, "centred", False) for o in ladder[:2]]
    if backend != fallback:
        attempts.append(Attempt(fallback, settings.clarabel.fallback_options, "centred", False))
    if barrier:
        attempts[:0] = [Attempt(backend, ladder[0], "analysis", True),
                        Attempt(backend, ladder[0], "centred", True)]
        attempts.append(Attempt(backend, ladder[0], "other form", True))
    return attempts


#: status order, best first: the status of a per-block Problem 1 is its worst block's
_STATUS_RANK = {OPTIMAL: 0, OPTIMAL_INACCURATE: 1}


def problem1(prob: Problem1, *, backend: str = "clarabel", per_block: bool = True,
             what: str = "Problem 1", options: dict | None = None, executor=None,
             use_barrier: bool = False, cache: dict | None = None,
             settings: Settings = DEFAULTS):
    """Problem 1: new gains F_k, L_k (structural zeros fixed) for fixed P_k.

    Returns (F (M, m, N_d), L (M, N_d, q), the bound γ, info).

    With P fixed, the k-th block of (A) involves only F_k, L_k and γ², so the paper's problem
    (minimise the common γ²) has a whole face of optimal gains: only the worst block is pinned
    down. We pick one point of that face deliberately: each block gets its own γ_k² and its
    own F_k, L_k, the best for that block; max_k γ_k² is exactly the optimal value of the
    paper's Problem 1 (``per_block=False`` gives its literal form, one SDP). On the paper's
    example this reaches a lower γ in the same number of iterations.

    The blocks are then M independent SDPs, and are solved as such: one small problem per k
    costs about half of what the M blocks cost in one problem (an interior-point iteration
    factors a dense scaling block per cone either way, but converges in fewer iterations on a
    small problem). A block whose solve fails, also when retried with more regularisation
    (``settings.clarabel.block_retry``), keeps its old gains (``prob.F_old``, ``prob.L_old``,
    when given): a valid choice, since the old gains satisfy every block at the old γ. The status is
    the worst block's (``optimal_inaccurate`` when a block kept its old gains). With an
    ``executor`` (a process pool) the blocks are solved in its workers, in as many chunks as
    it has workers; the results are the same.

    A block k with no gain at all (no actuator updated, no sensor read at k) has nothing to
    choose: with P fixed it only bounds its own γ_k, and as a constraint with a single scalar
    variable it is nearly degenerate (Clarabel stops at its first step with a numerical
    error). In the per-block form it is left out; the proposal is verified by its exact norm.

    With ``use_barrier`` (and the old gains) all blocks are solved at once by the batched
    barrier method of :mod:`mrdesign.solvers.barrier`, started from the old gains; if it fails,
    SolverError (the caller's next attempt is Clarabel). ``cache`` (a dict kept by the caller
    for one plant, e.g. one Algorithm 1 run) keeps the blocks' :class:`Problem1Structure`.

    ``gamma_ref`` must be the one the analysis that produced P used, so that the old gains are
    feasible. Problem 1 only *proposes* gains (Algorithm 1 re-verifies them), so an inaccurate
    solve is returned with its status; any other failure raises SolverError.
    """
    if not per_block:
        return _joint(prob, backend, what, options, settings)
    active = prob.active()
    if use_barrier and prob.has_old_gains and active:
        return _by_barrier(prob, active, what, cache, settings)
    mu = prob.mu(settings.lmi.margin_rel)
    solved = None
    if executor is not None and len(active) > 1:
        n = min(executor._max_workers, len(active))
        chunks = [active[i::n] for i in range(n)]
        args = [(prob, c, mu, backend, options, what, settings) for c in chunks]
        try:
            solved = {k: out for part in executor.map(_problem1_chunk, args) for k, out in part}
        except (BrokenProcessPool, RuntimeError, OSError):
            solved = None           # a pool that cannot run: solve here instead
    if solved is None:
        solved = dict(_problem1_chunk((prob, active, mu, backend, options, what, settings)))
    return _gathered(prob, active, solved, what)


def _joint(prob: Problem1, backend: str, what: str, options, settings: Settings):
    """The paper's literal Problem 1: one SDP with the common γ²."""
    plant = prob.plant
    M, N_d, m, q = plant.M, plant.N_d, plant.m, plant.q
    F, L = np.zeros((M, m, N_d)), np.zeros((M, N_d, q))
    mu = prob.mu(settings.lmi.margin_rel)
    be = make_backend(backend, options, settings)
    g = be.scalar_var()
    handles = [prob.expr_block(be, k, mu, g) for k in range(M)]
    be.minimize(g)
    info = solve_once(be, what, allow_inaccurate=True)
    for k, (Fv, Lv) in enumerate(handles):
        _put(be, F, L, plant, k, Fv, Lv)
    return F, L, float(np.sqrt(max(scalar(be, g), 0.0))), info


def _by_barrier(prob: Problem1, active: list[int], what: str, cache, settings: Settings):
    """Every active block at once by the batched barrier method, from the old gains;
    SolverError when it fails."""
    plant = prob.plant
    F = np.zeros((plant.M, plant.m, plant.N_d))
    L = np.zeros((plant.M, plant.N_d, plant.q))
    t0 = time.perf_counter()
    try:
        st = None if cache is None else cache.get(("problem1", tuple(active)))
        if st is None:
            st = Problem1Structure(plant, active)
            if cache is not None:
                cache[("problem1", tuple(active))] = st
        out = problem1_barrier(prob, active, structure=st, settings=settings)
    except SolverError as exc:
        raise SolverError(what, exc.status, f"barrier method: {exc.detail}") from None
    for k, (Fk, Lk, _g2, _done) in out.items():
        F[k], L[k] = Fk, Lk
    bound = max(g2 for _, _, g2, _ in out.values())
    status = OPTIMAL if all(d for *_, d in out.values()) else OPTIMAL_INACCURATE
    return (F, L, float(np.sqrt(max(bound, 0.0))),
            SolveInfo(what, status, time.perf_counter() - t0, "barrier"))


def _gathered(prob: Problem1, active: list[int], solved: dict, what: str):
    """The blocks' solutions into F, L; a failed block keeps its old gains (status
    ``optimal_inaccurate``), or raises SolverError without them."""
    plant = prob.plant
    F = np.zeros((plant.M, plant.m, plant.N_d))
    L = np.zeros((plant.M, plant.N_d, plant.q))
    worst, bound, t_solve, failed = OPTIMAL, 0.0, 0.0, []
    for k in active:
        try:
            out = solved[k]
            if isinstance(out, SolverError):
                raise out
            Fk, Lk, g2, info = out
        except SolverError as exc:
            if not prob.has_old_gains:
                raise SolverError(what, exc.status, f"block k = {k}") from None
            failed.append(k)
            F[k], L[k] = prob.F_old[k], prob.L_old[k]
            worst = OPTIMAL_INACCURATE
            continue
        F[k], L[k] = Fk, Lk
        t_solve += info.solve_time or 0.0
        if _STATUS_RANK.get(info.status, 2) > _STATUS_RANK.get(worst, 2):
            worst = info.status
        bound = max(bound, g2)
    if len(failed) == len(active):
        raise SolverError(what, "numerical_error", "every block failed")
    return F, L, float(np.sqrt(max(bound, 0.0))), SolveInfo(what, worst, t_solve)


def _problem1_chunk(args):
    """Problem 1 blocks ``ks`` (one task of a process pool): [(k, result or SolverError)]."""
    prob, ks, mu, backend, options, what, settings = args
    out = []
    for k in ks:
        try:
            out.append((k, _problem1_solve_block(prob, k, mu, backend, options, what,
                                                 settings)))
        except SolverError as exc:
            out.append((k, exc))
    return out


def _problem1_solve_block(prob: Problem1, k: int, mu: float, backend: str, options, what: str,
                          settings: Settings = DEFAULTS):
    """(F_k, L_k, γ_k², info) of block k alone; with Clarabel from the numpy assembly
    (:meth:`Problem1.conic_block`, retried with ``settings.clarabel.block_retry``), else via
    the backend."""
    plant = prob.plant
    N, m, q = plant.N_d, plant.m, plant.q
    Fk, Lk = np.zeros((m, N)), np.zeros((N, q))
    ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
    if backend == "clarabel":
        data = prob.conic_block(k, mu)
        for extra in ({}, settings.clarabel.block_retry):
            sol = solve_psd_conic(*data, {**(options or {}), **extra},
                                  defaults=settings.clarabel.defaults)
            if sol.status in (OPTIMAL, OPTIMAL_INACCURATE):
                x = sol.x
                Fk[ta, :] = x[1:1 + len(ta) * N].reshape(len(ta), N)
                Lk[:, sa] = x[1 + len(ta) * N:].reshape(N, len(sa))
                return Fk, Lk, float(x[0]), SolveInfo(what, sol.status, sol.time)
        raise SolverError(what, sol.status)
    for extra in ({}, settings.clarabel.block_retry) if backend == "clarabel-expr" else ({},):
        be = make_backend(backend, {**(options or {}), **extra}, settings)
        g = be.scalar_var()
        Fv, Lv = prob.expr_block(be, k, mu, g)
        be.minimize(g)
        try:
            info = solve_once(be, f"{what}, block k = {k}", allow_inaccurate=True)
            break
        except SolverError as exc:
            error = exc
    else:
        raise error
    if Fv is not None:
        Fk[ta, :] = be.value(Fv)
    if Lv is not None:
        Lk[:, sa] = be.value(Lv)
    return Fk, Lk, scalar(be, g), info


def _put(be, F, L, plant, k, Fv, Lv) -> None:
    """Solved F̂_k / L̂_k into F[k], L[k]; inactive rows/columns stay exactly 0.0."""
    if Fv is not None:
        F[k][np.flatnonzero(plant.T[k]), :] = be.value(Fv)
    if Lv is not None:
        L[k][:, np.flatnonzero(plant.S[k])] = be.value(Lv)


def cyclic_problem1(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, P: np.ndarray,
                    gamma_ref: float, backend: str = "clarabel", what: str = "cyclic Problem 1",
                    options: dict | None = None, settings: Settings = DEFAULTS):
    """The paper's Problem 1 (eq. 51) in cyclic form: for the fixed full P̃ of
    :func:`mrdesign.methods.analysis.cyclic_analysis_lmi` (on the paper's [x̃; ẽ] state),
    minimise γ² over the structured F_k, L_k (:func:`mrdesign.lmi.cyclic.cyclic_problem1_expr`).
    Returns (F, L, γ bound, info)."""
    mu = margin_for(gamma_ref, settings.lmi.margin_rel)
    M, N_d, m, q = plant.M, plant.N_d, plant.m, plant.q
    be = make_backend(backend, options, settings)
    Fv, Lv, g = cyclic_problem1_expr(be, plant, E1k, E2k, P, mu)
    info = solve_once(be, what, allow_inaccurate=True)
    F = scatter(be, Fv, plant.T, True, (M, m, N_d))
    L = scatter(be, Lv, plant.S, False, (M, N_d, q))
    return F, L, float(np.sqrt(max(scalar(be, g), 0.0))), info
