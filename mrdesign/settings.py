"""Every tolerance and heuristic of mrdesign, in one frozen object.

:data:`DEFAULTS` is what every function uses unless it is given another :class:`Settings`
(``synthesize(spec, settings=...)``, ``verify(..., settings=...)``): a change is made with
:func:`dataclasses.replace`, never by patching a module::

    from dataclasses import replace
    from mrdesign.settings import DEFAULTS
    quick = replace(DEFAULTS, verify_budget_s=30.0, structured_give_up=0)

Each field has its default and a one-line description (``Settings.doc(name)``; the table in
docs/settings.md is generated from them). Solver options are read-only dicts (:class:`Options`), merged
into the options of a solve (``{**base, **extra}``). The compiled kernels are given the
fields they use as arguments (:mod:`mrdesign.solvers.ckernel`): no constant is defined twice.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping


class Options(dict):
    """A read-only dict of solver options (picklable, so worker processes can take it)."""

    def _readonly(self, *args, **kwargs):
        raise TypeError("solver options in Settings are read-only; use dataclasses.replace")

    __setitem__ = __delitem__ = update = pop = popitem = clear = setdefault = _readonly

    def __reduce__(self):
        return (Options, (dict(self),))

    def __hash__(self):
        return hash(tuple(sorted(self.items(), key=repr)))


def _opts(**kw) -> Options:
    return Options(kw)


def _remedies() -> tuple:
    """The general remedies (``Settings.remedies``; the bound's ladder inserts one)."""
    return (_opts(), _opts(equilibrate_enable=False),
            _opts(static_regularization_constant=1e-6, max_iter=500),
            _opts(static_regularization_constant=1e-6, max_iter=500, equilibrate_enable=False))


def _s(default, doc: str, factory=None):
    """A field with its default and its one-line doc."""
    if factory is not None:
        return field(default_factory=factory, metadata={"doc": doc})
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class Settings:
    """The numerical settings of a run (see the module docstring)."""

    # -- the LMIs -------------------------------------------------------------------------
    margin_rel: float = _s(1e-9, "margin μ of the strict LMIs, relative to max(1, γ_ref): ≺ 0 "
                                 "is imposed as ≼ -μI")
    init_margin: float = _s(1e-6, "margin of the initial-gain LMIs (Theorems 5.2, 5.3), "
                                  "which need only be well posed")

    # -- Clarabel and SCS options -------------------------------------------------------------
    clarabel_defaults: Mapping[str, Any] = _s(
        None, "Clarabel options of every solve: one thread, no presolve",
        lambda: _opts(max_threads=1, presolve_enable=False))
    analysis_options: Mapping[str, Any] = _s(
        None, "Clarabel options of the analysis LMI: γ² to 1e-7 relative (H∞ optima often "
              "stall between 1e-8 and 1e-7)", lambda: _opts(tol_gap_rel=1e-7))
    fast_analysis_options: Mapping[str, Any] = _s(
        None, "added for the reduced analysis of a stable loop: no iterative refinement",
        lambda: _opts(iterative_refinement_enable=False))
    reuse_options: Mapping[str, Any] = _s(
        None, "added where one Clarabel solver serves a whole run: no chordal decomposition, "
              "our equilibration, feasibility to 1e-8",
        lambda: _opts(chordal_decomposition_enable=False, equilibrate_enable=False,
                      tol_feas=1e-8))
    remedies: tuple = _s(
        None, "Clarabel options tried in turn when an LMI does not solve to optimality",
        lambda: _remedies())
    bound_remedies: tuple = _s(
        None, "the same for the optimality bound's SDP, with its value to 1e-7 relative "
              "second (a degenerate optimum where 1e-8 can end inaccurate: corpus he1)",
        lambda: (_remedies()[0], _opts(tol_gap_rel=1e-7), *_remedies()[1:]))
    block_retry: Mapping[str, Any] = _s(
        None, "Clarabel options added for the second try of a failed Problem 1 block",
        lambda: _opts(static_regularization_constant=1e-6, max_iter=500))
    problem1_options: Mapping[str, tuple] = _s(
        None, "Problem 1's options by backend, first try then retries (regularisation 1e-7: "
              "its optimum is a degenerate face)",
        lambda: Options({
            "clarabel": (_opts(static_regularization_constant=1e-7, tol_feas=1e-7), _opts(),
                         _opts(equilibrate_enable=False),
                         _opts(static_regularization_constant=1e-6, max_iter=500),
                         _opts(static_regularization_constant=1e-5, max_iter=500)),
            "cvxpy-clarabel": (_opts(static_regularization_constant=1e-7), _opts()),
            "clarabel-expr": (_opts(static_regularization_constant=1e-7, tol_feas=1e-7),
                              _opts()),
            "cvxpy-scs": (_opts(), _opts(eps=1e-7))}))
    scs_options: Mapping[str, Any] = _s(
        None, "SCS options of the cvxpy-scs backend", lambda: _opts(eps=1e-9, max_iters=200_000))
    fallback_backend: str = _s("cvxpy-scs", "the backend tried last when every solve with the "
                                            "spec's own solver failed")
    fallback_options: Mapping[str, Any] = _s(
        None, "options of the fallback backend's solves (SCS stops at time_limit_secs: a "
              "first-order method on a large loop can take many minutes)",
        lambda: _opts(eps=1e-8, max_iters=50_000, time_limit_secs=60.0))

    # -- the analysis LMI ----------------------------------------------------------------------
    structured_gamma_rtol: float = _s(1e-4, "a structured-method point is used when its γ is "
                                            "within this of the exact lifted norm")
    structured_keep_rtol: float = _s(1e-3, "when no form of the structured method is within "
                                           "structured_gamma_rtol, the best feasible point "
                                           "within this is used (not Clarabel's)")
    congruence_gamma_rtol: float = _s(1e-4, "the reduced analysis is solved again in congruence-"
                                            "scaled coordinates when its γ is this far above "
                                            "the norm")
    congruence_passes: int = _s(3, "congruence-scaled solves per analysis at most")
    congruence_trace: float = _s(1e-7, "weight of Σ tr X_k in the congruence-scaled analysis, "
                                       "relative to γ_ref² per state")
    congruence_floor: float = _s(1e-9, "the congruence raises P's eigenvalues to this fraction "
                                       "of its largest")
    certificate_rtols: tuple = _s((1e-6, 1e-5, 1e-4, 1e-3),
                                  "the certificate is sought at γ (1 + rtol), these in turn")
    certificate_scan: tuple = _s((-14, 3), "an analysis P moved inside at γ_c along the "
                                           "Lyapunov direction: ε = ‖P‖/‖Q‖·10^i, i in "
                                           "range(first, last), scanned")
    certificate_golden_steps: int = _s(30, "... then golden-section steps in log ε")
    restore_overshoot: float = _s(1e-6, "a point moved into (A) along an interior direction "
                                        "goes this much (relative) beyond the boundary")
    p_margin_slack: float = _s(1e-6, "a solver's P keeps the margin when P_k ≽ μ (1 - this) I "
                                     "(rounding)")

    # -- Algorithm 1 ---------------------------------------------------------------------------
    accept_rtol: float = _s(1e-7, "a proposal whose exact γ exceeds the previous γ by more "
                                  "than this (relative) is refused")
    settled_rtol: float = _s(1e-4, "an optimal Problem 1 refused but within this of γ has "
                                   "converged for that P: its other solvers are skipped")
    flat_rtol: float = _s(1e-6, "when Problem 1 finds nothing below γ after γ fell by less "
                                "than this (relative) over the last flat_window iterations, "
                                "Algorithm 1 has converged")
    flat_window: int = _s(3, "iterations over which flat_rtol is measured")
    extrapolation_steps: int = _s(4, "doublings of the step beyond an accepted proposal "
                                     "tried while the exact norm falls (0: none)")
    start_spread: float = _s(1.0, "σ of the log-normal state weights of the initial gains "
                                  "of starts after the first (design.starts)")
    bound_start: bool = _s(True, "start 1 (design.starts >= 2) starts from the optimality "
                                 "bound's controller read as observer-based, when its norm "
                                 "is lower than the theorems' gains' and a form of the "
                                 "structured analysis solves its loop")
    observer_form_newton: int = _s(10, "Newton steps on the periodic Riccati equation that "
                                       "writes the bound's controller as observer-based")
    observer_form_rtol: float = _s(1e-9, "... whose relative residual must end below this "
                                         "(else the storage-minimising estimate is used)")
    observer_form_choices: int = _s(5000, "... the mode choices compared by the size of "
                                          "their gains, when there are at most this many "
                                          "(else the one nearest the storage reading)")
    observer_form_tries: int = _s(3, "... the best of them polished in turn until one is "
                                     "exact")
    observer_form_max_unknowns: int = _s(5000, "... Newton only up to this many unknowns "
                                               "M N_d² (a dense Jacobian)")
    auto_rtol: float = _s(1e-5, "design.iterations: auto stops when γ fell by less than this "
                                "(relative) over the last auto_window iterations")
    auto_window: int = _s(10, "iterations over which auto_rtol is measured")
    auto_max_iterations: int = _s(500, "design.iterations: auto runs at most this many")
    auto_gap: float = _s(1e-4, "design.iterations: auto also stops when γ is within this "
                               "(relative) of the optimality bound γ*, once it is known")
    flat_starts: bool = _s(True, "the starts after the first (design.starts) stop when γ "
                                 "fell by less than start_rtol over auto_window iterations, "
                                 "within the spec's iterations")
    start_rtol: float = _s(1e-4, "... that relative fall (they look for a lower basin than "
                                 "start 0's; the best start's γ is within about this of "
                                 "where it would end)")
    other_forms: tuple = _s(("structured (Riccati-scaled)", "structured (congruence-scaled)",
                             "structured"),
                            "the structured method's forms whose analysis P Problem 1 tries "
                            "last, in this order, when no other P gave a proposal")
    centred_rtol: float = _s(1e-5, "the centred P of a retry is computed at γ (1 + this)")
    centred_time_limit_s: float = _s(10.0, "its LMI's solve (Clarabel) stops after this many "
                                           "seconds, and no centred P is used")
    structured_give_up: int = _s(2, "after this many consecutive structured-method failures "
                                    "in a run it is not tried again")
    fallback_tries: int = _s(3, "earlier iterates tried (1, 2, 4 back) when the last one has "
                                "no certificate")
    verify_budget_s: float = _s(120.0, "seconds for the certificate LMIs of the final "
                                       "verification, fallbacks included")
    parallel_min_size: int = _s(100, "Problem 1 runs in worker processes when M·N_d is at "
                                     "least this (without the barrier method)")

    # -- exact norms (mrdesign.plant.hinf) -----------------------------------------------------
    hinf_rtol: float = _s(1e-10, "every exact H∞ norm lies in [γ, γ (1 + 2 rtol)] of the γ "
                                 "returned (the symplectic pencil's and AB13DD's)")
    hinf_unit_circle_rtol: float = _s(1e-6, "a pencil eigenvalue this near the unit circle in "
                                            "modulus is a crossing (a looser value costs "
                                            "frequency evaluations, not accuracy)")
    hinf_feedthrough_margin: float = _s(1e-6, "AB13DD instead of the pencil when ‖D‖ is within "
                                              "this of the lower bound (γ²I - DᵀD nearly "
                                              "singular)")
    hinf_max_sweeps: int = _s(30, "AB13DD instead of the pencil after this many rises of the "
                                  "lower bound")

    # -- verification and the bound ------------------------------------------------------------
    lifted_rtol: float = _s(1e-3, "a design verifies when its certified γ is within this of "
                                  "the lifted H∞ norm")
    analyze_rtol: float = _s(1e-4, "`mrdesign analyze` (and api.analyze) accepts a design when "
                                   "its certified γ is within this of the lifted H∞ norm "
                                   "(--rtol)")
    polish_s: float = _s(10.0, "seconds for tighter certificates once one certifies")
    bound_rtol: float = _s(1e-3, "the bound's recovered controller must reach γ* within this")
    bound_margins: tuple = _s((1e-8, 1e-6), "margins μ of the bound SDP's LMIs (≽ μI), tried "
                                            "in turn while it solves but its controller "
                                            "misses γ* (the smaller: the tighter γ*)")
    stability_tol: float = _s(1e-9, "eigenvalues with |λ| >= 1 - this count as not stable "
                                    "(well-posedness)")

    # -- the structured analysis method (mrdesign.methods.structured) ---------------------------------
    ipm_min_states: int = _s(8, "the numpy structured method is tried from this many loop "
                                "states N")
    ipm_c_min_states: int = _s(6, "the compiled structured method is tried from this N")
    ipm_c_small: Mapping[str, Any] = _s(
        None, "compiled method below ipm_min_states: ridge, refinement steps, centring steps",
        lambda: _opts(ridge=1e-8, refine=3, centre=2))
    ipm_noise_scaling: bool = _s(True, "when the structured method fails, it is tried again "
                                       "with the noise inputs scaled by a power of 2 near "
                                       "1/γ_ref (γ ≈ 1 in the scaled LMI)")
    ipm_congruence: bool = _s(True, "when the structured method fails in the original and the "
                                    "noise-scaled form, it is tried in the congruence "
                                    "coordinates of the previous analysis' P")
    ipm_congruence_first: bool = _s(True, "... and, on loops whose Schur blocks have "
                                          "hsd_single_from unknowns or more, tried first (P "
                                          "is near I there: fewer steps, more of them on the "
                                          "single-precision factor)")
    ipm_riccati: bool = _s(True, "the last form tried: in the congruence coordinates of the "
                                 "periodic bounded-real Riccati solution at γ_ref (1 + "
                                 "ipm_riccati_margin)")
    ipm_riccati_margin: float = _s(1e-2, "... at this relative level above the exact norm")
    ipm_ridge: float = _s(1e-12, "Tikhonov term of the Jacobi-scaled Schur complement (numpy)")
    ipm_c_ridge: float = _s(1e-10, "the compiled method's first ridge from ipm_min_states on")
    ipm_c_ridges: tuple = _s((1e-12, 1e-10, 1e-8), "the compiled method's ridges tried in turn "
                                                    "when a factorisation fails (the larger "
                                                    "than the first)")
    ipm_refine: int = _s(1, "iterative-refinement steps of each Newton solve against H")
    ipm_threads: int = _s(1, "BLAS threads of the compiled method's Schur complement from "
                             "ipm_threads_from unknowns per block (0: the machine's cores, "
                             "shared by the processes of several starts or a batch; the "
                             "optimal face's P, hence the design, then depends on the count)")
    ipm_threads_from: int = _s(300, "... from this many unknowns N(N+1)/2 per block (smaller "
                                    "blocks are faster on one thread)")
    ipm_state_grid: tuple = _s((-4.0, 3.0, 29), "restore_state_blocks' log grid of t - t0: "
                                                "(log10 first, log10 last, points)")
    ipm_golden_steps: int = _s(25, "golden-section steps after that grid")

    # -- the homogeneous self-dual method (mrdesign.solvers.hsd, and the C kernel) -------------
    hsd_reltol: float = _s(1e-6, "stopping: relative duality gap")
    hsd_reltol_ok: float = _s(1e-4, "the last point within this gap (and hsd_dtol_ok) is "
                                    "returned when the method stalls or runs out of iterations")
    hsd_dtol_ok: float = _s(1e-1, "... and within this dual residual (the caller checks the "
                                  "point's γ against the exact norm)")
    hsd_ptol: float = _s(1e-7, "stopping: primal residual, relative to max(1, ‖h‖)")
    hsd_dtol: float = _s(1e-3, "stopping: dual residual (normal-equation steps stall near "
                               "1e-5)")
    hsd_inftol: float = _s(1e-8, "infeasibility certificates are accepted at this residual")
    hsd_max_iter: int = _s(30, "iterations at most")
    hsd_stall: int = _s(5, "a solve still 100x above hsd_reltol whose gap has not halved in "
                           "this many iterations is abandoned")
    hsd_stall_from: int = _s(15, "... from this iteration on")
    hsd_stall_ok: int = _s(3, "a solve at a point within hsd_reltol_ok and hsd_dtol_ok that has "
                              "not halved its gap or its dual residual since such a point this "
                              "many iterations before returns it (0: never)")
    hsd_step: float = _s(0.99, "fraction of the way to the cone boundary of each step")
    hsd_expon: int = _s(3, "Mehrotra's exponent: σ = (1 - α_aff)^expon")
    hsd_refinement: int = _s(0, "iterative-refinement steps of each embedding solve")
    hsd_threads: int = _s(2, "threads of the compiled method's BLAS factorisation: its two "
                             "chains run at once on 2, in turn on 1, with the same result "
                             "(1 beside another design or the bound on 2 cores)")
    hsd_threads_from: float = _s(1e7, "... when the factorisation's work M·(N(N+1)/2)³ is "
                                      "this or more (a smaller one is faster on one thread)")
    hsd_single_from: int = _s(300, "the compiled method factors Schur-complement blocks of this "
                                   "many unknowns or more in single precision first (0: never)")
    hsd_single_rtol: float = _s(1e-12, "... each solve from that factor is refined against H (by "
                                       "conjugate gradients) to this relative residual, else H "
                                       "is factored in double for the rest of the solve")
    hsd_single_steps: int = _s(20, "... in at most this many conjugate-gradient steps")
    blas_from: int = _s(28, "Schur-complement blocks of this many unknowns or more are "
                            "factored with scipy's BLAS in the C kernel")

    # -- Problem 1's barrier method (mrdesign.solvers.barrier) ---------------------------------
    barrier_tol: float = _s(1e-8, "the duality gap m/t is driven below this · max(1, "
                                  "objective)")
    barrier_t_growth: float = _s(50.0, "growth of t between centerings")
    barrier_centred: float = _s(1e-3, "a point is centred when half the squared Newton "
                                      "decrement is below this")
    barrier_max_steps: int = _s(100, "Newton steps allowed in one solve")

    # -- small dense algebra, scaling, batch ----------------------------------------------------
    lyapunov_direct_max: int = _s(10, "below this size the Lyapunov equation is solved by its "
                                      "Kronecker system in numpy")
    scaling_threshold: float = _s(8.0, "state scale ratios max(D)/min(D) up to this are not "
                                       "worth a change of coordinates")
    dask_connect_timeout: str = _s("10s", "how long `--executor dask` tries to reach its "
                                          "scheduler")

    @classmethod
    def doc(cls, name: str) -> str:
        """The one-line description of a field."""
        return next(f.metadata["doc"] for f in fields(cls) if f.name == name)

    @classmethod
    def table(cls) -> list[tuple[str, Any, str]]:
        """(name, default, description) of every field, in order."""
        d = cls()
        return [(f.name, getattr(d, f.name), f.metadata["doc"]) for f in fields(cls)]


#: the settings every function uses unless given others
DEFAULTS = Settings()
