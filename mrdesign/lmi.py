"""The LMIs of METHOD §5-7 in periodic form, one builder each, solved by Clarabel.

Each builder is written once against a backend of :mod:`mrdesign.conic`: by default the direct
Clarabel assembly (fast), or cvxpy (the straightforward reference, and SCS).

Strict LMIs do not exist in floating point: every ``≺ 0`` is imposed as ``≼ -μ·I`` and every
``P ≻ 0`` as ``P ≽ μ·I``. The analysis and Problem 1 take μ = :data:`MARGIN_REL` · max(1, γ_ref)
with γ_ref the current estimate of γ. The margin only keeps the problems strictly posed (the
reported γ is certified separately, :func:`certificate_lmi`); it moves the LMI optimum by
roughly μ times the loop's state amplification, so it must stay small: with μ ∝ γ² instead,
two of 20 random problems with γ of 400 and 1150 had their LMI optimum off by 1e-4 and 2e-3,
with μ ∝ γ by 1e-6 and 2e-6.

Structural zeros: F_k is built as T̂_k' F̂_k, where the rows of T̂_k select the actuators updated
at k and F̂_k is the variable, and L_k as L̂_k Ŝ_k likewise; a row (column) of a channel that is
not active at k is therefore a constant 0 in the problem, and exactly 0.0 in the result.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace as _replace

from concurrent.futures.process import BrokenProcessPool

import numpy as np

from . import analysis_ipm, barrier
from .conic import (OPTIMAL, OPTIMAL_INACCURATE, ClarabelBackend, CvxpyBackend,
                    SolverCache, ruiz_scaling, solve_psd_conic)
from .errors import SolverError
from .periodic import DesignPlant
from .sparse import CSC, CooPlan

#: margin of the strict LMIs relative to γ (see the module docstring)
MARGIN_REL = 1e-9
#: margin used by the initial-gain LMIs (Theorems 5.2, 5.3), which only need to be well posed
INIT_MARGIN = 1e-6

#: backends by name: Clarabel with the analysis and Problem 1 LMIs assembled in numpy
#: ("clarabel"), the same through the expression layer of mrdesign.conic ("clarabel-expr",
#: the reference the numpy assembly is tested against), and cvxpy with Clarabel or SCS
BACKENDS = ("clarabel", "clarabel-expr", "cvxpy-clarabel", "cvxpy-scs")

_SCS_SETTINGS = {"eps": 1e-9, "max_iters": 200_000}

#: the analysis LMI asks for γ² to 1e-7 relative (γ to 5e-8), not Clarabel's default 1e-8:
#: at the optimum of an H∞ LMI strict complementarity typically fails, and Clarabel then stalls
#: between 1e-8 and 1e-7 ("AlmostSolved") on about one solve in ten; feasibility stays at 1e-8
ANALYSIS_SETTINGS = {"clarabel": {"tol_gap_rel": 1e-7}, "clarabel-expr": {"tol_gap_rel": 1e-7},
                     "cvxpy-clarabel": {"tol_gap_rel": 1e-7}}

#: added for the reduced analysis of a stable loop (design.fast): Clarabel's iterative
#: refinement of each KKT solve off, 10 % faster on the paper's example, the same γ to 2e-8
#: there; the full problem with the usual settings remains the fallback
FAST_ANALYSIS_SETTINGS = {"iterative_refinement_enable": False}

#: the reduced analysis of a stable loop solved by :func:`_reduced_analysis`: Clarabel's
#: chordal decomposition off (it found nothing but the decoupled rows, now dropped first) and
#: its equilibration replaced by ours, so that ``update`` can reuse one solver across a run.
#: Paper, 61 captured analyses: 14.5 → 12.5 iterations, 24.6 → 21.5 ms each (session 8).
#: Feasibility to 1e-8 (Clarabel's default), then the point moved inside (A) with its margin
#: (:func:`mrdesign.analysis_ipm.restore_margin`): 13.1 → 12.1 iterations, and Problem 1 from
#: that P takes 8 % fewer barrier steps (session 9; at 1e-9 the points were outside (A) too,
#: by a median 6.5 μ, with only P ≽ μI checked)
REUSE_SETTINGS = {"chordal_decomposition_enable": False, "equilibrate_enable": False,
                  "tol_feas": 1e-8}

#: a point of the structured analysis (mrdesign.analysis_ipm) is used when its γ is within
#: this of the exact lifted norm (the optimum), after it has been moved into the LMI's set.
#: 1e-5 until session 7 refused every point on some N = 8 loops (moved inside, their γ was
#: 1.0-2.4e-5 above the norm; random n = 4, M = 12, seed 12: 5.02 s and gap to the bound
#: 1.02266 with Clarabel, 4.16 s and 1.02135 with all 61 structured at 1e-4)
STRUCTURED_GAMMA_RTOL = 1e-4

#: the reduced analysis is solved again in congruence-scaled coordinates
#: (:func:`_congruence_analysis`) when its point, moved inside (A), is this far above the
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
#: :func:`congruence` raises P_ref's eigenvalues to this fraction of its largest
CONGRUENCE_FLOOR = 1e-9

#: Clarabel settings tried in turn when an analysis LMI does not solve to optimality: the
#: dense cyclic LMI fails with the defaults on about 1 random problem in 5 (numerical error),
#: and badly scaled periodic ones (γ in the hundreds) now and then; with equilibration off,
#: or more regularisation and iterations, most of those solve
REMEDIES = ({}, {"equilibrate_enable": False},
            {"static_regularization_constant": 1e-6, "max_iter": 500},
            {"static_regularization_constant": 1e-6, "max_iter": 500,
             "equilibrate_enable": False})

#: the certificate is computed at γ_c = γ (1 + rtol), the first of these that verifies
CERTIFICATE_RTOLS = (1e-6, 1e-5, 1e-4, 1e-3)


def backend_for_solver(solver: str) -> str:
    """The backend of a spec's ``design.solver``: CLARABEL → direct Clarabel, SCS → cvxpy."""
    return {"CLARABEL": "clarabel", "SCS": "cvxpy-scs"}[solver.upper()]


def make_backend(backend: str = "clarabel", settings: dict | None = None):
    if backend in ("clarabel", "clarabel-expr"):
        return ClarabelBackend(settings)
    if backend == "cvxpy-clarabel":
        return CvxpyBackend("CLARABEL", settings)
    if backend == "cvxpy-scs":
        return CvxpyBackend("SCS", {**_SCS_SETTINGS, **(settings or {})})
    raise ValueError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")


@dataclass(frozen=True)
class SolveInfo:
    """What the solver said about one SDP."""

    what: str
    status: str
    solve_time: float | None
    #: "clarabel", "barrier" (mrdesign.barrier), "structured" (mrdesign.analysis_ipm) or
    #: "clarabel after structured" (the structured method failed, Clarabel solved it)
    method: str = "clarabel"


def margin_for(gamma_ref: float) -> float:
    """The margin μ of the strict LMIs for a γ estimate (module docstring)."""
    return MARGIN_REL * max(1.0, float(gamma_ref))


def _solve(be, what: str, allow_inaccurate: bool = False) -> SolveInfo:
    status = be.solve()
    ok = (OPTIMAL, OPTIMAL_INACCURATE) if allow_inaccurate else (OPTIMAL,)
    if status not in ok:
        raise SolverError(what, status)
    return SolveInfo(what, status, be.solve_time)


def _solve_explained(build, backend: str, what: str, why_infeasible: str):
    """Build and solve an initial-gain LMI, with what an infeasible status means added to
    the error. An inaccurate solve is accepted (and its status returned): initial gains are
    only Algorithm 1's starting point, and their exact norm is checked before anything
    else. A failed solve (insufficient_progress, numerical_error, ...) is retried with each
    of :data:`REMEDIES`; an infeasible one is not. ``build(be)`` adds the problem to a fresh
    backend and returns what to read back. Returns (backend, handles, info)."""
    first_error = None
    for extra in ({},) if backend == "cvxpy-scs" else REMEDIES:   # REMEDIES are Clarabel's
        be = make_backend(backend, extra or None)
        handles = build(be)
        try:
            return be, handles, _solve(be, what, allow_inaccurate=True)
        except SolverError as exc:
            if exc.status.startswith("infeasible"):
                raise SolverError(exc.what, exc.status, why_infeasible) from None
            first_error = first_error or exc
    raise first_error


def _solve_with_remedies(build, backend: str, base: dict, what: str, allow_inaccurate: bool,
                         remedies=None):
    """Build and solve with each settings in ``remedies`` (after ``base``) until one is
    optimal; then the first inaccurate result if allowed; otherwise raise the first error.
    ``build(be)`` adds the problem to a fresh backend and returns what to read back."""
    first_error, inaccurate = None, None
    if remedies is None:
        remedies = ({},) if backend == "cvxpy-scs" else REMEDIES   # REMEDIES are Clarabel's
    for extra in remedies:
        be = make_backend(backend, {**base, **extra})
        handles = build(be)
        try:
            info = _solve(be, what, allow_inaccurate=True)
        except SolverError as exc:
            first_error = first_error or exc
            continue
        if info.status == OPTIMAL:
            return be, handles, info
        inaccurate = inaccurate or (be, handles, info)
    if inaccurate is not None:
        if allow_inaccurate:
            return inaccurate
        raise SolverError(what, inaccurate[2].status)
    raise first_error


def _scalar(be, v) -> float:
    return float(np.asarray(be.value(v)).reshape(-1)[0])


def _selector(active: np.ndarray) -> np.ndarray:
    """Rows of the identity for the active entries: (n_active, len(active))."""
    idx = np.flatnonzero(active)
    E = np.zeros((len(idx), len(active)))
    E[np.arange(len(idx)), idx] = 1.0
    return E


def _sym(X):
    return (X + X.T) / 2


def _structured(be, active: np.ndarray, N_d: int, rows: bool):
    """Variables with the structure of F_k (rows=True) or L_k, one per k; None where inactive."""
    out = []
    for act in active:
        r = int(act.sum())
        out.append(None if r == 0 else be.var((r, N_d) if rows else (N_d, r)))
    return out


def _gain_expr(v, act: np.ndarray, rows: bool, shape):
    """F_k = T̂_k' F̂_k or L_k = L̂_k Ŝ_k; a constant zero matrix when nothing is active."""
    if v is None:
        return np.zeros(shape)
    sel = _selector(act)
    return sel.T @ v if rows else v @ sel


def _scatter(be, vars_, active: np.ndarray, rows: bool, shape) -> np.ndarray:
    """Solved F̂_k / L̂_k scattered into zero arrays; inactive entries stay exactly 0.0."""
    out = np.zeros(shape)
    for k, v in enumerate(vars_):
        if v is None:
            continue
        idx = np.flatnonzero(active[k])
        if rows:
            out[k][idx, :] = be.value(v)
        else:
            out[k][:, idx] = be.value(v)
    return out


def _block_A(be, Pk, Pj, PA, PB, E1, E2, g, nd: int):
    """The matrix of (A): [[-P_k + E1'E1, E1'E2, (P_j Acl)'], [·, E2'E2 - γ²I, (P_j Bcl)'],
    [P_j Acl, P_j Bcl, -P_j]]."""
    return be.bmat([
        [-Pk + E1.T @ E1, E1.T @ E2, PA.T],
        [E2.T @ E1, E2.T @ E2 - g * np.eye(nd), PB.T],
        [PA, PB, -Pj],
    ])


def _block_unreduced(be, Pk, Pj, A, B, E1, E2, g):
    """(A) with the -P_j block eliminated, linear in P for fixed gains:
    [[A'P_j A - P_k + E1'E1, A'P_j B + E1'E2], [·, B'P_j B + E2'E2 - γ²I]]."""
    nd = B.shape[1]
    PA = Pj @ A
    APA = A.T @ PA
    APB = A.T @ (Pj @ B)
    return be.bmat([
        [APA - Pk + E1.T @ E1, APB + E1.T @ E2],
        [APB.T + E2.T @ E1, B.T @ (Pj @ B) + E2.T @ E2 - g * np.eye(nd)],
    ])


# --------------------------------------------------------------------------------------------
# Theorem 5.1, periodic form: analysis of given gains


def _svec_order(n: int):
    """(rows, cols, scale) of Clarabel's svec: upper triangle column by column, √2 off the
    diagonal."""
    cols = np.concatenate([np.full(c + 1, c) for c in range(n)])
    rows = np.concatenate([np.arange(c + 1) for c in range(n)])
    return rows, cols, np.where(rows == cols, 1.0, np.sqrt(2.0))


@functools.lru_cache(maxsize=16)
def _analysis_structure(M: int, N: int, nd: int, p_cones: bool):
    """What :func:`_analysis_conic`'s data owe to the sizes alone, computed once per shape:
    svec positions, the rows and columns of every coefficient and their CSC sort."""
    s = N + nd
    npar = N * (N + 1) // 2
    nv = M * npar + 1
    a_t, b_t = np.triu_indices(N)
    r_s, c_s, sc_s = _svec_order(s)               # LMI block svec positions
    r_p, c_p, _ = _svec_order(N)                  # P cone svec positions
    sv, svp = len(r_s), len(r_p)
    step = sv + (svp if p_cones else 0)           # rows per k: LMI_k, then P_k's cone
    off = np.arange(M) * step
    pos_s = np.full((s, s), -1)
    pos_s[r_s, c_s] = np.arange(sv)
    pos_p = np.full((N, N), -1)
    pos_p[r_p, c_p] = np.arange(svp)
    kcol = np.arange(M)[:, None] * npar + np.arange(npar)[None, :]
    # P_{k+1} in LMI_k (all svec positions), -P_k in its top-left, γ² in its lower right
    jcol = ((np.arange(M) + 1) % M)[:, None, None] * npar + np.arange(npar)[None, :, None]
    rows = [np.broadcast_to(off[:, None, None] + np.arange(sv)[None, None, :], (M, npar, sv)),
            off[:, None] + pos_s[a_t, b_t][None, :],
            off[:, None] + pos_s[N + np.arange(nd), N + np.arange(nd)][None, :]]
    cols = [np.broadcast_to(jcol, (M, npar, sv)), kcol, np.full((M, nd), M * npar)]
    if p_cones:                                   # P_k - μI
        rows.append(off[:, None] + sv + pos_p[a_t, b_t][None, :])
        cols.append(kcol)
    plan = CooPlan(np.concatenate([np.ravel(r) for r in rows]),
                   np.concatenate([np.ravel(c) for c in cols]), (M * step, nv))
    t_scale = np.where(a_t == b_t, 1.0, np.sqrt(2.0))
    fixed = [np.broadcast_to(-t_scale, (M, npar)).ravel(), np.full(M * nd, -1.0)]
    if p_cones:
        fixed.append(np.broadcast_to(-t_scale, (M, npar)).ravel())
    b_p = -(r_p == c_p).astype(float)
    return dict(a_t=a_t, b_t=b_t, r_s=r_s, c_s=c_s, sc_s=sc_s, half=a_t == b_t, plan=plan,
                fixed=np.concatenate(fixed), b_p=b_p, nv=nv,
                sizes=[s, N] * M if p_cones else [s] * M)


def _analysis_conic(Acl, Bcl, E1k, E2k, mu: float, p_cones: bool = True, margin=None):
    """The analysis LMI of :func:`analysis_lmi` as Clarabel data (q, A, b, cone sizes):
    variables P_k (upper triangle, row-major, k = 0..M-1) then γ²; cones, for each k, the
    block -(A)_k - μI of size N + n_d, then P_k - μI. Entry (r, c) of the coefficient of
    P_j[a, b] in W_k'P_jW_k (W_k = [Acl_k Bcl_k]) is W[a, r]W[b, c] + W[b, r]W[a, c].

    ``p_cones=False`` leaves out the P_k ≽ μI cones. For a stable loop they are implied: the
    state block of (A) gives P_k ≽ Acl_k'P_{k+1}Acl_k + μI, so over one period
    P_0 ≽ Φ'P_0Φ + μI, and with ρ(Φ) < 1 that makes P_0 ≻ μI (Lyapunov), and every P_k
    likewise. Clarabel then solves a quarter faster (paper's example: 40 → 30 ms).

    ``margin`` (M, s, s): the blocks -(A)_k - μ·margin_k instead of -(A)_k - μI
    (:func:`_congruence_analysis`)."""
    M, N, _ = Acl.shape
    nd = Bcl.shape[2]
    st = _analysis_structure(M, N, nd, p_cones)
    a_t, b_t, r_s, c_s, sc_s = st["a_t"], st["b_t"], st["r_s"], st["c_s"], st["sc_s"]
    W = np.concatenate([Acl, Bcl], axis=2)        # (M, N, s)
    # C[k, t, p]: coefficient of P_{k+1}[t] in W_k'P W_k at svec position p (scaled)
    Wa, Wb = W[:, a_t], W[:, b_t]
    C = Wa[:, :, r_s] * Wb[:, :, c_s] + Wb[:, :, r_s] * Wa[:, :, c_s]
    C[:, st["half"]] *= 0.5
    C *= sc_s
    A = st["plan"].build(np.concatenate([C.ravel(), st["fixed"]]))
    # b: svec of the constant parts, -E'E - μI (and -μI for the P cones)
    E = np.concatenate([E1k, E2k], axis=2)        # (M, p, s)
    EE = np.swapaxes(E, 1, 2) @ E
    if margin is None:
        b_lmi = -(EE[:, r_s, c_s] * sc_s) - mu * (r_s == c_s)
    else:
        b_lmi = -((EE + mu * margin)[:, r_s, c_s] * sc_s)
    if p_cones:
        b = np.concatenate([b_lmi, np.broadcast_to(mu * st["b_p"], (M, st["b_p"].size))],
                           axis=1).ravel()
    else:
        b = b_lmi.ravel()
    q = np.zeros(st["nv"])
    q[-1] = 1.0
    return q, A, b, list(st["sizes"])


def _drop_decoupled(data, Acl, Bcl, E1k, E2k):
    """The data of :func:`_analysis_conic` (without P cones) with the decoupled noise rows of
    each block removed: a disturbance that acts on nothing at step k (its columns of
    [Acl_k Bcl_k] and [E1_k E2_k] zero: the noise of a sensor not read at k) leaves only
    γ² - μ ≥ 0 in its row and column of (A)_k, implied by any other disturbance row. Cones
    shrink (the paper: from 10 to 8-9); the variables are the same. If no disturbance row
    would remain anywhere, the data are returned as they are."""
    q, A, b, sizes = data
    M, N, _ = Acl.shape
    W = np.concatenate([Acl, Bcl], axis=2)
    E = np.concatenate([E1k, E2k], axis=2)
    s = W.shape[2]
    acts = np.ones((M, s), dtype=bool)
    acts[:, N:] = np.any(W[:, :, N:] != 0, axis=1) | np.any(E[:, :, N:] != 0, axis=1)
    if acts.all() or not acts[:, N:].any():
        return data
    r, c, _ = _svec_order(s)
    keep = (acts[:, r] & acts[:, c]).ravel()              # (M · s(s+1)/2) rows
    return (q, A.select_rows(np.flatnonzero(keep)), b[keep],
            [int(n) for n in acts.sum(axis=1)])


def _reduced_analysis(Acl, Bcl, E1k, E2k, mu: float, settings: dict, reuse, margin=None,
                      trace_weight: float = 0.0):
    """The reduced analysis (no P cones, decoupled rows dropped, :func:`_drop_decoupled`)
    equilibrated here (:func:`mrdesign.conic.ruiz_scaling`) and solved by Clarabel with
    chordal decomposition and its own equilibration off, so that one solver serves the whole
    run (``reuse``, a :class:`mrdesign.conic.SolverCache`). ``trace_weight`` w: minimise
    γ² + w Σ_k tr P_k instead (:func:`_congruence_analysis`). (status, x, time)."""
    q, A, b, sizes = _drop_decoupled(_analysis_conic(Acl, Bcl, E1k, E2k, mu, False, margin),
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


def congruence(P: np.ndarray, floor: float = CONGRUENCE_FLOOR):
    """(T, T⁻¹) per step with T_k'P_kT_k = I, P_k's eigenvalues first raised to ``floor``
    times its largest (P may be a solver's point, slightly indefinite): T_k = V_k Λ_k^{-1/2}."""
    ev, V = np.linalg.eigh((P + np.swapaxes(P, 1, 2)) / 2)
    ev = np.maximum(ev, floor * np.maximum(ev[:, -1:], 1e-300))
    sq = np.sqrt(ev)[:, None, :]
    return V / sq, np.swapaxes(V * sq, 1, 2)


def _congruence_analysis(Acl, Bcl, E1k, E2k, mu: float, P_ref: np.ndarray, settings: dict,
                         gamma_ref: float = 1.0):
    """The reduced analysis in the coordinates ξ_k = T_k⁻¹x_k of :func:`congruence` (P_ref):
    the loop T_{k+1}⁻¹Acl_kT_k, T_{k+1}⁻¹Bcl_k, E1_kT_k, whose X_k = T_k'P_kT_k are near I
    when P_ref is near the optimum, and the same set: -(A)_k ≽ μI becomes ≽ μ diag(T_k'T_k, I).
    Solved as :func:`_reduced_analysis` (a new solver: the pattern is dense), moved inside
    there by both :func:`mrdesign.analysis_ipm.restore_state_blocks` and
    :func:`mrdesign.analysis_ipm.restore_margin` (their Lyapunov direction now shaped like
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
    status, x, t = _reduced_analysis(At, Bt, E1t, E2k, mu, settings, None, margin, w)
    if status != OPTIMAL or x is None or not np.all(np.isfinite(x)):
        return status, None, t, None
    scaled = analysis_ipm.AnalysisLMI(At, Bt, E1t, E2k, mu, margin)
    lmi = analysis_ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    X, _ = scaled.unpack(x)
    P_raw = np.swapaxes(Ti, 1, 2) @ X @ Ti
    best = None
    for restore in (analysis_ipm.restore_state_blocks, analysis_ipm.restore_margin):
        y = restore(scaled, x)
        if y is None:
            continue
        X, g2 = scaled.unpack(y)
        y = lmi.pack(np.swapaxes(Ti, 1, 2) @ X @ Ti, g2)
        # the map back rounds: inside in the original coordinates too (a γ² bump, or a tiny
        # move of P)
        yi = analysis_ipm.inside(lmi, y)
        y = yi if yi is not None else analysis_ipm.restore_state_blocks(lmi, y)
        if y is not None and (best is None or y[-1] < best[-1]):
            best = y
    return status, best, t, P_raw


def _conic_with_remedies(data, base: dict, what: str, allow_inaccurate: bool, remedies=None):
    """:func:`_solve_with_remedies` for data already in Clarabel's form: (x, SolveInfo)."""
    q, A, b, sizes = data
    first_error, inaccurate = None, None
    for extra in (remedies or REMEDIES):
        status, x, t = solve_psd_conic(q, A, b, sizes, {**base, **extra})
        if status == OPTIMAL:
            return x, SolveInfo(what, status, t)
        if status == OPTIMAL_INACCURATE:
            inaccurate = inaccurate or (x, SolveInfo(what, status, t))
        else:
            first_error = first_error or SolverError(what, status)
    if inaccurate is not None:
        if allow_inaccurate:
            return inaccurate
        raise SolverError(what, inaccurate[1].status)
    raise first_error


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
    leaves out the implied P_k ≽ μI cones (:func:`_analysis_conic`), on every backend; the P
    found is checked against μ, and the full problem solved if it falls short. Loops with
    N >= :func:`mrdesign.analysis_ipm.min_states` states are then solved by the structured
    method of :mod:`mrdesign.analysis_ipm` first, unless ``structured=False``; when it fails
    and Clarabel solves the problem, ``info.method`` is "clarabel after structured".

    Clarabel solves the reduced problem first in the form of :func:`_reduced_analysis`
    (decoupled rows dropped, equilibrated here, one solver for a whole run when ``reuse``, a
    :class:`mrdesign.conic.SolverCache`, is given: the results are the same without it); if
    that is not optimal, or its P misses the margin, with its chordal decomposition and
    equilibration as before, then the full problem. The reduced problem's point is moved
    inside (A), margin μ kept, and given the least γ for its P
    (:func:`mrdesign.analysis_ipm.restore_margin`): Clarabel's feasibility tolerance leaves it
    outside by some μ. When that point is more than :data:`CONGRUENCE_GAMMA_RTOL` above
    ``gamma_ref`` (the exact norm) or the solve is not optimal, the problem is solved again in
    congruence-scaled coordinates (:func:`_congruence_analysis`, up to
    :data:`CONGRUENCE_PASSES` times, not after a pass that did not improve an optimal
    point) from Clarabel's P, or from ``P_prev`` (the previous
    analysis' P) when Clarabel gave none; the better point is kept, and ``info.method`` then
    ends in " (congruence-scaled)".
    """
    if gamma_ref is None:
        from .lifting import lifted_norm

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
        if (structured and stable and settings is None and N >= analysis_ipm.min_states()
                and M >= 3):
            method = "clarabel after structured"
            # large problems: the structured method (its module docstring); Clarabel when it
            # fails or its point does not keep the margins
            try:
                g2, Pv, _, elapsed, zmin = analysis_ipm.analysis(Acl, Bcl, E1k, E2k, mu)
                # kept if feasible (margins, in numpy) and optimal: its γ at the exact norm
                if (zmin >= -0.5 * mu
                        and np.sqrt(max(g2, 0.0)) <= gamma_ref * (1 + STRUCTURED_GAMMA_RTOL)
                        and np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6)):
                    return (float(np.sqrt(max(g2, 0.0))), Pv,
                            SolveInfo(what, OPTIMAL, elapsed, "structured"))
            except analysis_ipm.StructuredError:
                pass
        if stable and settings is None:
            fast = {**base, **FAST_ANALYSIS_SETTINGS}
            status, x, t = _reduced_analysis(Acl, Bcl, E1k, E2k, mu, fast, reuse)
            raw = x
            if status == OPTIMAL:
                # Clarabel's point is outside (A) by up to its feasibility tolerance: moved
                # inside, margin μ kept (:data:`REUSE_SETTINGS`)
                x = analysis_ipm.restore_margin(
                    analysis_ipm.AnalysisLMI(Acl, Bcl, E1k, E2k, mu), x)
            if raw is not None and not np.all(np.isfinite(raw)):
                raw = None
            if ((raw is not None or P_prev is not None)
                    and (status != OPTIMAL or x is None
                         or x[-1] > (gamma_ref * (1 + CONGRUENCE_GAMMA_RTOL)) ** 2)):
                # an ill-conditioned P: the same problem again in coordinates where it is
                # near I (:func:`_congruence_analysis`) for Clarabel's P, or the previous
                # analysis' without one; kept if it is the better point
                P_ref = unpack(raw) if raw is not None else P_prev
                scaled_method = f"{method} (congruence-scaled)"
                for _ in range(CONGRUENCE_PASSES):
                    st2, y2, t2, P_next = _congruence_analysis(Acl, Bcl, E1k, E2k, mu, P_ref,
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
                x, info = _conic_with_remedies(_analysis_conic(Acl, Bcl, E1k, E2k, mu, False),
                                               {**base, **FAST_ANALYSIS_SETTINGS}, what,
                                               allow_inaccurate, remedies)
                Pv = unpack(x)
                if np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
                    return (float(np.sqrt(max(x[M * npar], 0.0))), Pv,
                            _replace(info, method=method))
            except SolverError:
                pass                      # the full problem below
        x, info = _conic_with_remedies(_analysis_conic(Acl, Bcl, E1k, E2k, mu), base, what,
                                       allow_inaccurate, remedies)
        return (float(np.sqrt(max(x[M * npar], 0.0))), unpack(x),
                _replace(info, method=method))

    def builder(p_cones: bool):
        def build(be):
            P = [be.sym_var(N) for _ in range(M)]
            g = be.scalar_var()
            for k in range(M):
                j = (k + 1) % M
                be.psd(-_block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g),
                       mu)
                if p_cones:
                    be.psd(P[k], mu)
            be.minimize(g)
            return P, g
        return build

    for p_cones in ((False, True) if stable else (True,)):
        try:
            be, (P, g), info = _solve_with_remedies(
                builder(p_cones), backend,
                {**ANALYSIS_SETTINGS.get(backend, {}), **(settings or {})}, what,
                allow_inaccurate, None if settings is None else ({},))
        except SolverError:
            if p_cones:
                raise
            continue
        Pv = np.stack([_sym(be.value(Pk)) for Pk in P])
        if p_cones or np.linalg.eigvalsh(Pv)[:, 0].min() >= mu * (1 - 1e-6):
            return float(np.sqrt(max(_scalar(be, g), 0.0))), Pv, info


def _certificate_conic(Acl, Bcl, E1k, E2k, g2: float):
    """The certificate LMI of :func:`certificate_lmi` as Clarabel data: the analysis data of
    :func:`_analysis_conic` (μ = 0) with γ² a constant and the last variable t instead, which
    enters every cone as -t·I; minimise -t."""
    q, A, b, sizes = _analysis_conic(Acl, Bcl, E1k, E2k, 0.0)
    M, N, _ = Acl.shape
    nd = Bcl.shape[2]
    s = N + nd
    sv, svp = s * (s + 1) // 2, N * (N + 1) // 2
    r_s, c_s, _ = _svec_order(s)
    r_p, c_p, _ = _svec_order(N)
    off = np.arange(M) * (sv + svp)
    g_rows = (off[:, None] + np.flatnonzero((r_s == c_s) & (r_s >= N))[None, :]).ravel()
    b = b.copy()
    b[g_rows] += g2                     # +γ²I in the lower-right block of -(A), now constant
    diag = np.concatenate([(off[:, None] + np.flatnonzero(r_s == c_s)[None, :]).ravel(),
                           (off[:, None] + sv + np.flatnonzero(r_p == c_p)[None, :]).ravel()])
    r, c, v = A.coo()
    last = A.shape[1] - 1                # γ²'s column becomes t's
    keep = c != last
    A = CSC.from_coo(np.concatenate([r[keep], diag]),
                     np.concatenate([c[keep], np.full(diag.size, last)]),
                     np.concatenate([v[keep], np.ones(diag.size)]), A.shape)
    q = np.zeros(A.shape[1])
    q[-1] = -1.0
    return q, A, b, sizes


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
        q, A, b, sizes = _certificate_conic(Acl, Bcl, E1k, E2k, g2)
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
    P = [be.sym_var(N) for _ in range(M)]
    t = be.scalar_var()
    for k in range(M):
        j = (k + 1) % M
        blk = _block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g2)
        be.psd(-blk - t * np.eye(blk.shape[0]))
        be.psd(P[k] - t * np.eye(N))
    be.minimize(-t)
    # an inaccurate solve is fine here: the returned P is judged by its numpy eigenvalues
    info = _solve(be, "certificate LMI (A)", allow_inaccurate=True)
    Pv = np.stack([_sym(be.value(Pk)) for Pk in P])
    return Pv, _scalar(be, t), info


def analysis_block(P: np.ndarray, k: int, Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray,
                   E2k: np.ndarray, gamma: float) -> np.ndarray:
    """The matrix of (A) at time k in numpy (≺ 0 for a valid certificate)."""
    M = P.shape[0]
    j = (k + 1) % M
    E1, E2 = E1k[k], E2k[k]
    nd = E2.shape[1]
    PA, PB = P[j] @ Acl[k], P[j] @ Bcl[k]
    X = np.block([
        [-P[k] + E1.T @ E1, E1.T @ E2, PA.T],
        [E2.T @ E1, E2.T @ E2 - gamma**2 * np.eye(nd), PB.T],
        [PA, PB, -P[j]],
    ])
    return _sym(X)


# --------------------------------------------------------------------------------------------
# Problem 1 (§7): gains for fixed P_k


def _problem1_block(be, plant: DesignPlant, E1k, E2k, P, k: int, mu: float, g):
    """Adds block k of Problem 1 to ``be`` with new variables F̂_k, L̂_k; returns them."""
    M, N_d, m, q, nd = plant.M, plant.N_d, plant.m, plant.q, plant.n_d
    j = (k + 1) % M
    A, B, B2, C, D = plant.Ak[k], plant.Bk[k], plant.B2k[k], plant.Ck[k], plant.Dk[k]
    rT, rS = int(plant.T[k].sum()), int(plant.S[k].sum())
    Fv = be.var((rT, N_d)) if rT else None
    Lv = be.var((N_d, rS)) if rS else None
    Fk = _gain_expr(Fv, plant.T[k], True, (m, N_d))
    Lk = _gain_expr(Lv, plant.S[k], False, (N_d, q))
    Pj = P[j]
    BF = B @ Fk
    Z = np.zeros((N_d, N_d))
    Acl = be.bmat([[A - BF, BF], [Z, A - Lk @ C]])  # affine in F_k, L_k
    Bcl = be.bmat([[B2, np.zeros((N_d, plant.q2))], [B2, -(Lk @ D)]])
    PA, PB = Pj @ Acl, Pj @ Bcl
    be.psd(-_block_A(be, P[k], Pj, PA, PB, E1k[k], E2k[k], g, nd), mu)
    return Fv, Lv


def _problem1_uz(plant: DesignPlant, k: int):
    """The u (2N) and z = [v (2N); w (n_d)] of each free entry of F̂_k, L̂_k (row-major, F̂
    first): its term in [Acl Bcl] is u z'. Rows of (U (nvar, 2N), Zv (nvar, 2N + n_d));
    they depend on the plant only, not on P."""
    N, m2 = plant.N_d, plant.m2
    B, C, D = plant.Bk[k], plant.Ck[k], plant.Dk[k]
    ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
    rT, rS = len(ta), len(sa)
    n2, o = 2 * N, 2 * N + plant.n_d
    U = np.zeros((rT * N + N * rS, n2))
    Zv = np.zeros((rT * N + N * rS, o))
    r_f, c_f = np.divmod(np.arange(rT * N), N)              # F̂[r, c]
    U[:rT * N, :N] = B[:, ta][:, r_f].T
    Zv[np.arange(rT * N), c_f] = -1.0
    Zv[np.arange(rT * N), N + c_f] = 1.0
    r_l, c_l = np.divmod(np.arange(N * rS), rS)             # L̂[r, c]
    iL = rT * N + np.arange(N * rS)
    U[iL, N + r_l] = 1.0
    Zv[iL, N:n2] = -C[sa][c_l]
    Zv[iL, n2 + m2:] = -D[sa][c_l]
    return U, Zv


def _problem1_x0(plant: DesignPlant, E1k, E2k, P, ks, mu: float) -> np.ndarray:
    """The constant parts X0 of Problem 1's blocks ``ks``, stacked (len(ks), size, size):
    the slack -(A) - μI at F = L = 0, γ = 0 (filled block by block: np.block is slow)."""
    M, N, m2, nd = plant.M, plant.N_d, plant.m2, plant.n_d
    ks = np.asarray(ks, dtype=int)
    n2, o = 2 * N, 2 * N + nd
    size = o + n2
    Pk, Pj = P[ks], P[(ks + 1) % M]
    E1, E2 = E1k[ks], E2k[ks]
    E1t = np.swapaxes(E1, 1, 2)
    Acl0 = np.zeros((len(ks), n2, n2))
    Acl0[:, :N, :N] = plant.Ak[ks]
    Acl0[:, N:, N:] = plant.Ak[ks]
    Bcl0 = np.zeros((len(ks), n2, nd))
    Bcl0[:, :N, :m2] = plant.B2k[ks]
    Bcl0[:, N:, :m2] = plant.B2k[ks]
    X0 = np.empty((len(ks), size, size))
    X0[:, :n2, :n2] = -Pk + E1t @ E1
    X0[:, :n2, n2:o] = E1t @ E2
    X0[:, n2:o, n2:o] = np.swapaxes(E2, 1, 2) @ E2
    X0[:, o:, :n2] = Pj @ Acl0
    X0[:, o:, n2:o] = Pj @ Bcl0
    X0[:, o:, o:] = -Pj
    X0[:, n2:o, :n2] = np.swapaxes(X0[:, :n2, n2:o], 1, 2)
    X0[:, :o, o:] = np.swapaxes(X0[:, o:, :o], 1, 2)
    return -(X0 + np.swapaxes(X0, 1, 2)) / 2 - mu * np.eye(size)


def _problem1_parts(plant: DesignPlant, E1k, E2k, P, k: int, mu: float):
    """Block k of Problem 1 in structured form: the slack -(A) - μI is
    X0 + γ_k² Jγ - Σ_i θ_i (b_i a_i' + a_i b_i') with a_i = [0; P_j u_i], b_i = [z_i; 0].
    Returns (X0 (size, size), PU (nvar, 2N): the P_j u_i, Zv (nvar, 2N + n_d): the z_i).

    The gains enter (A) only through P_j Acl and P_j Bcl, and each entry of F̂_k or L̂_k
    (row-major, F̂ first) contributes a rank-one term (P_j u) z' there (u, z from the plant's
    columns and rows: :func:`_problem1_uz`)."""
    U, Zv = _problem1_uz(plant, k)
    PU = U @ P[(k + 1) % plant.M].T                          # (nvar, 2N): P_j u
    return _problem1_x0(plant, E1k, E2k, P, [k], mu)[0], PU, Zv


class Problem1Structure:
    """What the barrier's batch of Problem 1 blocks ``ks`` needs that does not depend on P
    (the u and z of every gain entry, padded to the largest block; where each block's
    variables sit in F and L): built once per Algorithm 1 run, not once per iteration."""

    def __init__(self, plant: DesignPlant, ks):
        N = plant.N_d
        n2, o = 2 * N, 2 * N + plant.n_d
        self.ks = np.asarray(ks, dtype=int)
        uz = [_problem1_uz(plant, k) for k in ks]
        self.nmax = nmax = max(U.shape[0] for U, _ in uz)
        B = len(ks)
        self.U = np.zeros((B, nmax, n2))
        self.b = np.zeros((B, nmax, o + n2))
        self.active = np.zeros((B, nmax), dtype=bool)
        # positions of each block's variables in [F.ravel(), L.ravel()] (F (M, m, N),
        # L (M, N, q)), F̂_k's rows ta and L̂_k's columns sa, row-major as in _problem1_uz
        self.where = np.zeros((B, nmax), dtype=int)
        nF = plant.M * plant.m * N
        for r, (k, (U, Zv)) in enumerate(zip(ks, uz)):
            nv = U.shape[0]
            self.U[r, :nv] = U
            self.b[r, :nv, :o] = Zv
            self.active[r, :nv] = True
            ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
            fpos = (k * plant.m + ta[:, None]) * N + np.arange(N)[None, :]
            lpos = nF + (k * N + np.arange(N)[:, None]) * plant.q + sa[None, :]
            self.where[r, :nv] = np.concatenate([fpos.ravel(), lpos.ravel()])

    def gather(self, F, L) -> np.ndarray:
        """The blocks' variables θ (len(ks), nmax) at gains F, L (0 in the padding)."""
        flat = np.concatenate([F.ravel(), L.ravel()])
        return np.where(self.active, flat[self.where], 0.0)

    def scatter(self, theta, shape_F, shape_L):
        """Gains F, L with the blocks' variables θ and zeros elsewhere."""
        nF = int(np.prod(shape_F))
        flat = np.zeros(nF + int(np.prod(shape_L)))
        flat[self.where[self.active]] = theta[self.active]
        return flat[:nF].reshape(shape_F), flat[nF:].reshape(shape_L)


def _problem1_conic(plant: DesignPlant, E1k, E2k, P, k: int, mu: float):
    """Block k of Problem 1 as Clarabel data (q, A, b, [size]) with the variables of
    :func:`_problem1_block` after a leading γ_k²: γ_k², F̂_k (row-major), L̂_k (row-major);
    assembled from the outer products of :func:`_problem1_parts`."""
    X0, PU, Zv = _problem1_parts(plant, E1k, E2k, P, k, mu)
    n2, nd = 2 * plant.N_d, plant.n_d
    o = n2 + nd
    size = o + n2
    # -(A) has -[[0, z (P_j u)'], [(P_j u) z', 0]]; its svec lives in the upper-right block
    rows_s, cols_s, sc_s = _svec_order(size)
    pos = np.full((size, size), -1)
    pos[rows_s, cols_s] = np.arange(len(rows_s))
    ii, ll = np.meshgrid(np.arange(o), np.arange(n2), indexing="ij")   # X[i, o + l]
    prow = pos[ii, o + ll]                                   # (o, 2N)
    vals = np.sqrt(2.0) * Zv[:, :, None] * PU[:, None, :]    # A = -svec(coef) = +√2 z (Pu)'
    nvar = 1 + PU.shape[0]
    rows = [np.broadcast_to(prow, vals.shape).ravel()]
    cols = [np.broadcast_to(1 + np.arange(vals.shape[0])[:, None, None], vals.shape).ravel()]
    data = [vals.ravel()]
    # γ_k²: +γ²I in the middle block of -(A)
    g_rows = pos[n2 + np.arange(nd), n2 + np.arange(nd)]
    rows.append(g_rows)
    cols.append(np.zeros(nd, dtype=int))
    data.append(-np.ones(nd))
    Acon = CSC.from_coo(np.concatenate(rows), np.concatenate(cols), np.concatenate(data),
                        (len(rows_s), nvar))
    b = X0[rows_s, cols_s] * sc_s
    q = np.zeros(nvar)
    q[0] = 1.0
    return q, Acon, b, [size]


def _problem1_barrier(plant: DesignPlant, E1k, E2k, P, ks, mu: float, F_old, L_old,
                      gamma_ref: float, structure: Problem1Structure | None = None):
    """Problem 1's blocks ``ks`` by the batched barrier method (:mod:`mrdesign.barrier`),
    started from the old gains: {k: (F_k, L_k, γ_k², whether it reached the tolerance)}.
    ``structure`` (:class:`Problem1Structure` of these ``ks``) saves building it. Raises
    BarrierError."""
    N = plant.N_d
    n2, nd = 2 * N, plant.n_d
    o = n2 + nd
    st = structure if structure is not None else Problem1Structure(plant, ks)
    S0 = _problem1_x0(plant, E1k, E2k, P, st.ks, mu)
    a = np.zeros_like(st.b)
    a[:, :, o:] = st.U @ np.swapaxes(P[(st.ks + 1) % plant.M], 1, 2)     # the P_j u_i
    b = st.b
    theta0 = st.gather(F_old, L_old)
    try:
        g2, theta, _, done = barrier.problem1_blocks(S0, a, b, slice(n2, o), theta0,
                                                     st.active, float(gamma_ref) ** 2)
    except barrier.BarrierError as exc:
        if "not strictly feasible" not in str(exc):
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
        T, _ = congruence(P)
        D = np.zeros_like(S0)
        D[:, :n2, :n2] = T[st.ks]
        D[:, n2:o, n2:o] = np.eye(nd)
        D[:, o:, o:] = T[(st.ks + 1) % plant.M]
        g2, theta, _, done = barrier.problem1_blocks(np.swapaxes(D, 1, 2) @ S0 @ D, a @ D,
                                                     b @ D, slice(n2, o), theta0, st.active,
                                                     float(gamma_ref) ** 2)
    F, L = st.scatter(theta, F_old.shape, L_old.shape)
    return {k: (F[k], L[k], float(g2[r]), bool(done[r])) for r, k in enumerate(st.ks.tolist())}


#: a Problem 1 block that fails is solved once more with these Clarabel settings added
_BLOCK_RETRY = {"static_regularization_constant": 1e-6, "max_iter": 500}

#: status order, best first: the status of a per-block Problem 1 is its worst block's
_STATUS_RANK = {OPTIMAL: 0, OPTIMAL_INACCURATE: 1}


def problem1(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, P: np.ndarray,
             gamma_ref: float, backend: str = "clarabel", per_block: bool = True,
             what: str = "Problem 1", settings: dict | None = None,
             F_old: np.ndarray | None = None, L_old: np.ndarray | None = None,
             executor=None, use_barrier: bool = False, cache: dict | None = None):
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
    (:data:`_BLOCK_RETRY`), keeps its old gains (``F_old``, ``L_old``, when
    given): a valid choice, since the old gains satisfy every block at the old γ. The status is
    the worst block's (``optimal_inaccurate`` when a block kept its old gains). With an
    ``executor`` (a process pool) the blocks are solved in its workers, in as many chunks as
    it has workers; the results are the same.

    A block k with no gain at all (no actuator updated, no sensor read at k) has nothing to
    choose: with P fixed it only bounds its own γ_k, and as a constraint with a single scalar
    variable it is nearly degenerate (Clarabel stops at its first step with a numerical
    error). In the per-block form it is left out; the proposal is verified by its exact norm.

    With ``use_barrier`` (and the old gains) all blocks are solved at once by the batched
    barrier method of :mod:`mrdesign.barrier`, started from the old gains; if it fails,
    SolverError (the caller's next attempt is Clarabel). ``cache`` (a dict kept by the caller
    for one plant, e.g. one Algorithm 1 run) keeps the blocks' :class:`Problem1Structure`.

    ``gamma_ref`` must be the one the analysis that produced P used, so that the old gains are
    feasible. Problem 1 only *proposes* gains (Algorithm 1 re-verifies them), so an inaccurate
    solve is returned with its status; any other failure raises SolverError.
    """
    mu = margin_for(gamma_ref)
    M, N_d, m, q = plant.M, plant.N_d, plant.m, plant.q
    F = np.zeros((M, m, N_d))
    L = np.zeros((M, N_d, q))
    if not per_block:
        be = make_backend(backend, settings)
        g = be.scalar_var()
        handles = [_problem1_block(be, plant, E1k, E2k, P, k, mu, g) for k in range(M)]
        be.minimize(g)
        info = _solve(be, what, allow_inaccurate=True)
        for k, (Fv, Lv) in enumerate(handles):
            _put(be, F, L, plant, k, Fv, Lv)
        return F, L, float(np.sqrt(max(_scalar(be, g), 0.0))), info
    worst, bound, t_solve, failed = OPTIMAL, 0.0, 0.0, []
    active = [k for k in range(M) if plant.T[k].any() or plant.S[k].any()]
    solved = None
    if use_barrier and F_old is not None and L_old is not None and active:
        t0 = time.perf_counter()
        try:
            st = None if cache is None else cache.get(("problem1", tuple(active)))
            if st is None:
                st = Problem1Structure(plant, active)
                if cache is not None:
                    cache[("problem1", tuple(active))] = st
            out = _problem1_barrier(plant, E1k, E2k, P, active, mu, F_old, L_old, gamma_ref,
                                    structure=st)
        except barrier.BarrierError as exc:
            raise SolverError(what, "numerical_error", f"barrier method: {exc}") from None
        for k, (Fk, Lk, _g2, _done) in out.items():
            F[k], L[k] = Fk, Lk
        bound = max(g2 for _, _, g2, _ in out.values())
        status = OPTIMAL if all(d for *_, d in out.values()) else OPTIMAL_INACCURATE
        return (F, L, float(np.sqrt(max(bound, 0.0))),
                SolveInfo(what, status, time.perf_counter() - t0, "barrier"))
    if executor is not None and len(active) > 1:
        n = min(executor._max_workers, len(active))
        chunks = [active[i::n] for i in range(n)]
        args = [(plant, E1k, E2k, P, c, mu, backend, settings, what) for c in chunks]
        try:
            solved = {k: out for part in executor.map(_problem1_chunk, args) for k, out in part}
        except (BrokenProcessPool, RuntimeError, OSError):
            solved = None           # a pool that cannot run: solve here instead
    if solved is None:
        solved = dict(_problem1_chunk((plant, E1k, E2k, P, active, mu, backend, settings,
                                       what)))
    for k in active:
        try:
            out = solved[k]
            if isinstance(out, SolverError):
                raise out
            Fk, Lk, g2, info = out
        except SolverError as exc:
            if F_old is None or L_old is None:
                raise SolverError(what, exc.status, f"block k = {k}") from None
            failed.append(k)
            F[k], L[k] = F_old[k], L_old[k]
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
    plant, E1k, E2k, P, ks, mu, backend, settings, what = args
    out = []
    for k in ks:
        try:
            out.append((k, _problem1_solve_block(plant, E1k, E2k, P, k, mu, backend, settings,
                                                 what)))
        except SolverError as exc:
            out.append((k, exc))
    return out


def _problem1_solve_block(plant, E1k, E2k, P, k, mu, backend, settings, what):
    """(F_k, L_k, γ_k², info) of block k alone; with Clarabel from the numpy assembly
    (:func:`_problem1_conic`, retried with :data:`_BLOCK_RETRY`), else via the backend."""
    N, m, q = plant.N_d, plant.m, plant.q
    Fk, Lk = np.zeros((m, N)), np.zeros((N, q))
    ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
    if backend == "clarabel":
        data = _problem1_conic(plant, E1k, E2k, P, k, mu)
        for extra in ({}, _BLOCK_RETRY):
            status, x, t = solve_psd_conic(*data, {**(settings or {}), **extra})
            if status in (OPTIMAL, OPTIMAL_INACCURATE):
                Fk[ta, :] = x[1:1 + len(ta) * N].reshape(len(ta), N)
                Lk[:, sa] = x[1 + len(ta) * N:].reshape(N, len(sa))
                return Fk, Lk, float(x[0]), SolveInfo(what, status, t)
        raise SolverError(what, status)
    for extra in ({}, _BLOCK_RETRY) if backend == "clarabel-expr" else ({},):
        be = make_backend(backend, {**(settings or {}), **extra})
        g = be.scalar_var()
        Fv, Lv = _problem1_block(be, plant, E1k, E2k, P, k, mu, g)
        be.minimize(g)
        try:
            info = _solve(be, f"{what}, block k = {k}", allow_inaccurate=True)
            break
        except SolverError as exc:
            error = exc
    else:
        raise error
    if Fv is not None:
        Fk[ta, :] = be.value(Fv)
    if Lv is not None:
        Lk[:, sa] = be.value(Lv)
    return Fk, Lk, _scalar(be, g), info


def _put(be, F, L, plant, k, Fv, Lv) -> None:
    """Solved F̂_k / L̂_k into F[k], L[k]; inactive rows/columns stay exactly 0.0."""
    if Fv is not None:
        F[k][np.flatnonzero(plant.T[k]), :] = be.value(Fv)
    if Lv is not None:
        L[k][:, np.flatnonzero(plant.S[k])] = be.value(Lv)


# --------------------------------------------------------------------------------------------
# Initial gains (§6)


def initial_observer(plant: DesignPlant, backend: str = "clarabel",
                     margin: float = INIT_MARGIN):
    """Theorem 5.2: L_k = -P_{k+1}^{-1} Y_k S_k. Returns L (M, N_d, q), √γ_L, solver info."""
    M, N_d, q, m2, q2 = plant.M, plant.N_d, plant.q, plant.m2, plant.q2

    def build(be):
        P = [be.sym_var(N_d) for _ in range(M)]
        Yv = _structured(be, plant.S, N_d, rows=False)  # Y_k has the structure of L_k
        gL = be.scalar_var()
        for k in range(M):
            j = (k + 1) % M
            A, B2, C, D = plant.Ak[k], plant.B2k[k], plant.Ck[k], plant.Dk[k]
            Y = _gain_expr(Yv[k], plant.S[k], False, (N_d, q))
            PA = P[j] @ A + Y @ C
            PB2 = P[j] @ B2
            YD = Y @ D
            blk = be.bmat([
                [P[j], PA, PB2, YD],
                [PA.T, P[k] - np.eye(N_d), None, None],
                [PB2.T, None, gL * np.eye(m2), None],
                [YD.T, None, None, gL * np.eye(q2)],
            ])
            be.psd(blk, margin)
        be.minimize(gL)
        return P, Yv, gL

    be, (P, Yv, gL), info = _solve_explained(
        build, backend, "initial observer LMI (Theorem 5.2)",
        "no periodic observer exists: an unstable mode may be invisible to the scheduled "
        "sensors")
    L = np.zeros((M, N_d, q))
    for k in range(M):
        if Yv[k] is None:
            continue
        j = (k + 1) % M
        idx = np.flatnonzero(plant.S[k])
        L[k][:, idx] = -np.linalg.solve(_sym(be.value(P[j])), be.value(Yv[k]))
    return L, float(np.sqrt(max(_scalar(be, gL), 0.0))), info


def initial_feedback(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray,
                     backend: str = "clarabel", margin: float = INIT_MARGIN):
    """Theorem 5.3: F_k = T_k Y_k X_k^{-1}. Returns F (M, m, N_d), √γ_F, solver info."""
    M, N_d, m, m2 = plant.M, plant.N_d, plant.m, plant.m2

    def build(be):
        X = [be.sym_var(N_d) for _ in range(M)]
        Yv = _structured(be, plant.T, N_d, rows=True)  # Y_k has the structure of F_k
        gF = be.scalar_var()
        for k in range(M):
            j = (k + 1) % M
            A, B, B2 = plant.Ak[k], plant.Bk[k], plant.B2k[k]
            E11 = E1k[k][:, :N_d]
            E21 = E2k[k][:, :m2]
            p = E11.shape[0]
            Y = _gain_expr(Yv[k], plant.T[k], True, (m, N_d))
            AXBY = A @ X[k] - B @ Y
            XE = X[k] @ E11.T
            blk = be.bmat([
                [X[k], AXBY.T, XE],
                [AXBY, X[j] - B2 @ B2.T, -B2 @ E21.T],
                [XE.T, -E21 @ B2.T, gF * np.eye(p) - E21 @ E21.T],
            ])
            be.psd(blk, margin)
        be.minimize(gF)
        return X, Yv, gF

    be, (X, Yv, gF), info = _solve_explained(
        build, backend, "initial feedback LMI (Theorem 5.3)",
        "no periodic state feedback exists: an unstable mode may be unreachable by the "
        "scheduled actuators")
    F = np.zeros((M, m, N_d))
    for k in range(M):
        if Yv[k] is None:
            continue
        idx = np.flatnonzero(plant.T[k])
        # F̂_k = Ŷ_k X_k^{-1}  ⇔  X_k F̂_k' = Ŷ_k'  (X_k symmetric)
        F[k][idx, :] = np.linalg.solve(_sym(be.value(X[k])), be.value(Yv[k]).T).T
    return F, float(np.sqrt(max(_scalar(be, gF), 0.0))), info


# --------------------------------------------------------------------------------------------
# The cyclic (dense) forms: the paper's Theorem 5.1 (iii) and Problem 1 with a full P̃


def cyclic_analysis_lmi(AG: np.ndarray, BG: np.ndarray, CG: np.ndarray, DG: np.ndarray,
                        gamma_ref: float, backend: str = "clarabel",
                        what: str = "cyclic analysis LMI (Theorem 5.1 (iii))",
                        allow_inaccurate: bool = False, settings: dict | None = None):
    """min γ² s.t. [[Ã'P̃Ã - P̃ + C̃'C̃, Ã'P̃B̃ + C̃'D̃], [·, B̃'P̃B̃ + D̃'D̃ - γ²I]] ≺ 0, P̃ ≻ 0,
    with one full P̃ of the size of Ã (the paper's formulation; slow beyond small M).
    Returns (γ, P̃, info)."""
    mu = margin_for(gamma_ref)
    n = AG.shape[0]

    def build(be):
        P = be.sym_var(n)
        g = be.scalar_var()
        be.psd(-_block_unreduced(be, P, P, AG, BG, CG, DG, g), mu)
        be.psd(P, mu)
        be.minimize(g)
        return P, g

    be, (P, g), info = _solve_with_remedies(
        build, backend, {**ANALYSIS_SETTINGS.get(backend, {}), **(settings or {})}, what,
        allow_inaccurate)
    return float(np.sqrt(max(_scalar(be, g), 0.0))), _sym(be.value(P)), info


def cyclic_problem1(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, P: np.ndarray,
                    gamma_ref: float, backend: str = "clarabel", what: str = "cyclic Problem 1",
                    settings: dict | None = None):
    """The paper's Problem 1 (eq. 51) in cyclic form: for the fixed full P̃ of
    :func:`cyclic_analysis_lmi` (on the paper's [x̃; ẽ] state), minimise γ² over the structured
    F_k, L_k. Returns (F, L, γ bound, info)."""
    from .cyclic import cyclic_closed_loop

    mu = margin_for(gamma_ref)
    M, N_d, m, q = plant.M, plant.N_d, plant.m, plant.q
    m2, q2 = plant.m2, plant.q2
    be = make_backend(backend, settings)
    Fv = _structured(be, plant.T, N_d, rows=True)
    Lv = _structured(be, plant.S, N_d, rows=False)
    g = be.scalar_var()
    Fk = [_gain_expr(Fv[k], plant.T[k], True, (m, N_d)) for k in range(M)]
    Lk = [_gain_expr(Lv[k], plant.S[k], False, (N_d, q)) for k in range(M)]
    # the constant part (gains zero) and the gain-dependent blocks, all in the paper's layout
    AG0, BG, CG, DG = cyclic_closed_loop(plant, np.zeros((M, m, N_d)), np.zeros((M, N_d, q)),
                                         E1k, E2k)
    nx = M * N_d

    def grid(rows, cols):
        return [[None] * cols for _ in range(rows)]

    # B̃F̃ and L̃C̃, L̃D̃ have B_k F_k, L_k C_k, L_k D_k in block (k+1, k)
    BF, LC, LD = grid(M, M), grid(M, M), grid(M, M)
    for k in range(M):
        j = (k + 1) % M
        BF[j][k] = plant.Bk[k] @ Fk[k]
        LC[j][k] = Lk[k] @ plant.Ck[k]
        LD[j][k] = Lk[k] @ plant.Dk[k]
    for blocks, rows, cols in ((BF, N_d, N_d), (LC, N_d, N_d), (LD, N_d, q2)):
        for k in range(M):  # bmat needs a size in every row and column
            if blocks[k][k] is None:
                blocks[k][k] = np.zeros((rows, cols))
    BFt, LCt, LDt = be.bmat(BF), be.bmat(LC), be.bmat(LD)
    Zx = np.zeros((nx, nx))
    AG = be.bmat([[-BFt, BFt], [Zx, -LCt]]) + AG0
    BGv = be.bmat([[np.zeros((nx, M * m2)), np.zeros((nx, M * q2))],
                   [np.zeros((nx, M * m2)), -LDt]]) + BG
    nd = BG.shape[1]
    be.psd(-_block_A(be, P, P, P @ AG, P @ BGv, CG, DG, g, nd), mu)
    be.minimize(g)
    info = _solve(be, what, allow_inaccurate=True)
    F = _scatter(be, Fv, plant.T, True, (M, m, N_d))
    L = _scatter(be, Lv, plant.S, False, (M, N_d, q))
    return F, L, float(np.sqrt(max(_scalar(be, g), 0.0))), info
