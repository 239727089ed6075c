"""A log-barrier interior-point method for Problem 1's blocks, using their structure.

With P fixed, Problem 1 (docs/method.md §7) is M independent small SDPs, one per k: minimise γ_k² over
the free entries θ of F_k, L_k subject to the block's LMI (A). Each starts from a known
strictly feasible point: the old gains, with γ_k² a little above the least their LMI allows.
So the classical feasible-start barrier method (Boyd & Vandenberghe, Convex Optimization,
§11.3) fits them:

    minimise  t·γ_k² - log det S_k(θ, γ_k²)      for t = t_0, 50 t_0, 2500 t_0, ...

by Newton steps, each ended by an exact line search (the eigenvalues of the slack's change give
the barrier in closed form along the whole step). On the central path the duality gap is m/t
(m the cone size); a block is done when that is at most ``settings.barrier.tol`` times
max(1, γ_k²). The end point is strictly feasible, margin μ included.

What makes it fast: every gain entry enters block k as the rank-two term A_i = -(a_i b_i' +
b_i a_i') (the off-diagonal product P_{k+1} u z' of :meth:`mrdesign.lmi.problem1.Problem1.parts`
and its transpose), so the Newton system
H_ij = tr(S⁻¹A_i S⁻¹A_j) is a few Gram matrices of S⁻¹a_i and S⁻¹b_i (O(n s²) per block instead
of a general conic solver's dense s(s+1)/2-square scaling block), and all M blocks are one
batched numpy computation per Newton step, with one factorisation of H for every t tried at
that point (the step is affine in t), L⁻¹ by LAPACK's triangular inverse and the slack updated
along the steps rather than rebuilt. (A barrier method does not suit the analysis LMI: from a
warm start it takes 40-180 Newton steps where an interior-point method takes about 14
iterations; the analysis uses mrdesign.methods.structured instead.)

Any trouble (no strictly feasible start: status ``infeasible_start``; a singular Newton system
or a failed line search: ``numerical_error``) raises :class:`mrdesign.errors.SolverError`;
the caller then solves the blocks with Clarabel.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.linalg.blas import flapack
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import ckernel
from mrdesign.solvers.solution import (INFEASIBLE_START, NUMERICAL_ERROR, OPTIMAL,
    OPTIMAL_INACCURATE, WITH_POINT, Solution)

#: what its errors say they are about
WHAT = "barrier method"


def _trouble(detail: str) -> SolverError:
    return SolverError(WHAT, NUMERICAL_ERROR, detail)


# --------------------------------------------------------------------------------------------
# the driver: a batch of independent problems


def _chol(S: np.ndarray) -> np.ndarray | None:
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return None


def _tri_inv(L: np.ndarray) -> np.ndarray:
    """L⁻¹ of stacked lower-triangular L by LAPACK's dtrtri, one call per matrix: for these
    16x16 factors a third of the time of np.linalg.inv's batched LU (its strict upper
    triangle stays the zeros of L)."""
    if L.ndim > 3:                  # several factors per problem (_Stacked)
        return _tri_inv(L.reshape(-1, *L.shape[-2:])).reshape(L.shape)
    try:
        trtri = flapack().dtrtri
    except Exception:               # noqa: BLE001 - another scipy: the batched LU
        return np.linalg.inv(L)
    out = np.empty_like(L)
    for i in range(L.shape[0]):
        out[i], info = trtri(L[i], lower=1)
        if info != 0:
            raise np.linalg.LinAlgError("singular Cholesky factor")
    return out


def _pd(S: np.ndarray):
    """(which of the stacked matrices S are positive definite, their Cholesky factors when
    all are, else None)."""
    try:
        return np.ones(S.shape[0], dtype=bool), np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return np.array([_chol(Si) is not None for Si in S]), None


def _line_eigs(Li: np.ndarray, dS: np.ndarray) -> np.ndarray:
    """Eigenvalues of L⁻¹ dS L⁻ᵀ (batched; Li = L⁻¹, S = LL'): S + α dS ≻ 0 ⇔ 1 + α λ > 0
    for all of them; one row per problem (all its slacks' eigenvalues)."""
    lam = np.linalg.eigvalsh(Li @ dS @ np.swapaxes(Li, -1, -2))
    return lam.reshape(lam.shape[0], -1)


def _along(alpha: np.ndarray, X: np.ndarray) -> np.ndarray:
    """α_b X_b for each problem b (X with one or several slacks per problem)."""
    return alpha.reshape((-1,) + (1,) * (X.ndim - 1)) * X


def _step_length(lam: np.ndarray, slope: np.ndarray, alpha0: np.ndarray,
                 settings: Settings = DEFAULTS) -> np.ndarray:
    """Exact line search of f(α) = α·slope - Σ_j log(1 + α λ_j) for each problem (row of
    λ: the eigenvalues of its slack's change), by 1-D Newton from the damped step α0,
    safeguarded by bisection on a bracket of the minimiser."""
    lo = lam.min(axis=1)
    amax = np.where(lo < 0, -1.0 / np.minimum(lo, -1e-300), np.inf)
    lo_b = np.zeros(len(slope))               # f' < 0 at lo_b; f' >= 0 at hi_b
    hi_b = np.minimum(amax, settings.barrier.step_cap)
    alpha = np.minimum(alpha0, 0.5 * hi_b)
    q = np.empty_like(lam)
    for _ in range(settings.barrier.line_steps):
        np.multiply(alpha[:, None], lam, out=q)       # q = λ / (1 + αλ), in place
        q += 1.0
        np.divide(lam, q, out=q)
        d1 = slope - q.sum(axis=1)
        q *= q
        d2 = q.sum(axis=1)
        neg = d1 < 0                  # d1 is never NaN: the caller raises on invalid values
        np.copyto(lo_b, alpha, where=neg)
        np.copyto(hi_b, alpha, where=~neg)
        new = alpha - d1 / np.maximum(d2, 1e-300)
        alpha = np.where((new > lo_b) & (new < hi_b), new, 0.5 * (lo_b + hi_b))
    return np.where(alpha >= amax, 0.5 * (lo_b + amax), alpha)


def _run(prob, x: np.ndarray, settings: Settings = DEFAULTS):
    """Barrier method on the batch of problems ``prob`` (interface: :class:`_Problem1`) from
    the strictly feasible x (nb, nv); returns (x, Newton steps, which problems reached the
    tolerance). Numerical trouble of any kind (overflow, a failed eigensolver) is a
    SolverError (``numerical_error``).

    The compiled kernel (:mod:`mrdesign.solvers.ckernel`), when built, runs the same algorithm block
    by block; when it reports trouble on any block, the batch is run here in numpy."""
    sol = ckernel.newton_blocks(prob.S0, prob.a, prob.b, prob.gsl, ~prob.fixed, x, settings)
    if sol.status in WITH_POINT:
        return sol.x, sol.iterations, sol.info["finished"]
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        try:
            return _newton(prob, x, settings)
        except (np.linalg.LinAlgError, FloatingPointError) as exc:
            raise _trouble(f"numerical trouble: {exc}") from None


def _newton(prob, x: np.ndarray, settings: Settings = DEFAULTS):
    tol, max_steps = settings.barrier.tol, settings.barrier.max_steps
    nb = x.shape[0]
    t = None
    done = np.zeros(nb, dtype=bool)
    S = prob.slack(x)                # kept updated along the steps: S(x + α dx) = S + α dS
    L = _chol(S)
    if L is None:
        raise SolverError(WHAT, INFEASIBLE_START, "the start is not strictly feasible")
    # the problems still running: the batch shrinks as they finish (most finish well before
    # the last, and every step's factorisations and eigenvalues cost per problem)
    out, act = x.copy(), np.arange(nb)
    for step in range(1, max_steps + 1):
        if done.any():
            out[act] = x
            keep = ~done
            act, x, S, L, t = act[keep], x[keep], S[keep], L[keep], t[keep]
            prob = prob.subset(keep)
            done = done[keep]
        c, m = prob.c, prob.m          # objective rows (e_0: γ²); barrier parameter per problem
        Li = _tri_inv(L)
        g, H = prob.grad_hess(Li)
        # the Newton step is affine in t, dx = -(t H⁻¹c + H⁻¹g): one solve for every t tried
        Hc, Hg = prob.solve2(H, c, g)
        if t is None:
            # the t at which x is best centred: min over t of ||t c + g|| in H⁻¹
            t = np.maximum(-np.einsum("bi,bi->b", g, Hc) / Hc[:, 0],
                           settings.barrier.t_floor * m / np.maximum(np.abs(x[:, 0]), 1e-300))
        # the squared Newton decrement (tc + g)'H⁻¹(tc + g), expanded in t (c = e_0)
        cHc, cHg, gHg = Hc[:, 0], Hg[:, 0], np.einsum("bi,bi->b", g, Hg)
        while True:
            lam2 = np.maximum((t * t) * cHc + 2.0 * t * cHg + gHg, 0.0)
            centred = (lam2 / 2 <= settings.barrier.centred) & ~done
            if not centred.any():
                break
            # centred problems are done when their gap is small enough, else t grows
            obj = x[:, 0]
            finished = centred & (m / t <= tol * np.maximum(1.0, np.abs(obj)))
            done |= finished
            if done.all():
                out[act] = x
                return out, step, np.ones(nb, dtype=bool)
            t = np.where(centred & ~finished, t * settings.barrier.t_growth, t)
        dx = -(t[:, None] * Hc + Hg)
        dx[done] = 0.0
        lam2 = np.where(done, 0.0, lam2)
        dS = prob.dslack(dx)
        lam = _line_eigs(Li, dS)
        slope = t * dx[:, 0]
        alpha = _step_length(lam, slope, 1.0 / (1.0 + np.sqrt(lam2)), settings)
        if not np.all(np.isfinite(alpha)):
            raise _trouble("line search failed")
        # the step keeps every slack positive definite in exact arithmetic; near the boundary
        # rounding can break that, so halve the step of any block whose slack is not
        x_new = x + alpha[:, None] * dx
        for _ in range(settings.barrier.halvings):
            S_new = S + _along(alpha, dS)
            ok, L = _pd(S_new)
            if L is not None:
                break
            bad = ~ok
            alpha = np.where(bad, 0.5 * alpha, alpha)
            x_new = x + alpha[:, None] * dx
        else:
            raise _trouble("iterate left the interior")
        x, S = x_new, S_new
    # out of steps: every iterate is strictly feasible, so the blocks not done are returned
    # as they are (their γ_k² a little above the optimum; the caller reports it)
    out[act] = x
    finished = np.ones(nb, dtype=bool)
    finished[act] = done
    return out, max_steps, finished


# --------------------------------------------------------------------------------------------
# Problem 1: a batch of blocks, each min γ² s.t. S0 + γ² Jγ - Σ θ_i (a_i b_i' + b_i a_i') ≻ 0


def _grad_hess(U, a, b, gs: slice):
    """Gradient and Hessian of -log det S in (γ², θ) from U = S⁻¹, for the slack
    S0 + γ² Jγ - Σ θ_i (a_i b_i' + b_i a_i') (Jγ the identity on rows ``gs``)."""
    nb, n, s = a.shape
    Ua = a @ U                           # rows: (U a_i)'
    Ub = b @ U
    aUa = Ua @ np.swapaxes(a, 1, 2)
    bUb = Ub @ np.swapaxes(b, 1, 2)
    aUb = Ua @ np.swapaxes(b, 1, 2)       # [i, j] = a_i' U b_j
    H = np.empty((nb, n + 1, n + 1))
    H[:, 1:, 1:] = 2.0 * (aUa * bUb + aUb * np.swapaxes(aUb, 1, 2))
    Ugg = U[:, gs, gs]
    H[:, 0, 0] = np.einsum("bij,bij->b", Ugg, Ugg)
    hg = -2.0 * np.einsum("bip,bip->bi", Ub[:, :, gs], Ua[:, :, gs])
    H[:, 0, 1:] = hg
    H[:, 1:, 0] = hg
    g = np.empty((nb, n + 1))
    g[:, 0] = -np.einsum("bii->b", Ugg)
    g[:, 1:] = 2.0 * np.einsum("bii->bi", aUb)
    return g, H


class _Problem1:
    def __init__(self, S0, a, b, gsl: slice, active: np.ndarray):
        self.S0, self.a, self.b, self.gsl = S0, a, b, gsl
        nb, n, s = a.shape
        self.c = np.zeros((nb, n + 1))
        self.c[:, 0] = 1.0
        self.m = np.full(nb, float(s))
        self.fixed = ~active              # padded or ineffective variables: no step
        self.Jg = np.zeros((s, s))
        self.Jg[gsl, gsl] = np.eye(gsl.stop - gsl.start)
        # fixed variables get a unit row and column in H and no gradient: as masks, computed
        # once (H * keep + unit, g * gkeep)
        free = np.concatenate([np.ones((nb, 1), dtype=bool), active], axis=1)
        self.gkeep = free.astype(float)
        self.hkeep = (free[:, :, None] & free[:, None, :]).astype(float)
        self.hunit = np.zeros((nb, n + 1, n + 1))
        idx = np.arange(1, n + 1)
        self.hunit[:, idx, idx] = self.fixed
        self.ridge = 1e-13 * np.eye(n + 1)

    def subset(self, keep: np.ndarray) -> "_Problem1":
        """The same for the problems ``keep`` only."""
        sub = object.__new__(_Problem1)
        sub.S0, sub.a, sub.b, sub.gsl = self.S0[keep], self.a[keep], self.b[keep], self.gsl
        sub.c, sub.m, sub.fixed, sub.Jg = self.c[keep], self.m[keep], self.fixed[keep], self.Jg
        sub.gkeep, sub.hkeep, sub.hunit = self.gkeep[keep], self.hkeep[keep], self.hunit[keep]
        sub.ridge = self.ridge
        return sub

    def _lin(self, x):
        ta = x[:, 1:, None] * self.a
        T = np.swapaxes(ta, 1, 2) @ self.b
        return x[:, :1, None] * self.Jg - (T + np.swapaxes(T, 1, 2))

    def slack(self, x):
        return self.S0 + self._lin(x)

    def dslack(self, dx):
        return self._lin(dx)

    def grad_hess(self, Li):
        """Gradient and Hessian of -log det S from Li = L⁻¹ (S = LL')."""
        g, H = _grad_hess(np.swapaxes(Li, 1, 2) @ Li, self.a, self.b, self.gsl)
        return self._masked(g, H)

    def _masked(self, g, H):
        """Fixed variables: unit diagonal, no coupling, no gradient."""
        H *= self.hkeep
        H += self.hunit
        g *= self.gkeep
        return g, H

    def solve2(self, H, c, g):
        """(H⁻¹c, H⁻¹g), batched, one factorisation; Jacobi-scaled (the variables'
        curvatures differ by many orders of magnitude)."""
        dg = np.einsum("bii->bi", H)
        d = 1.0 / np.sqrt(np.maximum(dg, 1e-30 * dg.max(axis=1, keepdims=True) + 1e-300))
        Hs = H * d[:, :, None] * d[:, None, :] + self.ridge
        r = np.stack([d * c, d * g], axis=2)
        try:
            y = np.linalg.solve(Hs, r)
        except np.linalg.LinAlgError:
            # exactly singular (variables with dependent effects): least squares
            y = np.linalg.pinv(Hs, hermitian=True) @ r
        y *= d[:, :, None]
        return y[:, :, 0], y[:, :, 1]


def problem1_blocks(S0: np.ndarray, a: np.ndarray, b: np.ndarray, gsl: slice,
                    theta0: np.ndarray, active: np.ndarray, gamma2_scale: float,
                    settings: Settings = DEFAULTS):
    """Problem 1's blocks, batched: for each block, min γ² s.t. S0 + γ²Jγ - Σ θ_i(a_i b_i' +
    b_i a_i') ≻ 0 (Jγ the identity on rows ``gsl``), starting from the gains θ0, which must
    keep the part of the slack outside rows ``gsl`` positive definite. ``active`` marks real
    variables (False: padding). Returns γ² (nb,), θ (nb, n), the Newton steps and which blocks
    reached the tolerance within ``settings.barrier.max_steps`` (the others are feasible, not
    optimal) as a :class:`Solution`: x = [γ², θ] per block, ``info["finished"]`` which blocks
    reached the tolerance (status ``optimal`` when all did)."""
    nb, n, s = a.shape
    eff = active & (np.abs(a).max(axis=2) > 0) & (np.abs(b).max(axis=2) > 0)
    prob = _Problem1(S0, a, b, gsl, eff)
    x = np.zeros((nb, n + 1))
    x[:, 1:] = np.where(active, theta0, 0.0)
    S = prob.slack(x)                         # at γ² = 0
    keep = np.ones(s, dtype=bool)
    keep[gsl] = False
    R = S[:, keep][:, :, keep]
    LR = _chol(R)
    if LR is None:
        raise SolverError(WHAT, INFEASIBLE_START, "the old gains are not strictly feasible")
    X = np.linalg.solve(LR, S[:, keep][:, :, gsl])
    Sch = np.swapaxes(X, 1, 2) @ X - S[:, gsl, gsl]
    g2min = np.linalg.eigvalsh(Sch)[:, -1]
    x[:, 0] = g2min + 0.1 * np.maximum(np.abs(g2min), gamma2_scale) + 1e-12
    t0 = time.perf_counter()
    x, steps, done = _run(prob, x, settings)
    return Solution(OPTIMAL if done.all() else OPTIMAL_INACCURATE, x, iterations=steps,
                    time=time.perf_counter() - t0, info={"finished": done})


# --------------------------------------------------------------------------------------------
# several LMIs sharing the variables: a batch of problems, each min γ² s.t. R slacks
# S0_r + γ² Jγ - Σ θ_i (a_ri b_ri' + b_ri a_ri') ≻ 0, r = 1 .. R


class _Stacked(_Problem1):
    """The R slacks of each problem kept apart, (nb, R, s, s): its barrier is the sum of
    theirs, so the gradient and Hessian are the sums of each slack's rank-two forms, and the
    factorisations and line-search eigenvalues are per slack. ``with_gamma`` (R,) marks the
    slacks γ² enters (on rows ``gsl``); the others depend on θ alone."""

    def __init__(self, S0, a, b, gsl: slice, active: np.ndarray, with_gamma: np.ndarray):
        nb, R, n, s = a.shape
        super().__init__(S0[:, 0], a[:, 0], b[:, 0], gsl, active)
        self.S0, self.ra, self.rb, self.R = S0, a, b, R
        self.with_gamma = with_gamma
        self.m = np.full(nb, float(R * s))
        self.Jg = with_gamma[:, None, None] * self.Jg          # (R, s, s)

    def subset(self, keep: np.ndarray) -> "_Stacked":
        sub = super().subset(keep)
        sub.__class__ = _Stacked
        sub.ra, sub.rb, sub.R, sub.with_gamma = self.ra[keep], self.rb[keep], self.R, \
            self.with_gamma
        return sub

    def _lin(self, x):
        T = np.swapaxes(x[:, None, 1:, None] * self.ra, 2, 3) @ self.rb
        return x[:, :1, None, None] * self.Jg - (T + np.swapaxes(T, 2, 3))

    def grad_hess(self, Li):
        U = np.swapaxes(Li, 2, 3) @ Li
        g = H = 0.0
        for r in range(self.R):
            gr, Hr = _grad_hess(U[:, r], self.ra[:, r], self.rb[:, r], self.gsl)
            if not self.with_gamma[r]:
                gr[:, 0] = 0.0
                Hr[:, 0, :] = 0.0
                Hr[:, :, 0] = 0.0
            g, H = g + gr, H + Hr
        return self._masked(g, H)


class Split(NamedTuple):
    """Independent problems run in ``parts`` batches side by side by ``pool`` (an executor)."""

    pool: Any
    parts: int


def stacked_blocks(S0: np.ndarray, a: np.ndarray, b: np.ndarray, gsl: slice,
                   theta0: np.ndarray, active: np.ndarray, gamma2_scale: float,
                   settings: Settings = DEFAULTS, with_gamma: np.ndarray | None = None,
                   split: Split | None = None):
    """:func:`problem1_blocks` for problems of R LMIs each that share γ² and θ: S0 (nb, R, s,
    s), a and b (nb, R, n, s); γ² enters the slacks ``with_gamma`` (R,) (default: all) on
    rows ``gsl``. The start θ0 must keep each slack with γ² positive definite outside rows
    ``gsl``, and each without γ² positive definite. Run in numpy (the compiled kernel takes
    one LMI per problem). The same :class:`Solution`.

    With a :class:`Split`, the problems are split into its ``parts`` batches run side by
    side in its pool (numpy's LAPACK calls release the GIL); each problem's steps are its own, so the
    result is the same as in one batch."""
    nb, R, n, s = a.shape
    with_gamma = np.ones(R, dtype=bool) if with_gamma is None else np.asarray(with_gamma, bool)
    eff = active & ((np.abs(a).max(axis=(1, 3)) > 0) & (np.abs(b).max(axis=(1, 3)) > 0))
    prob = _Stacked(S0, a, b, gsl, eff, with_gamma)
    x = np.zeros((nb, n + 1))
    x[:, 1:] = np.where(active, theta0, 0.0)
    keep = np.ones(s, dtype=bool)
    keep[gsl] = False
    g2min = np.full(nb, -np.inf)
    for r in range(R):
        one = _Problem1(S0[:, r], a[:, r], b[:, r], gsl, eff)
        S = one.slack(x)                      # at γ² = 0
        if not with_gamma[r]:
            if _chol(S) is None:
                raise SolverError(WHAT, INFEASIBLE_START, "the old gains are not strictly "
                                                          "feasible")
            continue
        LR = _chol(S[:, keep][:, :, keep])
        if LR is None:
            raise SolverError(WHAT, INFEASIBLE_START, "the old gains are not strictly feasible")
        X = np.linalg.solve(LR, S[:, keep][:, :, gsl])
        g2min = np.maximum(g2min, np.linalg.eigvalsh(np.swapaxes(X, 1, 2) @ X
                                                     - S[:, gsl, gsl])[:, -1])
    x[:, 0] = g2min + 0.1 * np.maximum(np.abs(g2min), gamma2_scale) + 1e-12
    t0 = time.perf_counter()
    parts = max(1, min(split.parts, nb)) if split is not None else 1
    if parts == 1:
        x, steps, done = _stacked_newton(prob, x, settings)
    else:
        chunks = np.array_split(np.arange(nb), parts)
        runs = list(split.pool.map(lambda idx: _stacked_newton(prob.subset(_mask(idx, nb)), x[idx],
                                                         settings), chunks))
        x = np.concatenate([r[0] for r in runs])
        steps = max(r[1] for r in runs)
        done = np.concatenate([r[2] for r in runs])
    return Solution(OPTIMAL if done.all() else OPTIMAL_INACCURATE, x, iterations=steps,
                    time=time.perf_counter() - t0, info={"finished": done})


def _mask(idx: np.ndarray, nb: int) -> np.ndarray:
    keep = np.zeros(nb, dtype=bool)
    keep[idx] = True
    return keep


def _stacked_newton(prob, x: np.ndarray, settings: Settings):
    """:func:`_newton` with numerical trouble as a SolverError (in this thread's errstate)."""
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        try:
            return _newton(prob, x, settings)
        except (np.linalg.LinAlgError, FloatingPointError) as exc:
            raise _trouble(f"numerical trouble: {exc}") from None
