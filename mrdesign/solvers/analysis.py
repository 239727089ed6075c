"""The analysis LMI (A) solved: structured method, reduced and congruence-scaled Clarabel solves,
the full problem last; the certificate LMI; the cyclic analysis.

The analysis asks Clarabel for γ² to 1e-7 relative (``Settings.analysis_options``), not its
default 1e-8: at the optimum of an H∞ LMI strict complementarity typically fails, and Clarabel
then stalls between 1e-8 and 1e-7 ("AlmostSolved") on about one solve in ten. The reduced
analysis of a stable loop runs without iterative refinement (``fast_analysis_options``: 10 %
faster, the same γ to 2e-8 on the paper) and, so that one solver serves a whole run through
Clarabel's ``update``, without chordal decomposition and with our equilibration
(``reuse_options``); its point is then moved inside (A) with its margin
(:func:`mrdesign.solvers.ipm.restore_margin`), as Clarabel's feasibility tolerance leaves it
outside by some μ."""

from __future__ import annotations

from dataclasses import replace as _replace

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.lmi.analysis import (analysis_conic, analysis_expr, certificate_conic,
    certificate_expr, congruence, drop_decoupled)
from mrdesign.lmi.blocks import margin_for, sym
from mrdesign.lmi.cyclic import cyclic_analysis_expr
from mrdesign.plant.riccati import periodic_riccati
from mrdesign.solvers import ipm
from mrdesign.solvers.backends import CLARABEL_BACKENDS, SolveInfo, make_backend
from mrdesign.solvers.conic import (OPTIMAL, OPTIMAL_INACCURATE, SolverCache, ruiz_scaling,
    solve_psd_conic)
from mrdesign.solvers.ladder import conic_with_remedies, scalar, solve_once, solve_with_remedies
from mrdesign.solvers.sparse import CSC

def _base_options(backend: str, options: dict | None, settings: Settings) -> dict:
    """The analysis' solver options: ``settings.analysis_options`` for Clarabel's backends,
    then ``options``."""
    base = settings.analysis_options if backend in CLARABEL_BACKENDS else {}
    return {**base, **(options or {})}


def reduced_analysis(Acl, Bcl, E1k, E2k, mu: float, options: dict, reuse, margin=None,
                     trace_weight: float = 0.0, settings: Settings = DEFAULTS):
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
    status, x, t = solve_psd_conic(qs, As, b * e, sizes, {**options, **settings.reuse_options},
                                   reuse=reuse, defaults=settings.clarabel_defaults)
    return status, (None if x is None else x * d), t


def congruence_analysis(Acl, Bcl, E1k, E2k, mu: float, P_ref: np.ndarray, options: dict,
                        gamma_ref: float = 1.0, settings: Settings = DEFAULTS):
    """The reduced analysis in the coordinates ξ_k = T_k⁻¹x_k of :func:`congruence` (P_ref):
    the loop T_{k+1}⁻¹Acl_kT_k, T_{k+1}⁻¹Bcl_k, E1_kT_k, whose X_k = T_k'P_kT_k are near I
    when P_ref is near the optimum, and the same set: -(A)_k ≽ μI becomes ≽ μ diag(T_k'T_k, I).
    Solved as :func:`reduced_analysis` (a new solver: the pattern is dense), moved inside
    there by both :func:`mrdesign.solvers.ipm.restore_state_blocks` and
    :func:`mrdesign.solvers.ipm.restore_margin` (their Lyapunov direction now shaped like
    P_ref), each mapped back, P_k = T_k⁻ᵀX_kT_k⁻¹, and moved inside again if the rounding of
    the map left it outside; the one with the lower γ is kept. (status, y = (P, γ²) packed,
    or None, time, the solver's P mapped back: the reference of another pass).

    The objective is γ² + w Σ tr X_k, w = ``settings.congruence_trace`` γ_ref²/(M N): the
    optimum is a face with unbounded directions (modes the noise barely reaches), along which
    X drifts to 1e6 and the mapped-back P to 1e12 without it, beyond what double precision can
    check; at X ≈ I the term is ``congruence_trace`` of γ².

    For an ill-conditioned P (`paper-output`: eigenvalues from 1e-6 to 4e5) Clarabel's point
    in the original coordinates is outside (A) by far more than μ, and moving it inside along
    the identity-shaped direction costs γ 3e-3 to 700x relative; here a median 2e-5."""
    M, N, _ = Acl.shape
    s = N + Bcl.shape[2]
    T, Ti = congruence(P_ref, settings.congruence_floor)
    nxt = (np.arange(M) + 1) % M
    At, Bt, E1t = Ti[nxt] @ Acl @ T, Ti[nxt] @ Bcl, E1k @ T
    margin = np.zeros((M, s, s))
    margin[:, :N, :N] = np.swapaxes(T, 1, 2) @ T
    margin[:, N:, N:] = np.eye(s - N)
    w = settings.congruence_trace * max(1.0, float(gamma_ref)) ** 2 / (M * N)
    status, x, t = reduced_analysis(At, Bt, E1t, E2k, mu, options, None, margin, w, settings)
    if status != OPTIMAL or x is None or not np.all(np.isfinite(x)):
        return status, None, t, None
    scaled = ipm.AnalysisLMI(At, Bt, E1t, E2k, mu, margin)
    lmi = ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    X, _ = scaled.unpack(x)
    P_raw = np.swapaxes(Ti, 1, 2) @ X @ Ti
    best = None
    for restore in (ipm.restore_state_blocks, ipm.restore_margin):
        y = restore(scaled, x, settings)
        if y is None:
            continue
        X, g2 = scaled.unpack(y)
        y = lmi.pack(np.swapaxes(Ti, 1, 2) @ X @ Ti, g2)
        # the map back rounds: inside in the original coordinates too (a γ² bump, or a tiny
        # move of P)
        yi = ipm.inside(lmi, y)
        y = yi if yi is not None else ipm.restore_state_blocks(lmi, y, settings)
        if y is not None and (best is None or y[-1] < best[-1]):
            best = y
    return status, best, t, P_raw


def _structured_congruence(Acl, Bcl, E1k, E2k, mu: float, P_ref: np.ndarray, scale: float,
                           settings: Settings):
    """The structured method on the analysis in the coordinates ξ_k = T_k⁻¹x_k of
    :func:`congruence` (P_ref) (as :func:`congruence_analysis` does for Clarabel: the same
    set, margin μ diag(T_k'T_k, I)), its P mapped back, P_k = T_k⁻ᵀX_kT_k⁻¹, and moved inside
    in the original coordinates. (γ², P, seconds, min eigenvalue of the blocks there);
    :class:`mrdesign.solvers.ipm.StructuredError` when it fails."""
    M, N, _ = Acl.shape
    s = N + Bcl.shape[2]
    T, Ti = congruence(P_ref, settings.congruence_floor)
    nxt = (np.arange(M) + 1) % M
    margin = np.zeros((M, s, s))
    margin[:, :N, :N] = np.swapaxes(T, 1, 2) @ T
    margin[:, N:, N:] = np.eye(s - N)
    g2, X, _, elapsed, _ = ipm.analysis(Ti[nxt] @ Acl @ T, Ti[nxt] @ Bcl, E1k @ T, E2k, mu,
                                        settings, scale=scale, margin=margin)
    lmi = ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    y0 = lmi.pack(np.swapaxes(Ti, 1, 2) @ X @ Ti, g2)
    y = ipm.inside(lmi, y0)
    if y is None:
        y = ipm.restore_state_blocks(lmi, y0, settings)
    if y is None:
        raise ipm.StructuredError("its point could not be moved inside the LMI")
    P, g2 = lmi.unpack(y)
    zmin = float(np.linalg.eigvalsh(lmi.C + lmi.adj(y))[:, 0].min())
    return g2, P, elapsed, zmin


def _moved_inside(Acl, Bcl, E1k, E2k, mu: float, P: np.ndarray, g2: float,
                  settings: Settings) -> tuple[float, np.ndarray]:
    """(γ, P) of a solver's point moved inside (A) with its margin
    (:func:`mrdesign.solvers.ipm.restore_margin`): a point outside by the solver's tolerance
    can have a γ below the exact norm (an ill-conditioned loop, P up to 1e5 beside
    A_k'P A_k - P of 1e-3 of it). The point as it is when it cannot be moved (an unstable
    loop)."""
    lmi = ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    y0 = lmi.pack(P, max(float(g2), 0.0))
    best = ipm.inside(lmi, y0)
    if best is None:
        # the cheaper in γ of the two moves (restore_state_blocks: the least γ² over P + tP0;
        # restore_margin: along P0 by the whole violation)
        for restore in (ipm.restore_state_blocks, ipm.restore_margin):
            y = restore(lmi, y0, settings)
            if y is not None and (best is None or y[-1] < best[-1]):
                best = y
    if best is None:
        return float(np.sqrt(max(float(g2), 0.0))), P
    P, g2 = lmi.unpack(best)
    return float(np.sqrt(max(g2, 0.0))), P


def analysis_lmi(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
                 gamma_ref: float | None = None, backend: str = "clarabel",
                 what: str = "analysis LMI (A)", options: dict | None = None,
                 allow_inaccurate: bool = False, stable: bool = False,
                 structured: bool = True, reuse: SolverCache | None = None,
                 P_prev: np.ndarray | None = None, structured_first: str | None = None,
                 structured_only: bool | str = False, settings: Settings = DEFAULTS):
    """min γ² s.t. (A), k = 0..M-1, for the closed loop (Acl, Bcl): (γ, P (M, N, N), info).

    ``gamma_ref`` sets the margin μ (module docstring); without it, γ_ref is the lifted H∞
    norm of the loop (docs/method.md §9), or 1 when the loop is unstable (then (A) is infeasible).

    ``stable=True`` (the caller knows the loop is stable, e.g. from its finite lifted norm)
    leaves out the implied P_k ≽ μI cones (:func:`analysis_conic`), on every backend; the P
    found is checked against μ, and the full problem solved if it falls short. Loops with
    N >= :func:`mrdesign.solvers.ipm.min_states` states are then solved by the structured
    method of :mod:`mrdesign.solvers.ipm` first, unless ``structured=False``, in up to four
    forms (``info.method`` names the one used): "structured", as it is; "structured
    (noise-scaled)" (``settings.ipm_noise_scaling``, γ_ref > 1), with the noise inputs scaled
    by a power of 2 near 1/γ_ref (:func:`mrdesign.solvers.ipm.analysis`); "structured
    (congruence-scaled)" (``settings.ipm_congruence``, with ``P_prev``), in the coordinates
    where P_prev is I (:func:`_structured_congruence`); "structured (Riccati-scaled)"
    (``settings.ipm_riccati``), in those of the periodic bounded-real Riccati solution at
    γ_ref (1 + ``ipm_riccati_margin``) (:func:`mrdesign.plant.riccati.periodic_riccati`: a P
    of the right shape when there is no previous one, or it is far from the loop's).
    ``structured_first`` (the form that worked last) is tried first; on loops with Schur
    blocks of ``settings.hsd_single_from`` unknowns or more (those the compiled method factors
    in single precision) the congruence-scaled form comes before it
    (``settings.ipm_congruence_first``). A form's point is used
    when it is feasible (in numpy) and its γ within ``settings.structured_gamma_rtol`` of
    γ_ref; when no form's is, the best feasible one within ``structured_keep_rtol``
    (where the margin μ itself lifts the optimum: a loop with slow modes, whose states the
    noise drives far, adds μ|x|² to the norm). When all fail and Clarabel solves the
    problem, ``info.method`` is "clarabel after structured". ``structured_only`` tries the
    first form alone (``"all"``: every form) and raises SolverError (status "structured
    failed") when it fails, for a caller with a cheaper alternative.

    Clarabel solves the reduced problem first in the form of :func:`reduced_analysis`
    (decoupled rows dropped, equilibrated here, one solver for a whole run when ``reuse``, a
    :class:`mrdesign.solvers.conic.SolverCache`, is given: the results are the same without it); if
    that is not optimal, or its P misses the margin, with its chordal decomposition and
    equilibration as before, then the full problem. The reduced problem's point is moved
    inside (A), margin μ kept, and given the least γ for its P
    (:func:`mrdesign.solvers.ipm.restore_margin`): Clarabel's feasibility tolerance leaves it
    outside by some μ. When that point is more than ``settings.congruence_gamma_rtol`` above
    ``gamma_ref`` (the exact norm) or the solve is not optimal, the problem is solved again in
    congruence-scaled coordinates (:func:`congruence_analysis`, up to
    ``settings.congruence_passes`` times, not after a pass that did not improve an optimal
    point: a next one from its P has not either, and each costs a new solver) from Clarabel's
    P, or from ``P_prev`` (the previous analysis' P) when Clarabel gave none; the better point
    is kept, and ``info.method`` then ends in " (congruence-scaled)".

    ``options`` (solver options) replace the whole ladder by one solve with them; a
    structured-method point is kept when its γ is within ``settings.structured_gamma_rtol``
    of ``gamma_ref``.
    """
    if gamma_ref is None:
        from mrdesign.plant.lifting import lifted_norm

        gamma_ref = lifted_norm(Acl, Bcl, E1k, E2k, settings=settings)
        if not np.isfinite(gamma_ref):
            gamma_ref = 1.0
    mu = margin_for(gamma_ref, settings.margin_rel)
    M, N, _ = Acl.shape

    base = _base_options(backend, options, settings)
    remedies = None if options is None else ({},)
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
        if structured and stable and options is None and N >= ipm.min_states(settings):
            method = "clarabel after structured"
            # large problems: the structured method (its module docstring); Clarabel when it
            # fails or its point does not keep the margins
            sc = ipm.noise_scale(gamma_ref) if settings.ipm_noise_scaling else 1.0
            # the forms tried: as it is; with the noise scaled (a loop with a large γ can
            # fail where that form is solved); in the congruence coordinates of the previous
            # analysis' P (an ill-conditioned P: X_k near I there)
            forms = ["structured"]
            if sc != 1.0:
                forms.append("structured (noise-scaled)")
            if P_prev is not None and P_prev.shape == (M, N, N) and settings.ipm_congruence:
                forms.append("structured (congruence-scaled)")
            if settings.ipm_riccati:
                forms.append("structured (Riccati-scaled)")
            if structured_first in forms:
                forms.remove(structured_first)
                forms.insert(0, structured_first)
            if (settings.ipm_congruence_first and 0 < settings.hsd_single_from <= npar
                    and "structured (congruence-scaled)" in forms):
                forms.remove("structured (congruence-scaled)")
                forms.insert(0, "structured (congruence-scaled)")
            if structured_only and structured_only != "all":
                forms = forms[:1]
            spent = 0.0
            kept = None             # the best feasible point within structured_keep_rtol
            for form in forms:
                try:
                    if form == "structured (congruence-scaled)":
                        g2, Pv, elapsed, zmin = _structured_congruence(
                            Acl, Bcl, E1k, E2k, mu, P_prev, sc, settings)
                    elif form == "structured (Riccati-scaled)":
                        P_ref = periodic_riccati(Acl, Bcl, E1k, E2k,
                                                 gamma_ref * (1 + settings.ipm_riccati_margin))
                        g2, Pv, elapsed, zmin = _structured_congruence(
                            Acl, Bcl, E1k, E2k, mu, P_ref, sc, settings)
                    else:
                        g2, Pv, _, elapsed, zmin = ipm.analysis(
                            Acl, Bcl, E1k, E2k, mu, settings,
                            scale=sc if form == "structured (noise-scaled)" else 1.0)
                except (ipm.StructuredError, np.linalg.LinAlgError):
                    continue
                spent += elapsed
                # used if feasible (margins, in numpy) and optimal: its γ at the exact norm
                g = float(np.sqrt(max(g2, 0.0)))
                if zmin < -0.5 * mu or np.linalg.eigvalsh(Pv)[:, 0].min() < mu * (1 - 1e-6):
                    continue
                if g <= gamma_ref * (1 + settings.structured_gamma_rtol):
                    return g, Pv, SolveInfo(what, OPTIMAL, spent, form)
                if (g <= gamma_ref * (1 + settings.structured_keep_rtol)
                        and (kept is None or g < kept[0])):
                    kept = (g, Pv, form)
            if kept is not None:
                # near the optimum, where the exact one is out of every form's reach (a loop
                # whose P spans many decades, on which Clarabel does far worse)
                return kept[0], kept[1], SolveInfo(what, OPTIMAL, spent, kept[2])
            if structured_only:
                raise SolverError(what, "structured failed",
                                  "no form of the structured method solved it")
        if stable and options is None:
            fast = {**base, **settings.fast_analysis_options}
            status, x, t = reduced_analysis(Acl, Bcl, E1k, E2k, mu, fast, reuse,
                                            settings=settings)
            raw = x
            if status == OPTIMAL:
                # Clarabel's point is outside (A) by up to its feasibility tolerance: moved
                # inside, margin μ kept
                x = ipm.restore_margin(ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu), x, settings)
            if raw is not None and not np.all(np.isfinite(raw)):
                raw = None
            if ((raw is not None or P_prev is not None)
                    and (status != OPTIMAL or x is None
                         or x[-1] > (gamma_ref * (1 + settings.congruence_gamma_rtol)) ** 2)):
                # an ill-conditioned P: the same problem again in coordinates where it is
                # near I (:func:`congruence_analysis`) for Clarabel's P, or the previous
                # analysis' without one; kept if it is the better point
                P_ref = unpack(raw) if raw is not None else P_prev
                scaled_method = f"{method} (congruence-scaled)"
                for _ in range(settings.congruence_passes):
                    st2, y2, t2, P_next = congruence_analysis(Acl, Bcl, E1k, E2k, mu, P_ref,
                                                              fast, gamma_ref, settings)
                    t += t2
                    optimal_before = status == OPTIMAL and x is not None
                    if y2 is not None and (not optimal_before or y2[-1] < x[-1]):
                        status, x, method = st2, y2, scaled_method
                    if status == OPTIMAL and x is not None and x[-1] <= (
                            gamma_ref * (1 + settings.congruence_gamma_rtol)) ** 2:
                        break
                    if optimal_before and y2 is not None and x is not y2:
                        # a solved pass that did not improve an optimal point: a next one
                        # from its P does not either, and each costs a new solver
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
                                              {**base, **settings.fast_analysis_options},
                                              what, allow_inaccurate, remedies, settings)
                Pv = unpack(x)
                if np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
                    g, Pv = _moved_inside(Acl, Bcl, E1k, E2k, mu, Pv, x[M * npar], settings)
                    return g, Pv, _replace(info, method=method)
            except SolverError:
                pass                      # the full problem below
        x, info = conic_with_remedies(analysis_conic(Acl, Bcl, E1k, E2k, mu), base, what,
                                      allow_inaccurate, remedies, settings)
        g, Pv = _moved_inside(Acl, Bcl, E1k, E2k, mu, unpack(x), x[M * npar], settings)
        return g, Pv, _replace(info, method=method)

    for p_cones in ((False, True) if stable else (True,)):
        try:
            be, (P, g), info = solve_with_remedies(
                lambda be: analysis_expr(be, Acl, Bcl, E1k, E2k, mu, p_cones), backend,
                _base_options(backend, options, settings), what, allow_inaccurate,
                None if options is None else ({},), settings)
        except SolverError:
            if p_cones:
                raise
            continue
        Pv = np.stack([sym(be.value(Pk)) for Pk in P])
        if p_cones or np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
            return float(np.sqrt(max(scalar(be, g), 0.0))), Pv, info


def certificate_lmi(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
                    gamma: float, backend: str = "clarabel", time_limit: float | None = None,
                    settings: Settings = DEFAULTS):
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
                                         {} if time_limit is None else {"time_limit": time_limit},
                                         defaults=settings.clarabel_defaults)
        info = SolveInfo("certificate LMI (A)", status, t_s)
        if status not in (OPTIMAL, OPTIMAL_INACCURATE):
            raise SolverError("certificate LMI (A)", status)
        npar = N * (N + 1) // 2
        iu, ju = np.triu_indices(N)
        Pv = np.zeros((M, N, N))
        Pv[:, iu, ju] = x[:M * npar].reshape(M, npar)
        Pv[:, ju, iu] = Pv[:, iu, ju]
        return Pv, float(x[M * npar]), info
    be = make_backend(backend, None, settings)
    P, t = certificate_expr(be, Acl, Bcl, E1k, E2k, g2)
    # an inaccurate solve is fine here: the returned P is judged by its numpy eigenvalues
    info = solve_once(be, "certificate LMI (A)", allow_inaccurate=True)
    Pv = np.stack([sym(be.value(Pk)) for Pk in P])
    return Pv, scalar(be, t), info


def cyclic_analysis_lmi(AG: np.ndarray, BG: np.ndarray, CG: np.ndarray, DG: np.ndarray,
                        gamma_ref: float, backend: str = "clarabel",
                        what: str = "cyclic analysis LMI (Theorem 5.1 (iii))",
                        allow_inaccurate: bool = False, options: dict | None = None,
                        settings: Settings = DEFAULTS):
    """min γ² s.t. [[Ã'P̃Ã - P̃ + C̃'C̃, Ã'P̃B̃ + C̃'D̃], [·, B̃'P̃B̃ + D̃'D̃ - γ²I]] ≺ 0, P̃ ≻ 0,
    with one full P̃ of the size of Ã (the paper's formulation; slow beyond small M;
    :func:`mrdesign.lmi.cyclic.cyclic_analysis_expr`). Returns (γ, P̃, info)."""
    mu = margin_for(gamma_ref, settings.margin_rel)
    be, (P, g), info = solve_with_remedies(
        lambda be: cyclic_analysis_expr(be, AG, BG, CG, DG, mu), backend,
        _base_options(backend, options, settings), what, allow_inaccurate, None, settings)
    return float(np.sqrt(max(scalar(be, g), 0.0))), sym(be.value(P)), info
