"""Every tolerance and heuristic of mrdesign, in one frozen object grouped by stage.

:data:`DEFAULTS` is what every function uses unless it is given another :class:`Settings`
(``synthesize(spec, settings=...)``, ``verify(..., settings=...)``). Its fields are groups, one
per stage (``settings.hsd.reltol``, ``settings.verify.budget_s``, ...); a change is made with
:meth:`Settings.replace`, never by patching a module::

    from mrdesign.settings import DEFAULTS
    quick = DEFAULTS.replace(verify={"budget_s": 30.0}, algorithm={"structured_give_up": 0})

Each field has its default and a one-line description (``Settings.doc("group.name")``; the
table in docs/settings.md is generated from them). Solver options are read-only dicts
(:class:`Options`), merged into the options of a solve (``{**base, **extra}``). The compiled
kernels are given the fields they use as arguments (:mod:`mrdesign.solvers.ckernel`): no
constant is defined twice.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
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
class LMISettings:
    """The margins of the strict LMIs (mrdesign.lmi)."""

    margin_rel: float = _s(1e-9, "margin μ of the strict LMIs, relative to max(1, γ_ref): ≺ 0 "
                                 "is imposed as ≼ -μI")
    init_margin: float = _s(1e-6, "margin of the initial-gain LMIs (Theorems 5.2, 5.3), "
                                  "which need only be well posed")


@dataclass(frozen=True)
class ClarabelSettings:
    """Clarabel's and SCS's options, and the remedy ladders (mrdesign.solvers)."""

    defaults: Mapping[str, Any] = _s(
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


@dataclass(frozen=True)
class AnalysisSettings:
    """How the analysis LMI (A) is solved and its point kept (mrdesign.methods.analysis)."""

    structured_gamma_rtol: float = _s(1e-4, "a structured-method point is used when its γ is "
                                            "within this of the exact lifted norm")
    structured_keep_rtol: float = _s(1e-3, "when no form of the structured method is within "
                                           "analysis.structured_gamma_rtol, the best feasible point "
                                           "within this is used (not Clarabel's)")
    congruence_gamma_rtol: float = _s(1e-4, "the reduced analysis is solved again in congruence-"
                                            "scaled coordinates when its γ is this far above "
                                            "the norm")
    congruence_passes: int = _s(3, "congruence-scaled solves per analysis at most")
    congruence_trace: float = _s(1e-7, "weight of Σ tr X_k in the congruence-scaled analysis, "
                                       "relative to γ_ref² per state")
    congruence_floor: float = _s(1e-9, "the congruence raises P's eigenvalues to this fraction "
                                       "of its largest")
    restore_overshoot: float = _s(1e-6, "a point moved into (A) along an interior direction "
                                        "goes this much (relative) beyond the boundary")
    p_margin_slack: float = _s(1e-6, "a solver's P keeps the margin when P_k ≽ μ (1 - this) I "
                                     "(rounding)")


@dataclass(frozen=True)
class StructuredSettings:
    """The structured analysis method (mrdesign.methods.structured)."""

    min_states: int = _s(8, "the numpy structured method is tried from this many loop "
                            "states N")
    c_min_states: int = _s(6, "the compiled structured method is tried from this N")
    c_small: Mapping[str, Any] = _s(
        None, "compiled method below structured.min_states: ridge, refinement steps, centring steps",
        lambda: _opts(ridge=1e-8, refine=3, centre=2))
    noise_scaling: bool = _s(True, "when the structured method fails, it is tried again "
                                   "with the noise inputs scaled by a power of 2 near "
                                   "1/γ_ref (γ ≈ 1 in the scaled LMI)")
    congruence: bool = _s(True, "when the structured method fails in the original and the "
                                "noise-scaled form, it is tried in the congruence "
                                "coordinates of the previous analysis' P")
    congruence_first: bool = _s(True, "... and, on loops whose Schur blocks have "
                                      "hsd.single_from unknowns or more, tried first (P "
                                      "is near I there: fewer steps, more of them on the "
                                      "single-precision factor)")
    riccati: bool = _s(True, "the last form tried: in the congruence coordinates of the "
                             "periodic bounded-real Riccati solution at γ_ref (1 + "
                             "structured.riccati_margin)")
    riccati_margin: float = _s(1e-2, "... at this relative level above the exact norm")
    ridge: float = _s(1e-12, "Tikhonov term of the Jacobi-scaled Schur complement (numpy)")
    c_ridge: float = _s(1e-10, "the compiled method's first ridge from structured.min_states on")
    c_ridges: tuple = _s((1e-12, 1e-10, 1e-8), "the compiled method's ridges tried in turn "
                                                "when a factorisation fails (the larger "
                                                "than the first)")
    refine: int = _s(1, "iterative-refinement steps of each Newton solve against H")
    threads: int = _s(1, "BLAS threads of the compiled method's Schur complement from "
                         "structured.threads_from unknowns per block (0: the machine's cores, "
                         "shared by the processes of several starts or a batch; the "
                         "optimal face's P, hence the design, then depends on the count)")
    threads_from: int = _s(300, "... from this many unknowns N(N+1)/2 per block (smaller "
                                "blocks are faster on one thread)")
    state_grid: tuple = _s((-4.0, 3.0, 29), "restore_state_blocks' log grid of t - t0: "
                                            "(log10 first, log10 last, points)")
    golden_steps: int = _s(25, "golden-section steps after that grid")


@dataclass(frozen=True)
class HSDSettings:
    """The homogeneous self-dual method (mrdesign.solvers.hsd, and the C kernel)."""

    reltol: float = _s(1e-6, "stopping: relative duality gap")
    reltol_ok: float = _s(1e-4, "the last point within this gap (and hsd.dtol_ok) is "
                                "returned when the method stalls or runs out of iterations")
    dtol_ok: float = _s(1e-1, "... and within this dual residual (the caller checks the "
                              "point's γ against the exact norm)")
    ptol: float = _s(1e-7, "stopping: primal residual, relative to max(1, ‖h‖)")
    dtol: float = _s(1e-3, "stopping: dual residual (normal-equation steps stall near "
                           "1e-5)")
    inftol: float = _s(1e-8, "infeasibility certificates are accepted at this residual")
    max_iter: int = _s(30, "iterations at most")
    stall: int = _s(5, "a solve still 100x above hsd.reltol whose gap has not halved in "
                       "this many iterations is abandoned")
    stall_from: int = _s(15, "... from this iteration on")
    stall_ok: int = _s(3, "a solve at a point within hsd.reltol_ok and hsd.dtol_ok that has "
                          "not halved its gap or its dual residual since such a point this "
                          "many iterations before returns it (0: never)")
    step: float = _s(0.99, "fraction of the way to the cone boundary of each step")
    expon: int = _s(3, "Mehrotra's exponent: σ = (1 - α_aff)^expon")
    refinement: int = _s(0, "iterative-refinement steps of each embedding solve")
    threads: int = _s(2, "threads of the compiled method's BLAS factorisation: its two "
                         "chains run at once on 2, in turn on 1, with the same result "
                         "(1 beside another design or the bound on 2 cores)")
    threads_from: float = _s(1e7, "... when the factorisation's work M·(N(N+1)/2)³ is "
                                  "this or more (a smaller one is faster on one thread)")
    single_from: int = _s(300, "the compiled method factors Schur-complement blocks of this "
                               "many unknowns or more in single precision first (0: never)")
    single_rtol: float = _s(1e-12, "... each solve from that factor is refined against H (by "
                                   "conjugate gradients) to this relative residual, else H "
                                   "is factored in double for the rest of the solve")
    single_steps: int = _s(20, "... in at most this many conjugate-gradient steps")
    start_shift: float = _s(1e-8, "the default start's s and z are shifted into the cone "
                                  "when their most negative eigenvalue is above -this·‖·‖")
    blas_from: int = _s(28, "Schur-complement blocks of this many unknowns or more are "
                            "factored with scipy's BLAS in the C kernel")


@dataclass(frozen=True)
class BarrierSettings:
    """Problem 1's barrier method (mrdesign.solvers.barrier)."""

    tol: float = _s(1e-8, "the duality gap m/t is driven below this · max(1, "
                          "objective)")
    t_growth: float = _s(50.0, "growth of t between centerings")
    centred: float = _s(1e-3, "a point is centred when half the squared Newton "
                              "decrement is below this")
    max_steps: int = _s(100, "Newton steps allowed in one solve")
    line_steps: int = _s(4, "1-D Newton steps of the exact line search along a Newton step")
    step_cap: float = _s(1e6, "the line search's bracket ends at most this far along the step")
    t_floor: float = _s(1e-6, "the first t is at least this · (slack rows) / |γ²| (a start "
                              "whose own centring t is tiny or negative)")
    halvings: int = _s(60, "halvings of a step whose slack rounding left outside the cone "
                           "before the solve is given up")


@dataclass(frozen=True)
class AlgorithmSettings:
    """Algorithm 1's iterations, retries and stopping (mrdesign.design.start, run)."""

    accept_rtol: float = _s(1e-7, "a proposal whose exact γ exceeds the previous γ by more "
                                  "than this (relative) is refused")
    settled_rtol: float = _s(1e-4, "an optimal Problem 1 refused but within this of γ has "
                                   "converged for that P: its other solvers are skipped")
    flat_rtol: float = _s(1e-6, "when Problem 1 finds nothing below γ after γ fell by less "
                                "than this (relative) over the last algorithm.flat_window iterations, "
                                "Algorithm 1 has converged")
    flat_window: int = _s(3, "iterations over which algorithm.flat_rtol is measured")
    extrapolation_steps: int = _s(4, "doublings of the step beyond an accepted proposal "
                                     "tried while the exact norm falls (0: none)")
    family_extrapolation_steps: int = _s(8, "the same for a family (models:), on the worst "
                                            "norm: its steps along a kink of the worst case "
                                            "are shorter")
    family_threads: int = _s(0, "threads analysing a family's models side by side and "
                                "solving its Problem 1 blocks in batches (the compiled "
                                "analysis and LAPACK release the GIL; 0: the machine's cores)")
    auto_rtol: float = _s(1e-5, "design.iterations: auto stops when γ fell by less than this "
                                "(relative) over the last algorithm.auto_window iterations")
    auto_window: int = _s(10, "iterations over which algorithm.auto_rtol is measured")
    auto_max_iterations: int = _s(500, "design.iterations: auto runs at most this many")
    auto_gap: float = _s(1e-4, "design.iterations: auto also stops when γ is within this "
                               "(relative) of the optimality bound γ*, once it is known")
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
    parallel_min_size: int = _s(100, "Problem 1 runs in worker processes when M·N_d is at "
                                     "least this (without the barrier method)")


@dataclass(frozen=True)
class StartsSettings:
    """The starts of design.starts and the bound's controller as a start (mrdesign.design.starts)."""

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
    flat_starts: bool = _s(True, "the starts after the first (design.starts) stop when γ "
                                 "fell by less than starts.start_rtol over algorithm.auto_window iterations, "
                                 "within the spec's iterations")
    start_rtol: float = _s(1e-4, "... that relative fall (they look for a lower basin than "
                                 "start 0's; the best start's γ is within about this of "
                                 "where it would end)")


@dataclass(frozen=True)
class HinfSettings:
    """Exact norms (mrdesign.plant.hinf)."""

    rtol: float = _s(1e-10, "every exact H∞ norm lies in [γ, γ (1 + 2 rtol)] of the γ "
                            "returned (the symplectic pencil's and AB13DD's)")
    unit_circle_rtol: float = _s(1e-6, "a pencil eigenvalue this near the unit circle in "
                                       "modulus is a crossing (a looser value costs "
                                       "frequency evaluations, not accuracy)")
    feedthrough_margin: float = _s(1e-6, "AB13DD instead of the pencil when ‖D‖ is within "
                                         "this of the lower bound (γ²I - DᵀD nearly "
                                         "singular)")
    max_sweeps: int = _s(30, "AB13DD instead of the pencil after this many rises of the "
                             "lower bound")


@dataclass(frozen=True)
class VerifySettings:
    """Verification and certificates (mrdesign.checks.verify)."""

    certificate_rtols: tuple = _s((1e-6, 1e-5, 1e-4, 1e-3),
                                  "the certificate is sought at γ (1 + rtol), these in turn")
    certificate_scan: tuple = _s((-14, 3), "an analysis P moved inside at γ_c along the "
                                           "Lyapunov direction: ε = ‖P‖/‖Q‖·10^i, i in "
                                           "range(first, last), scanned")
    certificate_golden_steps: int = _s(30, "... then golden-section steps in log ε")
    budget_s: float = _s(120.0, "seconds for the certificate LMIs of the final "
                                "verification, fallbacks included")
    lifted_rtol: float = _s(1e-3, "a design verifies when its certified γ is within this of "
                                  "the lifted H∞ norm")
    analyze_rtol: float = _s(1e-4, "`mrdesign analyze` (and api.analyze) accepts a design when "
                                   "its certified γ is within this of the lifted H∞ norm "
                                   "(--rtol)")
    polish_s: float = _s(10.0, "seconds for tighter certificates once one certifies")
    stability_tol: float = _s(1e-9, "eigenvalues with |λ| >= 1 - this count as not stable "
                                    "(well-posedness)")


@dataclass(frozen=True)
class BoundSettings:
    """The optimality bound (mrdesign.methods.bound)."""

    remedies: tuple = _s(
        None, "the same for the optimality bound's SDP, with its value to 1e-7 relative "
        "second (a degenerate optimum where 1e-8 can end inaccurate: corpus he1)",
        lambda: (_remedies()[0], _opts(tol_gap_rel=1e-7), *_remedies()[1:]))
    rtol: float = _s(1e-3, "the bound's recovered controller must reach γ* within this")
    margins: tuple = _s((1e-8, 1e-6), "margins μ of the bound SDP's LMIs (≽ μI), tried "
                                      "in turn while it solves but its controller "
                                      "misses γ* (the smaller: the tighter γ*)")


@dataclass(frozen=True)
class NumericsSettings:
    """Small dense algebra, scaling, batch."""

    lyapunov_direct_max: int = _s(10, "below this size the Lyapunov equation is solved by its "
                                      "Kronecker system in numpy")
    scaling_threshold: float = _s(8.0, "state scale ratios max(D)/min(D) up to this are not "
                                       "worth a change of coordinates")
    dask_connect_timeout: str = _s("10s", "how long `--executor dask` tries to reach its "
                                          "scheduler")
    continuous_hint_radius: float = _s(2.0, "a discrete plant whose A has a spectral radius "
                                            "above this gets, when its design fails, the hint "
                                            "that A may be a continuous-time model")


@dataclass(frozen=True)
class RatesSettings:
    """The sampling-rate study (mrdesign.rates)."""

    max_offsets: int = _s(64, "rates.offsets: best tries every offset of the studied channels "
                              "when there are at most this many combinations of them, else "
                              "the given ones")


@dataclass(frozen=True)
class Settings:
    """The numerical settings of a run, one group per stage (see the module docstring)."""

    lmi: LMISettings = field(default_factory=LMISettings,
         metadata={"doc": "the margins of the strict LMIs (mrdesign.lmi)"})
    clarabel: ClarabelSettings = field(default_factory=ClarabelSettings,
              metadata={"doc": "Clarabel's and SCS's options, and the remedy ladders (mrdesign.solvers)"})
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings,
              metadata={"doc": "how the analysis LMI (A) is solved and its point kept (mrdesign.methods.analysis)"})
    structured: StructuredSettings = field(default_factory=StructuredSettings,
                metadata={"doc": "the structured analysis method (mrdesign.methods.structured)"})
    hsd: HSDSettings = field(default_factory=HSDSettings,
         metadata={"doc": "the homogeneous self-dual method (mrdesign.solvers.hsd, and the C kernel)"})
    barrier: BarrierSettings = field(default_factory=BarrierSettings,
             metadata={"doc": "Problem 1's barrier method (mrdesign.solvers.barrier)"})
    algorithm: AlgorithmSettings = field(default_factory=AlgorithmSettings,
               metadata={"doc": "Algorithm 1's iterations, retries and stopping (mrdesign.design.start, run)"})
    starts: StartsSettings = field(default_factory=StartsSettings,
            metadata={"doc": "the starts of design.starts and the bound's controller as a start (mrdesign.design.starts)"})
    hinf: HinfSettings = field(default_factory=HinfSettings,
          metadata={"doc": "exact norms (mrdesign.plant.hinf)"})
    verify: VerifySettings = field(default_factory=VerifySettings,
            metadata={"doc": "verification and certificates (mrdesign.checks.verify)"})
    bound: BoundSettings = field(default_factory=BoundSettings,
           metadata={"doc": "the optimality bound (mrdesign.methods.bound)"})
    numerics: NumericsSettings = field(default_factory=NumericsSettings,
              metadata={"doc": "small dense algebra, scaling, batch"})
    rates: RatesSettings = field(default_factory=RatesSettings,
                                 metadata={"doc": "the sampling-rate study"})

    def replace(self, **groups: Mapping[str, Any]) -> "Settings":
        """A copy with some fields replaced, by group: ``replace(hsd={"reltol": 1e-5})``.
        An unknown group or field is a TypeError."""
        changed = {}
        for name, values in groups.items():
            if name not in GROUP_NAMES:
                raise TypeError(f"Settings has no group {name!r}; groups: "
                                f"{', '.join(GROUP_NAMES)}")
            changed[name] = replace(getattr(self, name), **values)
        return replace(self, **changed)

    @classmethod
    def doc(cls, name: str) -> str:
        """The one-line description of a field, by its dotted name ("hsd.reltol")."""
        group, _, key = name.partition(".")
        return next(f.metadata["doc"] for f in fields(_GROUP_TYPES[group]) if f.name == key)

    @classmethod
    def table(cls) -> list[tuple[str, Any, str]]:
        """(dotted name, default, description) of every field, group by group."""
        d = cls()
        return [(f"{g}.{f.name}", getattr(getattr(d, g), f.name), f.metadata["doc"])
                for g in GROUP_NAMES for f in fields(_GROUP_TYPES[g])]

    @classmethod
    def groups(cls) -> list[tuple[str, str]]:
        """(name, description) of every group, in order."""
        return [(f.name, f.metadata["doc"]) for f in fields(cls)]


#: the groups' names, in order, and their types
GROUP_NAMES = tuple(f.name for f in fields(Settings))
_GROUP_TYPES = {"lmi": LMISettings, "clarabel": ClarabelSettings,
                "analysis": AnalysisSettings, "structured": StructuredSettings, "hsd": HSDSettings, "barrier": BarrierSettings, "algorithm": AlgorithmSettings, "starts": StartsSettings, "hinf": HinfSettings, "verify": VerifySettings, "bound": BoundSettings, "numerics": NumericsSettings,
                "rates": RatesSettings}

#: the settings every function uses unless given others
DEFAULTS = Settings()
