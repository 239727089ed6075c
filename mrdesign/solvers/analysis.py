"""The analysis LMI (A) solved: structured method, reduced and congruence-scaled Clarabel solves,
the full problem last; the certificate LMI; the cyclic analysis."""

from __future__ import annotations

from dataclasses import replace as _replace

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.lmi.analysis import (analysis_conic, analysis_expr, certificate_conic,
    certificate_expr, congruence, drop_decoupled)
from mrdesign.lmi.blocks import margin_for, sym
from mrdesign.lmi.cyclic import cyclic_analysis_expr
from mrdesign.solvers import ipm
from mrdesign.solvers.backends import SolveInfo, make_backend
from mrdesign.solvers.conic import (OPTIMAL, OPTIMAL_INACCURATE, SolverCache, ruiz_scaling,
    solve_psd_conic)
from mrdesign.solvers.ladder import conic_with_remedies, scalar, solve_once, solve_with_remedies
from mrdesign.solvers.sparse import CSC

#: the analysis LMI asks for γ² to 1e-7 relative (γ to 5e-8), not Clarabel's default 1e-8:
#: at the optimum of an H∞ LMI strict complementarity typically fails, and Clarabel then stalls
#: between 1e-8 and 1e-7 ("AlmostSolved") on about one solve in ten; feasibility stays at 1e-8
ANALYSIS_SETTINGS = {"clarabel": {"tol_gap_rel": 1e-7}, "clarabel-expr": {"tol_gap_rel": 1e-7},
                     "cvxpy-clarabel": {"tol_gap_rel": 1e-7}}


#: added for the reduced analysis of a stable loop (design.fast): Clarabel's iterative
#: refinement of each KKT solve off, 10 % faster on the paper's example, the same γ to 2e-8
#: there; the full problem with the usual settings remains the fallback
FAST_ANALYSIS_SETTINGS = {"iterative_refinement_enable": False}


#: the reduced analysis of a stable loop solved by :func:`reduced_analysis`: Clarabel's
#: chordal decomposition off (it found nothing but the decoupled rows, now dropped first) and
#: its equilibration replaced by ours, so that ``update`` can reuse one solver across a run.
#: Paper, 61 captured analyses: 14.5 → 12.5 iterations, 24.6 → 21.5 ms each (session 8).
#: Feasibility to 1e-8 (Clarabel's default), then the point moved inside (A) with its margin
#: (:func:`mrdesign.solvers.ipm.restore_margin`): 13.1 → 12.1 iterations, and Problem 1 from
#: that P takes 8 % fewer barrier steps (session 9; at 1e-9 the points were outside (A) too,
#: by a median 6.5 μ, with only P ≽ μI checked)
REUSE_SETTINGS = {"chordal_decomposition_enable": False, "equilibrate_enable": False,
                  "tol_feas": 1e-8}


#: a point of the structured analysis (mrdesign.solvers.ipm) is used when its γ is within
#: this of the exact lifted norm (the optimum), after it has been moved into the LMI's set.
#: 1e-5 until session 7 refused every point on some N = 8 loops (moved inside, their γ was
#: 1.0-2.4e-5 above the norm; random n = 4, M = 12, seed 12: 5.02 s and gap to the bound
#: 1.02266 with Clarabel, 4.16 s and 1.02135 with all 61 structured at 1e-4)
STRUCTURED_GAMMA_RTOL = 1e-4


#: the reduced analysis is solved again in congruence-scaled coordinates
#: (:func:`congruence_analysis`) when its point, moved inside (A), is this far above the
#: exact norm, or the solve was not optimal. The paper's 61 analyses: at most 1.7e-6 (never
#: again); `paper-output`'s: 3e-3 to 700x, and all but 3 not optimal, before (session 12)
CONGRUENCE_GAMMA_RTOL = 1e-4


#: at most this many congruence-scaled solves per analysis, each from the previous one's P,
#: until one is within CONGRUENCE_GAMMA_RTOL of the norm, or one that solved did not improve
#: an optimal point (session 15: on `paper-output` no pass after such a one was better; on
#: the n = 12 sweep row two more passes of 30 s each were worse, 439.7 and 493.4 against 435.2)
CONGRUENCE_PASSES = 3


#: the weight of Σ tr X_k in the congruence-scaled analysis, relative to γ_ref² per state
CONGRUENCE_TRACE = 1e-7




#: the certificate is computed at γ_c = γ (1 + rtol), the first of these that verifies
CERTIFICATE_RTOLS = (1e-6, 1e-5, 1e-4, 1e-3)


def reduced_analysis(Acl, Bcl, E1k, E2k, mu: float, settings: dict, reuse, margin=None,
                      trace_weight: float = 0.0):
    """The reduced analysis (no P cones, decoupled rows dropped, :func:`drop_decoupled`)
    equilibrated here (:func:`mrdesign.solvers.conic.ruiz_scaling`) and solved by Clarabel with
    chordal decomposition and its own equilibration off, so that one solver serves the whole
    run (``reuse``, a :class:`mrdesign.solvers.conic.SolverCache`). ``trace_weight`` w: minimise
    γ² + w Σ_k tr P_k instead (:func:`congruence_analysis`). (status, x, time)."""
    q, A, b, sizes = drop_decoupled(analysis_conic(Acl, Bcl, E1k, E2k, mu, False, margin),
                                     Acl, Bcl, E1k, E2k)
    if trace_weight:
        M, N, _ = Acl.shape
        iu, ju = np.triu_indices(N)
        q = q.copy()
        q[:M * iu.size] = np.tile(np.where(iu == ju, trace_weight, 0.0), M)
    d, e = ruiz_scaling(A, sizes)
    rows, cols, vals = A.coo()
    As = CSC(A.shape, A.indptr, rows, vals * d[cols] * e[rows])
    qs = q * d
    qs = qs / max(float(np.abs(qs).max()), 1e-300)
    status, x, t = solve_psd_conic(qs, As, b * e, sizes, {**settings, **REUSE_SETTINGS},
                                   reuse=reuse)
    return status, (None if x is None else x * d), t


def congruence_analysis(Acl, Bcl, E1k, E2k, mu: float, P_ref: np.ndarray, settings: dict,
                         gamma_ref: float = 1.0):
    """The reduced analysis in the coordinates ξ_k = T_k⁻¹x_k of :func:`congruence` (P_ref):
    the loop T_{k+1}⁻¹Acl_kT_k, T_{k+1}⁻¹Bcl_k, E1_kT_k, whose X_k = T_k'P_kT_k are near I
    when P_ref is near the optimum, and the same set: -(A)_k ≽ μI becomes ≽ μ diag(T_k'T_k, I).
    Solved as :func:`reduced_analysis` (a new solver: the pattern is dense), moved inside
    there by both :func:`mrdesign.solvers.ipm.restore_state_blocks` and
    :func:`mrdesign.solvers.ipm.restore_margin` (their Lyapunov direction now shaped like
    P_ref), each mapped back, P_k = T_k⁻ᵀX_kT_k⁻¹, and moved inside again if the rounding of
    the map left it outside; the one with the lower γ is kept. (status, y = (P, γ²) packed,
    or None, time, the solver's P mapped back: the reference of another pass).

    The objective is γ² + w Σ tr X_k, w = :data:`CONGRUENCE_TRACE` γ_ref²/(M N): the optimum
    is a face with unbounded directions (modes the noise barely reaches), along which X
    drifted to 1e6 and the mapped-back P to 1e12, beyond what double precision can check;
    at X ≈ I the term is CONGRUENCE_TRACE of γ².

    For an ill-conditioned P (`paper-output`: eigenvalues from 1e-6 to 4e5) Clarabel's point
    in the original coordinates is outside (A) by far more than μ, and moving it inside along
    the identity-shaped direction costs γ 3e-3 to 700x relative; here a median 2e-5
    (session 12)."""
    M, N, _ = Acl.shape
    s = N + Bcl.shape[2]
    T, Ti = congruence(P_ref)
    nxt = (np.arange(M) + 1) % M
    At, Bt, E1t = Ti[nxt] @ Acl @ T, Ti[nxt] @ Bcl, E1k @ T
    margin = np.zeros((M, s, s))
    margin[:, :N, :N] = np.swapaxes(T, 1, 2) @ T
    margin[:, N:, N:] = np.eye(s - N)
    w = CONGRUENCE_TRACE * max(1.0, float(gamma_ref)) ** 2 / (M * N)
    status, x, t = reduced_analysis(At, Bt, E1t, E2k, mu, settings, None, margin, w)
    if status != OPTIMAL or x is None or not np.all(np.isfinite(x)):
        return status, None, t, None
    scaled = ipm.AnalysisLMI(At, Bt, E1t, E2k, mu, margin)
    lmi = ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    X, _ = scaled.unpack(x)
    P_raw = np.swapaxes(Ti, 1, 2) @ X @ Ti
    best = None
    for restore in (ipm.restore_state_blocks, ipm.restore_margin):
        y = restore(scaled, x)
        if y is None:
            continue
        X, g2 = scaled.unpack(y)
        y = lmi.pack(np.swapaxes(Ti, 1, 2) @ X @ Ti, g2)
        # the map back rounds: inside in the original coordinates too (a γ² bump, or a tiny
        # move of P)
        yi = ipm.inside(lmi, y)
        y = yi if yi is not None else ipm.restore_state_blocks(lmi, y)
        if y is not None and (best is None or y[-1] < best[-1]):
            best = y
    return status, best, t, P_raw


def analysis_lmi(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
                 gamma_ref: float | None = None, backend: str = "clarabel",
                 what: str = "analysis LMI (A)", settings: dict | None = None,
                 allow_inaccurate: bool = False, stable: bool = False,
                 structured: bool = True, reuse: SolverCache | None = None,
                 P_prev: np.ndarray | None = None):
    """min γ² s.t. (A), k = 0..M-1, for the closed loop (Acl, Bcl): (γ, P (M, N, N), info).

    ``gamma_ref`` sets the margin μ (module docstring); without it, γ_ref is the lifted H∞
    norm of the loop (METHOD §9), or 1 when the loop is unstable (then (A) is infeasible).

    ``stable=True`` (the caller knows the loop is stable, e.g. from its finite lifted norm)
    leaves out the implied P_k ≽ μI cones (:func:`analysis_conic`), on every backend; the P
    found is checked against μ, and the full problem solved if it falls short. Loops with
    N >= :func:`mrdesign.solvers.ipm.min_states` states are then solved by the structured
    method of :mod:`mrdesign.solvers.ipm` first, unless ``structured=False``; when it fails
    and Clarabel solves the problem, ``info.method`` is "clarabel after structured".

    Clarabel solves the reduced problem first in the form of :func:`reduced_analysis`
    (decoupled rows dropped, equilibrated here, one solver for a whole run when ``reuse``, a
    :class:`mrdesign.solvers.conic.SolverCache`, is given: the results are the same without it); if
    that is not optimal, or its P misses the margin, with its chordal decomposition and
    equilibration as before, then the full problem. The reduced problem's point is moved
    inside (A), margin μ kept, and given the least γ for its P
    (:func:`mrdesign.solvers.ipm.restore_margin`): Clarabel's feasibility tolerance leaves it
    outside by some μ. When that point is more than :data:`CONGRUENCE_GAMMA_RTOL` above
    ``gamma_ref`` (the exact norm) or the solve is not optimal, the problem is solved again in
    congruence-scaled coordinates (:func:`congruence_analysis`, up to
    :data:`CONGRUENCE_PASSES` times, not after a pass that did not improve an optimal
    point) from Clarabel's P, or from ``P_prev`` (the previous
    analysis' P) when Clarabel gave none; the better point is kept, and ``info.method`` then
    ends in " (congruence-scaled)".
    """
    if gamma_ref is None:
        from mrdesign.plant.lifting import lifted_norm

        gamma_ref = lifted_norm(Acl, Bcl, E1k, E2k)
        if not np.isfinite(gamma_ref):
            gamma_ref = 1.0
    mu = margin_for(gamma_ref)
    M, N, _ = Acl.shape

    base = {**ANALYSIS_SETTINGS.get(backend, {}), **(settings or {})}
    remedies = None if settings is None else ({},)
    if backend == "clarabel":
        # the same problem assembled in numpy straight into Clarabel's form (no expression
        # layer: 10-20x less assembly time); tests compare it with the expression path
        npar = N * (N + 1) // 2
        iu, ju = np.triu_indices(N)

        def unpack(x):
            Pv = np.zeros((M, N, N))
            Pv[:, iu, ju] = x[:M * npar].reshape(M, npar)
            Pv[:, ju, iu] = Pv[:, iu, ju]
            return Pv

        method = "clarabel"
        if (structured and stable and settings is None and N >= ipm.min_states()
                and M >= 3):
            method = "clarabel after structured"
            # large problems: the structured method (its module docstring); Clarabel when it
            # fails or its point does not keep the margins
            try:
                g2, Pv, _, elapsed, zmin = ipm.analysis(Acl, Bcl, E1k, E2k, mu)
                # kept if feasible (margins, in numpy) and optimal: its γ at the exact norm
                if (zmin >= -0.5 * mu
                        and np.sqrt(max(g2, 0.0)) <= gamma_ref * (1 + STRUCTURED_GAMMA_RTOL)
                        and np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6)):
                    return (float(np.sqrt(max(g2, 0.0))), Pv,
                            SolveInfo(what, OPTIMAL, elapsed, "structured"))
            except ipm.StructuredError:
                pass
        if stable and settings is None:
            fast = {**base, **FAST_ANALYSIS_SETTINGS}
            status, x, t = reduced_analysis(Acl, Bcl, E1k, E2k, mu, fast, reuse)
            raw = x
            if status == OPTIMAL:
                # Clarabel's point is outside (A) by up to its feasibility tolerance: moved
                # inside, margin μ kept (:data:`REUSE_SETTINGS`)
                x = ipm.restore_margin(
                    ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu), x)
            if raw is not None and not np.all(np.isfinite(raw)):
                raw = None
            if ((raw is not None or P_prev is not None)
                    and (status != OPTIMAL or x is None
                         or x[-1] > (gamma_ref * (1 + CONGRUENCE_GAMMA_RTOL)) ** 2)):
                # an ill-conditioned P: the same problem again in coordinates where it is
                # near I (:func:`congruence_analysis`) for Clarabel's P, or the previous
                # analysis' without one; kept if it is the better point
                P_ref = unpack(raw) if raw is not None else P_prev
                scaled_method = f"{method} (congruence-scaled)"
                for _ in range(CONGRUENCE_PASSES):
                    st2, y2, t2, P_next = congruence_analysis(Acl, Bcl, E1k, E2k, mu, P_ref,
                                                               fast, gamma_ref)
                    t += t2
                    optimal_before = status == OPTIMAL and x is not None
                    if y2 is not None and (not optimal_before or y2[-1] < x[-1]):
                        status, x, method = st2, y2, scaled_method
                    if status == OPTIMAL and x is not None and x[-1] <= (
                            gamma_ref * (1 + CONGRUENCE_GAMMA_RTOL)) ** 2:
                        break
                    if optimal_before and y2 is not None and x is not y2:
                        # a solved pass that did not improve an optimal point: a next one
                        # from its P has not either (`paper-output`: never), and each costs
                        # a new solver (the n = 12 sweep row: 30 s)
                        break
                    # the next pass from this one's P, or the previous analysis' if it gave
                    # none (a badly scaled reference: Clarabel's max_iterations)
                    if P_next is None and P_ref is not P_prev:
                        P_next = P_prev
                    if P_next is None:
                        break
                    P_ref = P_next
            if x is not None and status == OPTIMAL:
                Pv = unpack(x)
                if np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
                    return (float(np.sqrt(max(x[M * npar], 0.0))), Pv,
                            SolveInfo(what, OPTIMAL, t, method))
        if stable:
            try:
                x, info = conic_with_remedies(analysis_conic(Acl, Bcl, E1k, E2k, mu, False),
                                               {**base, **FAST_ANALYSIS_SETTINGS}, what,
                                               allow_inaccurate, remedies)
                Pv = unpack(x)
                if np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
                    return (float(np.sqrt(max(x[M * npar], 0.0))), Pv,
                            _replace(info, method=method))
            except SolverError:
                pass                      # the full problem below
        x, info = conic_with_remedies(analysis_conic(Acl, Bcl, E1k, E2k, mu), base, what,
                                       allow_inaccurate, remedies)
        return (float(np.sqrt(max(x[M * npar], 0.0))), unpack(x),
                _replace(info, method=method))

    for p_cones in ((False, True) if stable else (True,)):
        try:
            be, (P, g), info = solve_with_remedies(
                lambda be: analysis_expr(be, Acl, Bcl, E1k, E2k, mu, p_cones), backend,
                {**ANALYSIS_SETTINGS.get(backend, {}), **(settings or {})}, what,
                allow_inaccurate, None if settings is None else ({},))
        except SolverError:
            if p_cones:
                raise
            continue
        Pv = np.stack([sym(be.value(Pk)) for Pk in P])
        if p_cones or np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
            return float(np.sqrt(max(scalar(be, g), 0.0))), Pv, info


def certificate_lmi(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
                    gamma: float, backend: str = "clarabel", time_limit: float | None = None):
    """A well-centred certificate of ‖G‖ < γ: max t s.t. (A) ≼ -t·I and P_k ≽ t·I at this γ.

    At a γ slightly above the analysis optimum the LMI has an interior, and the maximiser of
    the smallest eigenvalue margin sits well inside it, so the numpy check of the returned P is
    robust. Returns (P (M, N, N), t, info); t <= 0 means γ could not be certified.
    ``time_limit`` (s, "clarabel" backend) stops the solve there (status time_limit).
    """
    M, N, _ = Acl.shape
    g2 = float(gamma) ** 2
    if backend == "clarabel":            # numpy assembly (tested against the expression path)
        q, A, b, sizes = certificate_conic(Acl, Bcl, E1k, E2k, g2)
        status, x, t_s = solve_psd_conic(q, A, b, sizes,
                                         {} if time_limit is None else {"time_limit": time_limit})
        info = SolveInfo("certificate LMI (A)", status, t_s)
        if status not in (OPTIMAL, OPTIMAL_INACCURATE):
            raise SolverError("certificate LMI (A)", status)
        npar = N * (N + 1) // 2
        iu, ju = np.triu_indices(N)
        Pv = np.zeros((M, N, N))
        Pv[:, iu, ju] = x[:M * npar].reshape(M, npar)
        Pv[:, ju, iu] = Pv[:, iu, ju]
        return Pv, float(x[M * npar]), info
    be = make_backend(backend)
    P, t = certificate_expr(be, Acl, Bcl, E1k, E2k, g2)
    # an inaccurate solve is fine here: the returned P is judged by its numpy eigenvalues
    info = solve_once(be, "certificate LMI (A)", allow_inaccurate=True)
    Pv = np.stack([sym(be.value(Pk)) for Pk in P])
    return Pv, scalar(be, t), info


def cyclic_analysis_lmi(AG: np.ndarray, BG: np.ndarray, CG: np.ndarray, DG: np.ndarray,
                        gamma_ref: float, backend: str = "clarabel",
                        what: str = "cyclic analysis LMI (Theorem 5.1 (iii))",
                        allow_inaccurate: bool = False, settings: dict | None = None):
    """min γ² s.t. [[Ã'P̃Ã - P̃ + C̃'C̃, Ã'P̃B̃ + C̃'D̃], [·, B̃'P̃B̃ + D̃'D̃ - γ²I]] ≺ 0, P̃ ≻ 0,
    with one full P̃ of the size of Ã (the paper's formulation; slow beyond small M;
    :func:`mrdesign.lmi.cyclic.cyclic_analysis_expr`). Returns (γ, P̃, info)."""
    mu = margin_for(gamma_ref)
    be, (P, g), info = solve_with_remedies(
        lambda be: cyclic_analysis_expr(be, AG, BG, CG, DG, mu), backend,
        {**ANALYSIS_SETTINGS.get(backend, {}), **(settings or {})}, what, allow_inaccurate)
    return float(np.sqrt(max(scalar(be, g), 0.0))), sym(be.value(P)), info
