"""How the analysis LMI (A) of Theorem 5.1 is solved: the structured method in its forms, the
reduced and congruence-scaled Clarabel solves, the full problem last; the certificate LMI;
the cyclic analysis. The LMI itself is :class:`mrdesign.lmi.analysis.AnalysisLMI`; this
module only chooses solvers, coordinates and clarabel.remedies, in the order of :func:`analysis_lmi`.

The analysis asks Clarabel for γ² to 1e-7 relative (``Settings.clarabel.analysis_options``), not its
default 1e-8: at the optimum of an H∞ LMI strict complementarity typically fails, and Clarabel
then stalls between 1e-8 and 1e-7 ("AlmostSolved") on about one solve in ten. The reduced
analysis of a stable loop runs without iterative refinement (``clarabel.fast_analysis_options``: 10 %
faster, the same γ to 2e-8 on the paper) and, so that one solver serves a whole run through
Clarabel's ``update``, without chordal decomposition and with our equilibration
(``clarabel.reuse_options``); its point is then moved inside (A) with its margin
(:meth:`mrdesign.lmi.analysis.AnalysisLMI.restore_margin`), as Clarabel's feasibility
tolerance leaves it outside by some μ."""

from __future__ import annotations

from dataclasses import dataclass, replace as _replace
from enum import StrEnum

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.lmi.analysis import AnalysisLMI, drop_decoupled
from mrdesign.lmi.blocks import margin_for, sym
from mrdesign.lmi.cyclic import cyclic_analysis_expr
from mrdesign.lmi.loop import Loop
from mrdesign.methods import structured
from mrdesign.plant.riccati import periodic_riccati
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.backends import CLARABEL_BACKENDS, SolveInfo, make_backend
from mrdesign.solvers.conic import (OPTIMAL, OPTIMAL_INACCURATE, SolverCache, ruiz_scaling,
    solve_psd_conic)
from mrdesign.solvers.ladder import conic_with_remedies, scalar, solve_once, solve_with_remedies
from mrdesign.linalg.sparse import CSC


class AnalysisMethod(StrEnum):
    """Which method solved an analysis (``SolveInfo.method``, the counts of a design's
    ``methods["analysis"]``)."""

    STRUCTURED = "structured"
    STRUCTURED_NOISE = "structured (noise-scaled)"
    STRUCTURED_CONGRUENCE = "structured (congruence-scaled)"
    STRUCTURED_RICCATI = "structured (Riccati-scaled)"
    CLARABEL = "clarabel"
    CLARABEL_CONGRUENCE = "clarabel (congruence-scaled)"
    CLARABEL_AFTER_STRUCTURED = "clarabel after structured"
    CLARABEL_AFTER_STRUCTURED_CONGRUENCE = "clarabel after structured (congruence-scaled)"

    @property
    def structured(self) -> bool:
        """A form of the structured method (:mod:`mrdesign.methods.structured`)."""
        return self.value.startswith("structured")

    @property
    def after_structured(self) -> bool:
        """Clarabel, after every form of the structured method failed."""
        return self.value.startswith("clarabel after structured")

    @classmethod
    def named(cls, name: str | None) -> "AnalysisMethod | None":
        """The method of this name, or None (another solver's name, or none)."""
        return cls._value2member_map_.get(name)

    def congruence_scaled(self) -> "AnalysisMethod":
        """The same Clarabel method in congruence-scaled coordinates."""
        return AnalysisMethod(f"{self.value} (congruence-scaled)")


@dataclass(frozen=True)
class Hints:
    """What the caller knows of the loop and of the run beyond the loop itself.

    ``stable``: the loop is stable (e.g. from its finite lifted norm): the implied P_k ≽ μI
    cones are left out and the structured method may be tried. ``structured``: it may.
    ``P_prev``: the previous analysis' P (congruence coordinates). ``structured_first``: the
    form that worked last, tried first. ``structured_only``: the first form alone (``"all"``:
    every form), SolverError when it fails. ``reuse``: one Clarabel solver for a whole run."""

    stable: bool = False
    structured: bool = True
    P_prev: np.ndarray | None = None
    structured_first: str | None = None
    structured_only: bool | str = False
    reuse: SolverCache | None = None


#: no hints: an analysis from the loop alone
NO_HINTS = Hints()


def _base_options(backend: str, options: dict | None, settings: Settings) -> dict:
    """The analysis' solver options: ``settings.clarabel.analysis_options`` for Clarabel's backends,
    then ``options``."""
    base = settings.clarabel.analysis_options if backend in CLARABEL_BACKENDS else {}
    return {**base, **(options or {})}


def _keeps_margin(lmi: AnalysisLMI, P: np.ndarray, settings: Settings) -> bool:
    """Every P_k ≽ μI, up to ``settings.analysis.p_margin_slack`` (relative) for rounding."""
    return bool(np.linalg.eigvalsh(P)[:, 0].min() >= lmi.mu * (1 - settings.analysis.p_margin_slack))


def reduced_analysis(lmi: AnalysisLMI, options: dict, reuse, trace_weight: float = 0.0,
                     settings: Settings = DEFAULTS):
    """The reduced analysis (no P cones, decoupled rows dropped, :func:`drop_decoupled`)
    equilibrated here (:func:`mrdesign.solvers.conic.ruiz_scaling`) and solved by Clarabel with
    chordal decomposition and its own equilibration off, so that one solver serves the whole
    run (``reuse``, a :class:`mrdesign.solvers.conic.SolverCache`). ``trace_weight`` w: minimise
    γ² + w Σ_k tr P_k instead (:func:`congruence_analysis`). (status, x, time)."""
    q, A, b, sizes = drop_decoupled(lmi.conic(p_cones=False), lmi)
    if trace_weight:
        iu, ju = np.triu_indices(lmi.N)
        q = q.copy()
        q[:lmi.M * iu.size] = np.tile(np.where(iu == ju, trace_weight, 0.0), lmi.M)
    d, e = ruiz_scaling(A, sizes)
    rows, cols, vals = A.coo()
    As = CSC(A.shape, A.indptr, rows, vals * d[cols] * e[rows])
    qs = q * d
    qs = qs / max(float(np.abs(qs).max()), 1e-300)
    sol = solve_psd_conic(qs, As, b * e, sizes, {**options, **settings.clarabel.reuse_options},
                          reuse=reuse, defaults=settings.clarabel.defaults)
    return sol.status, (None if sol.x is None else sol.x * d), sol.time


def congruence_analysis(lmi: AnalysisLMI, P_ref: np.ndarray, options: dict,
                        gamma_ref: float = 1.0, settings: Settings = DEFAULTS):
    """The reduced analysis in the coordinates of :meth:`AnalysisLMI.congruent` (P_ref),
    whose X_k = T_k'P_kT_k are near I when P_ref is near the optimum. Solved as
    :func:`reduced_analysis` (a new solver: the pattern is dense), moved inside there by both
    :meth:`~AnalysisLMI.restore_state_blocks` and :meth:`~AnalysisLMI.restore_margin` (their
    Lyapunov direction now shaped like P_ref), each mapped back, and moved inside again if the
    rounding of the map left it outside; the one with the lower γ is kept. (status, y = (P,
    γ²) packed, or None, time, the solver's P mapped back: the reference of another pass).

    The objective is γ² + w Σ tr X_k, w = ``settings.analysis.congruence_trace`` γ_ref²/(M N): the
    optimum is a face with unbounded directions (modes the noise barely reaches), along which
    X drifts to 1e6 and the mapped-back P to 1e12 without it, beyond what double precision can
    check; at X ≈ I the term is ``analysis.congruence_trace`` of γ².

    For an ill-conditioned P (`paper-output`: eigenvalues from 1e-6 to 4e5) Clarabel's point
    in the original coordinates is outside (A) by far more than μ, and moving it inside along
    the identity-shaped direction costs γ 3e-3 to 700x relative; here a median 2e-5."""
    scaled, _, Ti = lmi.congruent(P_ref, settings.analysis.congruence_floor)
    w = settings.analysis.congruence_trace * max(1.0, float(gamma_ref)) ** 2 / (lmi.M * lmi.N)
    status, x, t = reduced_analysis(scaled, options, None, w, settings)
    if status != OPTIMAL or x is None or not np.all(np.isfinite(x)):
        return status, None, t, None
    X, _ = scaled.unpack(x)
    P_raw = AnalysisLMI.from_congruent(X, Ti)
    best = None
    for restore in (scaled.restore_state_blocks, scaled.restore_margin):
        y = restore(x, settings)
        if y is None:
            continue
        X, g2 = scaled.unpack(y)
        y = lmi.pack(AnalysisLMI.from_congruent(X, Ti), g2)
        # the map back rounds: inside in the original coordinates too (a γ² bump, or a tiny
        # move of P)
        yi = lmi.inside(y)
        y = yi if yi is not None else lmi.restore_state_blocks(y, settings)
        if y is not None and (best is None or y[-1] < best[-1]):
            best = y
    return status, best, t, P_raw


def _structured_congruence(lmi: AnalysisLMI, P_ref: np.ndarray, scale: float,
                           settings: Settings):
    """The structured method on the LMI in the coordinates of :meth:`AnalysisLMI.congruent`
    (P_ref) (as :func:`congruence_analysis` does for Clarabel), its P mapped back and moved
    inside in the original coordinates. (γ², P, seconds, min eigenvalue of the blocks there);
    SolverError when it fails."""
    scaled, _, Ti = lmi.congruent(P_ref, settings.analysis.congruence_floor)
    g2, X, _, elapsed, _ = structured.analysis(scaled, settings, scale=scale)
    y0 = lmi.pack(AnalysisLMI.from_congruent(X, Ti), g2)
    y = lmi.inside(y0)
    if y is None:
        y = lmi.restore_state_blocks(y0, settings)
    if y is None:
        raise SolverError(structured.WHAT, "numerical_error",
                          "its point could not be moved inside the LMI")
    P, g2 = lmi.unpack(y)
    return g2, P, elapsed, lmi.zmin(y)


def _structured_forms(lmi: AnalysisLMI, gamma_ref: float, hints: Hints,
                      settings: Settings) -> tuple[list[AnalysisMethod], float]:
    """The forms of the structured method to try, in order, and the noise scale: as it is;
    with the noise scaled (a loop with a large γ can fail where that form is solved); in the
    congruence coordinates of the previous analysis' P (an ill-conditioned P: X_k near I
    there); in those of the periodic bounded-real Riccati solution."""
    A = AnalysisMethod
    sc = structured.noise_scale(gamma_ref) if settings.structured.noise_scaling else 1.0
    forms = [A.STRUCTURED]
    if sc != 1.0:
        forms.append(A.STRUCTURED_NOISE)
    P_prev = hints.P_prev
    if P_prev is not None and P_prev.shape == (lmi.M, lmi.N, lmi.N) and settings.structured.congruence:
        forms.append(A.STRUCTURED_CONGRUENCE)
    if settings.structured.riccati:
        forms.append(A.STRUCTURED_RICCATI)
    if hints.structured_first in forms:
        first = A(hints.structured_first)
        forms.remove(first)
        forms.insert(0, first)
    if (settings.structured.congruence_first and 0 < settings.hsd.single_from <= lmi.npar
            and A.STRUCTURED_CONGRUENCE in forms):
        forms.remove(A.STRUCTURED_CONGRUENCE)
        forms.insert(0, A.STRUCTURED_CONGRUENCE)
    if hints.structured_only and hints.structured_only != "all":
        forms = forms[:1]
    return forms, sc


def _structured_form(lmi: AnalysisLMI, form: AnalysisMethod, gamma_ref: float, sc: float,
                     P_prev, settings: Settings):
    """One form of the structured method: (γ², P, seconds, min eigenvalue of the blocks)."""
    A = AnalysisMethod
    if form == A.STRUCTURED_CONGRUENCE:
        return _structured_congruence(lmi, P_prev, sc, settings)
    if form == A.STRUCTURED_RICCATI:
        Acl, Bcl, E1k, E2k = lmi.loop.arrays()
        P_ref = periodic_riccati(Acl, Bcl, E1k, E2k,
                                 gamma_ref * (1 + settings.structured.riccati_margin))
        return _structured_congruence(lmi, P_ref, sc, settings)
    g2, P, _, elapsed, zmin = structured.analysis(
        lmi, settings, scale=sc if form == A.STRUCTURED_NOISE else 1.0)
    return g2, P, elapsed, zmin


def _structured(lmi: AnalysisLMI, gamma_ref: float, hints: Hints, what: str,
                settings: Settings):
    """The structured method's forms in turn (:func:`_structured_forms`): a form's point is
    used when it is feasible (in numpy) and its γ within ``settings.analysis.structured_gamma_rtol``
    of γ_ref; when no form's is, the best feasible one within ``analysis.structured_keep_rtol`` (where
    the margin μ itself lifts the optimum: a loop with slow modes, whose states the noise
    drives far, adds μ|x|² to the norm). (γ, P, info), or None when every form failed;
    SolverError then when ``hints.structured_only``."""
    forms, sc = _structured_forms(lmi, gamma_ref, hints, settings)
    spent = 0.0
    kept = None             # the best feasible point within analysis.structured_keep_rtol
    for form in forms:
        try:
            g2, Pv, elapsed, zmin = _structured_form(lmi, form, gamma_ref, sc, hints.P_prev,
                                                     settings)
        except (SolverError, np.linalg.LinAlgError):
            continue
        spent += elapsed
        g = float(np.sqrt(max(g2, 0.0)))
        if zmin < -0.5 * lmi.mu or not _keeps_margin(lmi, Pv, settings):
            continue
        if g <= gamma_ref * (1 + settings.analysis.structured_gamma_rtol):
            return g, Pv, SolveInfo(what, OPTIMAL, spent, form)
        if g <= gamma_ref * (1 + settings.analysis.structured_keep_rtol) and (kept is None
                                                                    or g < kept[0]):
            kept = (g, Pv, form)
    if kept is not None:
        # near the optimum, where the exact one is out of every form's reach (a loop whose P
        # spans many decades, on which Clarabel does far worse)
        return kept[0], kept[1], SolveInfo(what, OPTIMAL, spent, kept[2])
    if hints.structured_only:
        raise SolverError(what, "structured failed", "no form of the structured method solved it")
    return None


def _congruence_passes(lmi: AnalysisLMI, gamma_ref: float, P_ref, P_prev, fast: dict,
                       found: tuple, method: AnalysisMethod, settings: Settings):
    """The reduced problem again in congruence coordinates (:func:`congruence_analysis`), up
    to ``settings.analysis.congruence_passes`` times, from ``P_ref``; the better point kept. ``found``
    is (status, x, t) of the solve so far; returns it updated, with the method."""
    status, x, t = found
    limit = (gamma_ref * (1 + settings.analysis.congruence_gamma_rtol)) ** 2
    scaled_method = method.congruence_scaled()
    for _ in range(settings.analysis.congruence_passes):
        st2, y2, t2, P_next = congruence_analysis(lmi, P_ref, fast, gamma_ref, settings)
        t += t2
        optimal_before = status == OPTIMAL and x is not None
        if y2 is not None and (not optimal_before or y2[-1] < x[-1]):
            status, x, method = st2, y2, scaled_method
        if status == OPTIMAL and x is not None and x[-1] <= limit:
            break
        if optimal_before and y2 is not None and x is not y2:
            # a solved pass that did not improve an optimal point: a next one from its P
            # does not either, and each costs a new solver
            break
        # the next pass from this one's P, or the previous analysis' if it gave none (a
        # badly scaled reference: Clarabel's max_iterations)
        if P_next is None and P_ref is not P_prev:
            P_next = P_prev
        if P_next is None:
            break
        P_ref = P_next
    return (status, x, t), method


def _reduced_clarabel(lmi: AnalysisLMI, gamma_ref: float, hints: Hints, base: dict,
                      method: AnalysisMethod, what: str, settings: Settings):
    """The reduced problem by Clarabel (:func:`reduced_analysis`), its point moved inside
    (A); when that point is more than ``settings.analysis.congruence_gamma_rtol`` above γ_ref or the
    solve is not optimal, in congruence coordinates (:func:`_congruence_passes`) from
    Clarabel's P, or from the previous analysis' without one. (γ, P, info) or None."""
    fast = {**base, **settings.clarabel.fast_analysis_options}
    status, x, t = reduced_analysis(lmi, fast, hints.reuse, settings=settings)
    raw = x
    if status == OPTIMAL:
        # Clarabel's point is outside (A) by up to its feasibility tolerance: moved inside,
        # margin μ kept
        x = lmi.restore_margin(x, settings)
    if raw is not None and not np.all(np.isfinite(raw)):
        raw = None
    P_prev = hints.P_prev
    if ((raw is not None or P_prev is not None)
            and (status != OPTIMAL or x is None
                 or x[-1] > (gamma_ref * (1 + settings.analysis.congruence_gamma_rtol)) ** 2)):
        P_ref = lmi.unpack_P(raw) if raw is not None else P_prev
        (status, x, t), method = _congruence_passes(lmi, gamma_ref, P_ref, P_prev, fast,
                                                    (status, x, t), method, settings)
    if x is not None and status == OPTIMAL:
        Pv = lmi.unpack_P(x)
        if _keeps_margin(lmi, Pv, settings):
            return (float(np.sqrt(max(x[lmi.M * lmi.npar], 0.0))), Pv,
                    SolveInfo(what, OPTIMAL, t, method))
    return None


def _full_clarabel(lmi: AnalysisLMI, base: dict, remedies, method: AnalysisMethod,
                   what: str, allow_inaccurate: bool, stable: bool, settings: Settings):
    """The problem with Clarabel's chordal decomposition and equilibration, with the
    clarabel.remedies: without the P cones first for a stable loop, then the full problem."""
    if stable:
        try:
            x, info = conic_with_remedies(lmi.conic(p_cones=False),
                                          {**base, **settings.clarabel.fast_analysis_options},
                                          what, allow_inaccurate, remedies, settings)
            Pv = lmi.unpack_P(x)
            if _keeps_margin(lmi, Pv, settings):
                g, Pv = lmi.moved_inside(Pv, x[lmi.M * lmi.npar], settings)
                return g, Pv, _replace(info, method=method)
        except SolverError:
            pass                      # the full problem below
    x, info = conic_with_remedies(lmi.conic(), base, what, allow_inaccurate, remedies, settings)
    g, Pv = lmi.moved_inside(lmi.unpack_P(x), x[lmi.M * lmi.npar], settings)
    return g, Pv, _replace(info, method=method)


def _expression_analysis(lmi: AnalysisLMI, backend: str, what: str, options, allow_inaccurate,
                         stable: bool, settings: Settings):
    """The analysis through a backend's expression layer (cvxpy, or Clarabel's through
    ``clarabel-expr``): without the P cones first for a stable loop."""
    for p_cones in ((False, True) if stable else (True,)):
        try:
            be, (P, g), info = solve_with_remedies(
                lambda be: lmi.expr(be, p_cones), backend,
                _base_options(backend, options, settings), what, allow_inaccurate,
                None if options is None else ({},), settings)
        except SolverError:
            if p_cones:
                raise
            continue
        Pv = np.stack([sym(be.value(Pk)) for Pk in P])
        if p_cones or _keeps_margin(lmi, Pv, settings):
            return float(np.sqrt(max(scalar(be, g), 0.0))), Pv, info


def analysis_lmi(loop: Loop, gamma_ref: float | None = None, *, backend: str = "clarabel",
                 what: str = "analysis LMI (A)", options: dict | None = None,
                 allow_inaccurate: bool = False, hints: Hints = NO_HINTS,
                 settings: Settings = DEFAULTS):
    """min γ² s.t. (A), k = 0..M-1, for the closed loop: (γ, P (M, N, N), info), with
    ``info.method`` an :class:`AnalysisMethod`.

    ``gamma_ref`` sets the margin μ (:func:`mrdesign.lmi.blocks.margin_for`); without it, γ_ref
    is the lifted H∞ norm of the loop (docs/method.md §9), or 1 when the loop is unstable
    (then (A) is infeasible).

    With ``hints.stable`` the implied P_k ≽ μI cones are left out, on every backend; the P
    found is checked against μ, and the full problem solved if it falls short. Loops with
    N >= :func:`mrdesign.methods.structured.min_states` states are then solved by the
    structured method first (:func:`_structured`), unless ``hints.structured`` is False; on
    loops with Schur blocks of ``settings.hsd.single_from`` unknowns or more the
    congruence-scaled form comes first (``settings.structured.congruence_first``). When all fail and
    Clarabel solves the problem, ``info.method`` is "clarabel after structured".

    Clarabel solves the reduced problem first (:func:`_reduced_clarabel`; one solver for a
    whole run when ``hints.reuse`` is given: the results are the same without it); if that is
    not optimal, or its P misses the margin, with its chordal decomposition and equilibration
    as before, then the full problem (:func:`_full_clarabel`).

    ``options`` (solver options) replace the whole ladder by one solve with them.
    """
    if gamma_ref is None:
        from mrdesign.plant.lifting import lifted_norm

        gamma_ref = lifted_norm(*loop.arrays(), settings=settings)
        if not np.isfinite(gamma_ref):
            gamma_ref = 1.0
    lmi = AnalysisLMI.of(loop, margin_for(gamma_ref, settings.lmi.margin_rel))
    if backend != "clarabel":
        return _expression_analysis(lmi, backend, what, options, allow_inaccurate,
                                    hints.stable, settings)
    base = _base_options(backend, options, settings)
    remedies = None if options is None else ({},)
    method = AnalysisMethod.CLARABEL
    if (hints.structured and hints.stable and options is None
            and lmi.N >= structured.min_states(settings)):
        found = _structured(lmi, gamma_ref, hints, what, settings)
        if found is not None:
            return found
        method = AnalysisMethod.CLARABEL_AFTER_STRUCTURED
    if hints.stable and options is None:
        found = _reduced_clarabel(lmi, gamma_ref, hints, base, method, what, settings)
        if found is not None:
            return found
    return _full_clarabel(lmi, base, remedies, method, what, allow_inaccurate, hints.stable,
                          settings)


def certificate_lmi(loop: Loop, gamma: float, backend: str = "clarabel",
                    time_limit: float | None = None, settings: Settings = DEFAULTS):
    """A well-centred certificate of ‖G‖ < γ: max t s.t. (A) ≼ -t·I and P_k ≽ t·I at this γ.

    At a γ slightly above the analysis optimum the LMI has an interior, and the maximiser of
    the smallest eigenvalue margin sits well inside it, so the numpy check of the returned P is
    robust. Returns (P (M, N, N), t, info); t <= 0 means γ could not be certified.
    ``time_limit`` (s, "clarabel" backend) stops the solve there (status time_limit).
    """
    lmi = AnalysisLMI.of(loop, 0.0)
    g2 = float(gamma) ** 2
    if backend == "clarabel":            # numpy assembly (tested against the expression path)
        q, A, b, sizes = lmi.certificate_conic(g2)
        sol = solve_psd_conic(q, A, b, sizes,
                              {} if time_limit is None else {"time_limit": time_limit},
                              defaults=settings.clarabel.defaults)
        info = SolveInfo("certificate LMI (A)", sol.status, sol.time)
        if sol.status not in (OPTIMAL, OPTIMAL_INACCURATE):
            raise SolverError("certificate LMI (A)", sol.status)
        return lmi.unpack_P(sol.x), float(sol.x[lmi.M * lmi.npar]), info
    be = make_backend(backend, None, settings)
    P, t = lmi.certificate_expr(be, g2)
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
    mu = margin_for(gamma_ref, settings.lmi.margin_rel)
    be, (P, g), info = solve_with_remedies(
        lambda be: cyclic_analysis_expr(be, AG, BG, CG, DG, mu), backend,
        _base_options(backend, options, settings), what, allow_inaccurate, None, settings)
    return float(np.sqrt(max(scalar(be, g), 0.0))), sym(be.value(P)), info
