"""The analysis LMI of a large stable loop by a homogeneous self-dual interior-point method with
a structured Newton system.

The reduced analysis LMI (:class:`mrdesign.lmi.analysis.AnalysisLMI`, docs/method.md §5, no
P_k ≽ μI cones) is, with y = (P_0, ..., P_{M-1}, γ²) and W_k = [Acl_k Bcl_k],

    minimise γ²  s.t.  Z_k(y) = -E_k'E_k - μI - W_k'P_{k+1}W_k + [P_k 0; 0 0] + γ²Jγ ≽ 0

(Jγ the identity on the disturbance rows). Clarabel solves it through a KKT system with a
dense s(s+1)/2-square block per cone (s = N + n_d), whose factorisation is most of
`bench/specs/m60-n6.yaml`'s time. Here the same kind of method (:mod:`mrdesign.solvers.hsd`: the
homogeneous self-dual embedding with Nesterov-Todd scaling and Mehrotra's correction, CVXOPT's
``conelp`` algorithm) runs on the same problem with its KKT systems solved by the Schur
complement in P-space:

* the Schur complement H_ij = Σ_k tr(A_i U_k A_j U_k) (U_k = (r_k r_k')⁻¹ from the scaling
  W_k z = r_k' z r_k) in closed form: P_{k+1} enters block k as -W_k'P_{k+1}W_k and P_k as
  [P_k 0; 0 0], so its blocks are "symmetric Kronecker" forms of the N×N matrices W_k U_k W_k',
  (U_k)₁₁ and W_k (U_k)₁ (batched over k, no s(s+1)/2-square block anywhere);
* H is block tridiagonal and cyclic (P_k couples to P_{k±1}) plus the dense γ² row, and is
  factored by a block-cyclic Cholesky: O(M N⁶) work against Clarabel's O(M s⁶); each solve
  is refined once against H applied exactly.

The embedding is what keeps P bounded: these optima have an unbounded face (directions of the
loop almost unreachable from the noise), along which an infeasible-start method's P drifts;
the P found here is of Clarabel's size (`m60-n6`: ‖P‖ 1.29e4 against 1.21e4).

Only worth it for large blocks: in numpy from ``Settings.structured.min_states`` loop states, where
its per-iteration overhead in Python stops mattering; compiled from ``structured.c_min_states`` (the
paper's size), with centring steps before it returns (:func:`min_states`). Any failure raises
:class:`mrdesign.errors.SolverError` (``what``: "structured method") and the caller solves
the problem with Clarabel. For blocks Z_k of up to ``ckernel.MAX_BLOCK`` rows the same method
runs compiled (_native/_hsd.c) when the C extension is built
(:func:`mrdesign.solvers.hsd.solve_cyclic` chooses): the same steps, with its own dense
algebra for small blocks and scipy's BLAS for the Schur complement's large ones.
"""

from __future__ import annotations

import time

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.linalg.blas import scipy_linalg
from mrdesign.lmi.analysis import AnalysisLMI, tr_sym
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import ckernel, hsd
from mrdesign.solvers.solution import NUMERICAL_ERROR


def min_states(settings: Settings = DEFAULTS) -> int:
    """The least N for which the structured method is tried: ``settings.structured.c_min_states``
    with the compiled kernel (or ``structured.min_states`` if that is lower), else
    ``structured.min_states``."""
    if ckernel.available():
        return min(settings.structured.c_min_states, settings.structured.min_states)
    return settings.structured.min_states


#: what its errors say they are about: any failure is a SolverError about it, and the caller
#: solves the problem with Clarabel
WHAT = "structured method"


def _failed(detail: str) -> SolverError:
    return SolverError(WHAT, NUMERICAL_ERROR, detail)


def _kron_sym(X: np.ndarray, pairs) -> np.ndarray:
    """K[p, q] = tr(E_p X E_q X'), batched over X's leading axis (X need not be symmetric):
    with p = (a, b), q = (c, d), 2 w_p w_q (X_bc X_ad + X_bd X_ac)."""
    a, b, w = pairs
    Xa, Xb = np.take(X, a, axis=1), np.take(X, b, axis=1)
    K = np.take(Xb, a, axis=2)
    K *= np.take(Xa, b, axis=2)
    T = np.take(Xb, b, axis=2)
    T *= np.take(Xa, a, axis=2)
    K += T
    K *= 2.0 * w[:, None] * w[None, :]
    return K


def schur(lmi: AnalysisLMI, U, ridge: float):
    """r -> H⁻¹r for H_ij = Σ_k tr(A_i U_k A_j U_k) of the LMI's operator, U_k symmetric
    positive definite (the Newton system of the structured method)."""
    N, pairs = lmi.N, lmi.pairs
    WU = lmi.W @ U
    R = WU @ lmi.Wt                              # W U W'
    X = WU[:, :, :N]                              # W U J1'
    Zg = WU[:, :, N:]                             # W U Jγ'
    Ug1 = U[:, :N, N:]
    Ugg = U[:, N:, N:]
    D = _kron_sym(R, pairs)[lmi.prv] + _kron_sym(U[:, :N, :N], pairs)
    OT = _kron_sym(np.swapaxes(X, 1, 2), pairs)   # -(rows P_{k+1}, columns P_k)'
    OT *= -1.0
    hg = (-tr_sym(Zg @ np.swapaxes(Zg, 1, 2), pairs)[lmi.prv]
          + tr_sym(Ug1 @ np.swapaxes(Ug1, 1, 2), pairs))
    hgg = float(np.einsum("kij,kij->", Ugg, Ugg))
    return BlockCyclic(D, OT, hg.reshape(-1), hgg, ridge).solve


class BlockCyclic:
    """Cholesky of the Schur complement's structure: SPD blocks D_k on the diagonal, O_k at
    (k+1, k) (cyclically: O_{M-1} at (0, M-1)), given transposed (``OT[k]`` = O_k'), and a
    last variable (γ²) coupled to all by h, with h_γγ. D and OT are overwritten. Block elimination in order 0..M-1 fills only the last block row (the cyclic
    coupling), so the factor costs O(M n³) for blocks of size n; γ² is eliminated by its
    Schur complement. Jacobi-scaled first, with ``ridge`` on the scaled diagonal (near the
    optimum H is singular to working precision; the refinement against the exact H corrects
    the solve)."""

    def __init__(self, D, OT, h, hgg: float, ridge: float = DEFAULTS.structured.ridge):
        M, n, _ = D.shape
        if M < 3:
            raise _failed("fewer than three blocks")
        d = 1.0 / np.sqrt(np.maximum(np.einsum("kii->ki", D), 1e-300))     # (M, n)
        dg = 1.0 / np.sqrt(max(hgg, 1e-300))
        nxt = (np.arange(M) + 1) % M
        h = h.reshape(M, n) * d * dg
        self.M, self.n, self.d, self.dg = M, n, d, dg
        diag = np.arange(n)
        # the factor is stored transposed, block by block: BLAS returns Fortran-ordered
        # blocks, whose transposes are C-contiguous (a plain copy each)
        LinvT = np.empty((M, n, n))       # inverses of the diagonal factors, transposed
        LsubT = np.empty((M - 1, n, n))   # L[k+1, k]', k = 0..M-3 (M-2: in Llast)
        LlastT = np.zeros((M - 1, n, n))  # L[M-1, k]', k = 0..M-2
        # BLAS-level, in Fortran order (D_k symmetric: D_k' is its Fortran view): triangular
        # products by trmm, symmetric updates by syrk (lower triangles only); each block is
        # Jacobi-scaled when first touched, while it is in cache
        sla = scipy_linalg()
        potrf, trtri = sla.lapack.dpotrf, sla.lapack.dtrtri
        trmm, syrk, gemm = sla.blas.dtrmm, sla.blas.dsyrk, sla.blas.dgemm

        def scaled(k):
            D[k] *= d[k][:, None] * d[k][None, :]
            D[k, diag, diag] += ridge
            return D[k].T

        # O_k is given transposed (OT[k] = O_k', C order), so OT[k].T is O_k in Fortran order
        # Ef: the running H[M-1, k], from H[M-1, 0] = O_{M-1}' (O_{M-1} sits at (0, M-1))
        Ef = np.asfortranarray(OT[M - 1] * (d[M - 1][:, None] * d[0][None, :]))
        last = np.asfortranarray(scaled(M - 1))
        Dk = scaled(0)
        try:
            for k in range(M - 1):
                L, info = potrf(Dk, lower=1, clean=1, overwrite_a=1)
                if info:
                    raise np.linalg.LinAlgError("not positive definite")
                Li, info = trtri(L, lower=1, overwrite_c=1)
                if info:
                    raise np.linalg.LinAlgError("singular factor")
                LinvT[k] = Li.T
                if k == M - 2:
                    Ef = Ef + OT[M - 2].T * (d[M - 1][:, None] * d[M - 2][None, :])
                Le = trmm(1.0, Li, Ef, side=1, lower=1, trans_a=1)      # L[M-1, k]
                LlastT[k] = Le.T
                last = syrk(-1.0, Le, beta=1.0, c=last, lower=1, overwrite_c=1)
                if k < M - 2:
                    OT[k] *= d[k][:, None] * d[nxt[k]][None, :]       # O_k: rows k+1, columns k
                    Ls = trmm(1.0, Li, OT[k].T, side=1, lower=1, trans_a=1)  # L[k+1, k]
                    LsubT[k] = Ls.T
                    Dk = scaled(k + 1)
                    syrk(-1.0, Ls, beta=1.0, c=Dk, lower=1, overwrite_c=1)
                    Ef = gemm(-1.0, Le, Ls, trans_b=1)                   # -L[M-1,k] L[k+1,k]'
            L, info = potrf(last, lower=1, clean=1)
            if info:
                raise np.linalg.LinAlgError("not positive definite")
            Li, info = trtri(L, lower=1)
            if info:
                raise np.linalg.LinAlgError("singular factor")
            LinvT[M - 1] = Li.T
        except np.linalg.LinAlgError as exc:
            raise _failed("singular Schur complement") from exc
        self.LinvT, self.LsubT, self.LlastT = LinvT, LsubT, LlastT
        self.Linv = np.swapaxes(LinvT, 1, 2)            # views
        self.Lsub = np.swapaxes(LsubT, 1, 2)
        self.Llast = np.swapaxes(LlastT, 1, 2)
        self.h = h.reshape(-1)
        self.v = self._solve_T(self.h)
        self.sg = 1.0 + ridge - self.h @ self.v     # Schur complement of γ² (h_γγ = 1)
        if not self.sg > 0:
            raise _failed("singular Schur complement")

    def _solve_T(self, r):
        """(the P part of H)⁻¹ r, from the block factor: one forward and one backward sweep
        of two 78-vector products per block (the rest batched)."""
        M = self.M
        r = r.reshape(M, -1)
        Linv, LinvT, Lsub, LsubT = self.Linv, self.LinvT, self.Lsub, self.LsubT
        y = np.empty_like(r)
        y[0] = Linv[0] @ r[0]
        for k in range(1, M - 1):
            y[k] = Linv[k] @ (r[k] - Lsub[k - 1] @ y[k - 1])
        acc = r[M - 1] - np.einsum("kij,kj->i", self.Llast, y[:M - 1])
        x = np.empty_like(r)
        x[M - 1] = LinvT[M - 1] @ (Linv[M - 1] @ acc)
        b = y[:M - 1] - self.LlastT @ x[M - 1]          # all L[M-1, k]' x_{M-1} at once
        x[M - 2] = LinvT[M - 2] @ b[M - 2]
        for k in range(M - 3, -1, -1):
            x[k] = LinvT[k] @ (b[k] - LsubT[k] @ x[k + 1])
        return x.reshape(-1)

    def solve(self, r):
        r1 = r[:-1] * self.d.reshape(-1)
        r2 = r[-1] * self.dg
        u = self._solve_T(r1)
        x2 = (r2 - self.h @ u) / self.sg
        x1 = u - self.v * x2
        return np.concatenate([x1 * self.d.reshape(-1), [x2 * self.dg]])


def noise_scale(gamma_ref: float) -> float:
    """The power of 2 nearest 1/γ_ref (1 for γ_ref ≤ 1): the noise scaling of
    :func:`analysis` for a loop whose lifted norm is γ_ref."""
    if not gamma_ref > 1.0:
        return 1.0
    return float(2.0 ** -np.round(np.log2(gamma_ref)))


def analysis(lmi: AnalysisLMI, settings: Settings = DEFAULTS, scale: float = 1.0):
    """min γ² s.t. the reduced analysis LMI ``lmi`` (its margin μ, and μ·margin_k when it is
    in congruence coordinates): (γ², P (M, N, N), iterations, seconds, the minimum eigenvalue
    of the blocks Z_k at the returned point, ≥ 0). Raises SolverError when the method fails. It starts from its default point: a warm start from the previous analysis is
    faster but gives Algorithm 1 a worse P.

    ``scale`` s (a power of 2, :func:`noise_scale`) solves the LMI with the noise inputs
    scaled by s: the congruence diag(I, sI) of every block, the same set of P with γ_s = sγ
    (the margin becomes μ diag(I, s²I): the same constraint), so that a loop with γ ~ 100
    is solved with γ_s² ≈ 1 beside P's entries instead of 1e4; the map back γ² = γ_s²/s²
    is exact.

    A loop of period M < 3 (whose Schur complement has no block-cyclic structure) is solved
    as the same loop of period rM ≥ 3, repeated: that problem has the same optimum (its
    solutions shifted by M are solutions, and so is their average, a solution of period M),
    and the average of its P over the r repeats is returned."""
    M, margin, mu = lmi.M, lmi.margin, lmi.mu
    if M < 3:
        r = -(-3 // M)
        long = AnalysisLMI.of(lmi.loop.repeated(r), mu,
                              None if margin is None else np.concatenate([margin] * r))
        g2, P, its, elapsed, _ = analysis(long, settings, scale)
        y = lmi.restore_margin(lmi.pack(P.reshape(r, M, *P.shape[1:]).mean(axis=0), g2),
                               settings)
        if y is None:
            raise _failed("no interior direction to restore the margin along")
        P, g2 = lmi.unpack(y)
        return g2, P, its, elapsed, lmi.zmin(y)
    sc = float(scale)
    solved = lmi
    if sc != 1.0:
        ms = np.array(np.broadcast_to(np.eye(lmi.s) if margin is None else margin,
                                      (lmi.M, lmi.s, lmi.s)))
        ms[:, lmi.N:, lmi.N:] *= sc * sc
        Acl, Bcl, E1k, E2k = lmi.loop.arrays()
        solved = AnalysisLMI(Acl, Bcl * sc, E1k, E2k * sc, mu, ms)

    def kkt(r, rti):
        U = rti @ np.swapaxes(rti, 1, 2)
        solve = schur(solved, U, settings.structured.ridge)
        rtiT = np.swapaxes(rti, 1, 2)

        def f(bx, bz):
            rhs = bx - solved.op(U @ bz @ U)
            ux = solve(rhs)
            for _ in range(settings.structured.refine):
                ux = ux + solve(rhs - solved.op(U @ solved.adj(ux) @ U))
            v = -(solved.adj(ux) + bz)                     # G ux - bz
            return ux, rtiT @ v @ rti
        return f

    # compiled below structured.min_states only for the loops it is fast enough for, with its own
    # ridge, refinement and centring steps
    compiled = (settings.structured.c_small if lmi.N < settings.structured.min_states
                else {"ridge": settings.structured.c_ridge, "refine": settings.structured.refine,
                      "centre": 0})
    t0 = time.perf_counter()
    try:
        sol = hsd.solve_cyclic(solved, kkt, compiled, settings)
    except SolverError as exc:
        raise SolverError(WHAT, exc.status, exc.detail or exc.what) from None
    x, its = sol.x, sol.iterations
    elapsed = time.perf_counter() - t0
    if sc != 1.0:
        x = np.array(x, dtype=float)
        x[-1] /= sc * sc                                # γ² = γ_s² / s², exact (s = 2^j)
    y = lmi.restore_margin(x, settings)
    if y is None:
        raise _failed("no interior direction to restore the margin along")
    P, g2 = lmi.unpack(y)
    zmin = lmi.zmin(y)
    return g2, P, its, elapsed, zmin
