"""Theorem 5.1 in periodic form: the analysis LMI (A) of a closed loop, as one problem object.

With y = (P_0, ..., P_{M-1}, γ²) packed (each P_k by its upper triangle, row-major) and
W_k = [Acl_k Bcl_k], E_k = [E1_k E2_k], the reduced form of (A) (the -P_{k+1} block
eliminated, docs/method.md §5) is

    Z_k(y) = C_k + 𝒜_k*(y) ≽ 0,   C_k = -E_k'E_k - μ·margin_k,
    𝒜_k*(y) = -W_k'P_{k+1}W_k + [P_k 0; 0 0] + γ²Jγ

(Jγ the identity on the disturbance rows, margin_k = I unless the LMI is written in congruence
coordinates). :class:`AnalysisLMI` holds (W, C) and derives every form from them: the
operator 𝒜* and its adjoint 𝒜 (the structured method and the C kernel, which take W and C as
they are), Clarabel's conic data, the expression-layer form (cvxpy, SCS), the unreduced dense
block that certificates are checked on, the certificate LMI (max t at a fixed γ), and the
moves of a solver's point into the set (a solver's feasibility tolerance leaves it outside by
some μ). :func:`congruence` gives the coordinates in which a reference P is the identity.
"""

from __future__ import annotations

import functools

import numpy as np

from mrdesign.linalg.search import golden_section
from mrdesign.linalg.sparse import CSC, CooPlan
from mrdesign.lmi.blocks import block_unreduced, svec_order, sym
from mrdesign.lmi.loop import Loop
from mrdesign.settings import DEFAULTS, Settings


def _pairs(n: int):
    """(a, b, w) of the upper-triangle basis E_ab = e_a e_b' + e_b e_a' (a < b), e_a e_a'
    (a = b), in np.triu_indices order; w = 1/2 on the diagonal, 1 off it."""
    a, b = np.triu_indices(n)
    return a, b, np.where(a == b, 0.5, 1.0)


def tr_sym(Y: np.ndarray, pairs) -> np.ndarray:
    """tr(E_p Y) for symmetric Y, batched: Y_ab + Y_ba."""
    a, b, w = pairs
    return 2.0 * w * Y[:, a, b]


class AnalysisLMI:
    """Theorem 5.1's LMI (A) of one closed loop with margin μ: the blocks Z_k(y) = C_k +
    𝒜_k*(y) of the module docstring, y = [P_0 (upper triangle), ..., γ²]."""

    def __init__(self, Acl, Bcl, E1k, E2k, mu: float, margin: np.ndarray | None = None):
        """``margin`` (M, s, s), symmetric positive definite: -(A)_k ≽ μ·margin_k instead of
        μI (the LMI in congruence coordinates, :meth:`congruent`)."""
        M, N, _ = Acl.shape
        self.loop = Loop(Acl, Bcl, E1k, E2k)
        self.mu = float(mu)
        self.margin = margin
        self.W = np.concatenate([Acl, Bcl], axis=2)
        self.Wt = np.swapaxes(self.W, 1, 2)
        s = self.W.shape[2]
        E = np.concatenate([E1k, E2k], axis=2)
        self.EE = np.swapaxes(E, 1, 2) @ E
        self.C = -self.EE - mu * (np.eye(s) if margin is None else margin)
        self.M, self.N, self.s = M, N, s
        self.pairs = _pairs(N)
        self.npar = len(self.pairs[0])
        self.nv = M * self.npar + 1
        self.nxt = (np.arange(M) + 1) % M
        self.prv = (np.arange(M) - 1) % M

    @classmethod
    def of(cls, loop: Loop, mu: float, margin: np.ndarray | None = None) -> "AnalysisLMI":
        return cls(*loop.arrays(), mu, margin)

    # -- the packed point -----------------------------------------------------------------
    def unpack(self, y) -> tuple[np.ndarray, float]:
        """(P (M, N, N), γ²) of a packed y."""
        a, b, _ = self.pairs
        P = np.zeros((self.M, self.N, self.N))
        v = np.asarray(y[:-1]).reshape(self.M, self.npar)
        P[:, a, b] = v
        P[:, b, a] = v
        return P, float(y[-1])

    def pack(self, P, g2: float) -> np.ndarray:
        """y of P (M, N, N) and γ² (the inverse of :meth:`unpack`)."""
        a, b, _ = self.pairs
        return np.concatenate([P[:, a, b].ravel(), [float(g2)]])

    def unpack_P(self, x) -> np.ndarray:
        """P of a solver's variable vector whose first M·N(N+1)/2 entries are P packed."""
        return self.unpack(np.concatenate([x[:self.M * self.npar], [0.0]]))[0]

    # -- the operator form ----------------------------------------------------------------
    def adj(self, y):
        """𝒜*(y) = Σ y_i A_i (the linear part of Z)."""
        P, g2 = self.unpack(y)
        N = self.N
        Z = -(self.Wt @ P[self.nxt] @ self.W)
        Z[:, :N, :N] += P
        idx = np.arange(N, self.s)
        Z[:, idx, idx] += g2
        return Z

    def op(self, X):
        """𝒜(X)_i = Σ_k <A_i, X_k> (X symmetric)."""
        N, pairs = self.N, self.pairs
        WXW = self.W @ X @ self.Wt
        vP = -tr_sym(WXW, pairs)[self.prv] + tr_sym(X[:, :N, :N], pairs)
        return np.concatenate([vP.ravel(), [np.einsum("kii->", X[:, N:, N:])]])

    def Z(self, y) -> np.ndarray:
        """The blocks Z_k(y) (M, s, s)."""
        return self.C + self.adj(y)

    def zmin(self, y) -> float:
        """The least eigenvalue of the blocks Z_k(y): ≥ 0 inside the set."""
        return float(np.linalg.eigvalsh(self.Z(y))[:, 0].min())

    # -- Clarabel's conic form ------------------------------------------------------------
    def conic(self, p_cones: bool = True):
        """(A) as Clarabel data (q, A, b, cone sizes): variables P_k (upper triangle,
        row-major, k = 0..M-1) then γ²; cones, for each k, the block Z_k = -(A)_k - μ·margin_k
        of size N + n_d, then (with ``p_cones``) P_k - μI. Entry (r, c) of the coefficient of
        P_j[a, b] in W_k'P_jW_k is W[a, r]W[b, c] + W[b, r]W[a, c]; b is the svec of C.

        Without ``p_cones`` the P_k ≽ μI cones are left out. For a stable loop they are
        implied: the state block of (A) gives P_k ≽ Acl_k'P_{k+1}Acl_k + μI, so over one
        period P_0 ≽ Φ'P_0Φ + μI, and with ρ(Φ) < 1 that makes P_0 ≻ μI (Lyapunov), and
        every P_k likewise. Clarabel then solves a quarter faster."""
        M, N, s = self.M, self.N, self.s
        st = _conic_structure(M, N, s - N, p_cones)
        a_t, b_t, r_s, c_s, sc_s = st["a_t"], st["b_t"], st["r_s"], st["c_s"], st["sc_s"]
        W = self.W
        Wa, Wb = W[:, a_t], W[:, b_t]
        C = Wa[:, :, r_s] * Wb[:, :, c_s] + Wb[:, :, r_s] * Wa[:, :, c_s]
        C[:, st["half"]] *= 0.5
        C *= sc_s
        A = st["plan"].build(np.concatenate([C.ravel(), st["fixed"]]))
        b_lmi = self.C[:, r_s, c_s] * sc_s
        if p_cones:
            b = np.concatenate([b_lmi, np.broadcast_to(self.mu * st["b_p"],
                                                       (M, st["b_p"].size))], axis=1).ravel()
        else:
            b = b_lmi.ravel()
        q = np.zeros(st["nv"])
        q[-1] = 1.0
        return q, A, b, list(st["sizes"])

    def certificate_conic(self, g2: float):
        """The certificate LMI at the constant γ² = ``g2`` as Clarabel data: max t s.t.
        Z_k ≽ t·I and P_k ≽ t·I (the data of :meth:`conic` with μ = 0, γ² moved into b and
        the last variable t instead, entering every cone as -t·I; minimise -t)."""
        q, A, b, sizes = self.conic()
        M, N, s = self.M, self.N, self.s
        sv, svp = s * (s + 1) // 2, N * (N + 1) // 2
        r_s, c_s, _ = svec_order(s)
        r_p, c_p, _ = svec_order(N)
        off = np.arange(M) * (sv + svp)
        g_rows = (off[:, None] + np.flatnonzero((r_s == c_s) & (r_s >= N))[None, :]).ravel()
        b = b.copy()
        b[g_rows] += g2                 # +γ²I in the lower-right block of -(A), now constant
        diag = np.concatenate([(off[:, None] + np.flatnonzero(r_s == c_s)[None, :]).ravel(),
                               (off[:, None] + sv + np.flatnonzero(r_p == c_p)[None, :]).ravel()])
        r, c, v = A.coo()
        last = A.shape[1] - 1            # γ²'s column becomes t's
        keep = c != last
        A = CSC.from_coo(np.concatenate([r[keep], diag]),
                         np.concatenate([c[keep], np.full(diag.size, last)]),
                         np.concatenate([v[keep], np.ones(diag.size)]), A.shape)
        q = np.zeros(A.shape[1])
        q[-1] = -1.0
        return q, A, b, sizes

    # -- the expression-layer form (any backend of mrdesign.solvers.conic) ----------------
    def expr(self, be, p_cones: bool = True):
        """min γ² s.t. -(A)_k ≽ μI (in the form with -P_{k+1} eliminated,
        :func:`mrdesign.lmi.blocks.block_unreduced`) and, with ``p_cones``, P_k ≽ μI, added to
        the backend ``be``. Returns the handles (P list, γ²)."""
        Acl, Bcl, E1k, E2k = self.loop.arrays()
        P = [be.sym_var(self.N) for _ in range(self.M)]
        g = be.scalar_var()
        for k in range(self.M):
            j = (k + 1) % self.M
            be.psd(-block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g),
                   self.mu)
            if p_cones:
                be.psd(P[k], self.mu)
        be.minimize(g)
        return P, g

    def certificate_expr(self, be, g2: float):
        """The certificate LMI through the expression layer: max t s.t. (A) ≼ -t·I and
        P_k ≽ t·I at the constant γ² = ``g2``. Returns the handles (P list, t)."""
        Acl, Bcl, E1k, E2k = self.loop.arrays()
        P = [be.sym_var(self.N) for _ in range(self.M)]
        t = be.scalar_var()
        for k in range(self.M):
            j = (k + 1) % self.M
            blk = block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g2)
            be.psd(-blk - t * np.eye(blk.shape[0]))
            be.psd(P[k] - t * np.eye(self.N))
        be.minimize(-t)
        return P, t

    # -- the unreduced dense form (certificates) ------------------------------------------
    def block(self, P: np.ndarray, k: int, gamma: float) -> np.ndarray:
        """The unreduced matrix of (A) at time k in numpy (≺ 0 for a valid certificate):
        [[-P_k + E1'E1, E1'E2, (P_{k+1}Acl)'], [·, E2'E2 - γ²I, (P_{k+1}Bcl)'],
        [P_{k+1}Acl, P_{k+1}Bcl, -P_{k+1}]]."""
        Acl, Bcl, E1k, E2k = self.loop.arrays()
        j = self.nxt[k]
        E1, E2 = E1k[k], E2k[k]
        nd = E2.shape[1]
        PA, PB = P[j] @ Acl[k], P[j] @ Bcl[k]
        X = np.block([
            [-P[k] + E1.T @ E1, E1.T @ E2, PA.T],
            [E2.T @ E1, E2.T @ E2 - gamma**2 * np.eye(nd), PB.T],
            [PA, PB, -P[j]],
        ])
        return sym(X)

    def blocks(self, P: np.ndarray, gamma: float) -> np.ndarray:
        """:meth:`block` for every k, stacked (M, 2N + n_d, 2N + n_d)."""
        return np.stack([self.block(P, k, gamma) for k in range(self.M)])

    # -- congruence -----------------------------------------------------------------------
    def congruent(self, P_ref: np.ndarray, floor: float):
        """(the same LMI in the coordinates ξ_k = T_k⁻¹x_k of :func:`congruence` (P_ref), T,
        T⁻¹): the loop :meth:`mrdesign.lmi.loop.Loop.congruent`, whose X_k = T_k'P_kT_k are
        near I when P_ref is near the optimum, and the same set: -(A)_k ≽ μI becomes
        ≽ μ diag(T_k'T_k, I). Its P map back by :meth:`from_congruent`."""
        T, Ti = congruence(P_ref, floor)
        N, s = self.N, self.s
        margin = np.zeros((self.M, s, s))
        margin[:, :N, :N] = np.swapaxes(T, 1, 2) @ T
        margin[:, N:, N:] = np.eye(s - N)
        return AnalysisLMI.of(self.loop.congruent(T, Ti), self.mu, margin), T, Ti

    @staticmethod
    def from_congruent(X: np.ndarray, Ti: np.ndarray) -> np.ndarray:
        """P_k = T_k⁻ᵀX_kT_k⁻¹ of a congruent LMI's X (:meth:`congruent`)."""
        return np.swapaxes(Ti, 1, 2) @ X @ Ti

    # -- points moved into the set --------------------------------------------------------
    def inside(self, y: np.ndarray | None) -> np.ndarray | None:
        """y if every Z_k ≽ 0 there, else y with γ² raised by 1e-12 ... 1e-8 relative if
        that is enough (rounding), else None."""
        if y is None:
            return None
        for bump in (0.0, 1e-12, 1e-10, 1e-8):
            yb = y.copy()
            yb[-1] *= 1.0 + bump
            if self.zmin(yb) >= 0:
                return yb
        return None

    def least_gamma2(self, y: np.ndarray) -> float | None:
        """The least γ² with every Z_k ≽ 0 at y's P, by the Schur complement on the state
        block (positive definite there): max_k λ_max(Z_sγ'Z_ss⁻¹Z_sγ - Z_γγ) at γ² = 0, with
        a relative 1e-12 for rounding. None if a state block is not positive definite."""
        N = self.N
        Z = self.Z(np.concatenate([y[:-1], [0.0]]))
        Zss, Zsg = Z[:, :N, :N], Z[:, :N, N:]
        try:
            Ls = np.linalg.cholesky(Zss)
        except np.linalg.LinAlgError:
            return None
        X = np.linalg.solve(Ls, Zsg)
        S = np.swapaxes(X, 1, 2) @ X - Z[:, N:, N:]
        g2 = float(np.linalg.eigvalsh((S + np.swapaxes(S, 1, 2)) / 2)[:, -1].max())
        return g2 + 1e-12 * abs(g2)

    def lyapunov_direction(self, settings: Settings = DEFAULTS) -> np.ndarray | None:
        """P0_k = Acl_k'P0_{k+1}Acl_k + I (:func:`mrdesign.plant.lyapunov.periodic_lyapunov`),
        whose 𝒜* has the identity as its state blocks; None when the loop is not stable
        enough for it to exist in floating point."""
        from mrdesign.plant.lyapunov import periodic_lyapunov

        try:
            P0 = periodic_lyapunov(self.W[:, :, :self.N], settings)
        except (np.linalg.LinAlgError, ValueError):
            return None
        return P0 if np.all(np.isfinite(P0)) else None

    def restore_margin(self, y: np.ndarray, settings: Settings = DEFAULTS) -> np.ndarray | None:
        """y moved into the set if a solver's point is outside it, as its feasibility
        tolerance allows by more than the margin μ (Clarabel's at 1e-8 by a median 35 μ on
        the paper's analyses; the structured method's primal residual, ``hsd.ptol``): y + t y0
        with y0 an interior direction (𝒜*(y0) ≻ 0: P0 of :meth:`lyapunov_direction`, γ0²
        large enough) and the least t that makes every Z_k ≽ 0, then the least γ² of the
        moved P (:meth:`least_gamma2`). None when there is no interior direction (the loop
        is not stable)."""
        zmin = self.zmin(y)
        if zmin >= 0:
            return y
        N = self.N
        P = self.lyapunov_direction(settings)
        if P is None:
            return None
        y0 = self.pack(P, 1.0)
        Z0 = self.adj(y0)
        Z0[:, N:, N:] -= np.eye(self.s - N)          # 𝒜*(y0) without its γ² part
        # the least γ0² with 𝒜*(y0) ≽ I/2 (Schur complement on the state block, which is I)
        Y = Z0[:, :N, N:]
        g0 = float(np.linalg.eigvalsh(np.swapaxes(Y, 1, 2) @ Y * 2.0
                                      - Z0[:, N:, N:])[:, -1].max())
        y0[-1] = max(g0, 0.0) + 1.0
        lam = float(np.linalg.eigvalsh(self.adj(y0))[:, 0].min())
        if not lam > 0:
            return None
        y = y + (-zmin / lam) * (1.0 + settings.analysis.restore_overshoot) * y0
        # that γ² is a bound (the paper: 1.8e-5 above the norm, median); the least γ² of
        # the moved P is the largest eigenvalue of the blocks' Schur complements (the state
        # blocks are now positive definite): 7e-7 above it
        tight = self.least_gamma2(y)
        if tight is not None and tight < y[-1]:
            yt = y.copy()
            yt[-1] = tight
            if self.zmin(yt) >= 0:
                return yt
        return y

    def restore_state_blocks(self, y: np.ndarray,
                             settings: Settings = DEFAULTS) -> np.ndarray | None:
        """y moved into the set by the least γ² over P + t·P0 (P0 of
        :meth:`lyapunov_direction`), for t from t0, the least t that makes every state block
        of Z positive definite. For a fixed P the least γ² is exact (:meth:`least_gamma2`),
        and it is convex in t (the least γ² of a convex LMI along a line), so t is found on
        a log grid above t0 (in units of the state blocks' violation,
        ``settings.structured.state_grid``) and refined by golden section (``structured.golden_steps``).
        :meth:`restore_margin` moves by the violation of the whole of Z and lowers γ² after:
        where P is ill-conditioned that violation is in the coupling, which γ² alone can
        absorb, and its move of P costs γ far more. None if no t gives a point that passes
        Z ≽ 0 (with γ² raised by up to 1e-8 relative for rounding) or there is no interior
        direction."""
        N = self.N
        P, _ = self.unpack(y)
        ms = float(np.linalg.eigvalsh(self.Z(y)[:, :N, :N])[:, 0].min())
        P0 = self.lyapunov_direction(settings)
        if P0 is None:
            return None

        def f(t):
            g2 = self.least_gamma2(self.pack(P + t * P0, 0.0))
            return np.inf if g2 is None else g2

        t0 = max(-ms, 0.0)
        ts = t0 + max(abs(ms), 1e-12) * np.logspace(*settings.structured.state_grid)
        vals = np.array([f(t) for t in ts])
        j = int(np.argmin(vals))
        best_g2, best_t = float(vals[j]), float(ts[j])
        lo, hi = ts[max(j - 1, 0)], ts[min(j + 1, len(ts) - 1)]
        lo, hi = golden_section(f, lo, hi, settings.structured.golden_steps)
        for t in ((0.5 * (lo + hi), 0.0) if ms > 0 else (0.5 * (lo + hi),)):
            ft = f(t)
            if ft < best_g2:
                best_g2, best_t = ft, t
        if not np.isfinite(best_g2):
            return None
        return self.inside(self.pack(P + best_t * P0, best_g2))

    def moved_inside(self, P: np.ndarray, g2: float,
                     settings: Settings = DEFAULTS) -> tuple[float, np.ndarray]:
        """(γ, P) of a solver's point moved inside (A) with its margin: a point outside by
        the solver's tolerance can have a γ below the exact norm (an ill-conditioned loop, P
        up to 1e5 beside A_k'P A_k - P of 1e-3 of it). The cheaper in γ of
        :meth:`restore_state_blocks` and :meth:`restore_margin`; the point as it is when it
        cannot be moved (an unstable loop)."""
        y0 = self.pack(P, max(float(g2), 0.0))
        best = self.inside(y0)
        if best is None:
            for restore in (self.restore_state_blocks, self.restore_margin):
                y = restore(y0, settings)
                if y is not None and (best is None or y[-1] < best[-1]):
                    best = y
        if best is None:
            return float(np.sqrt(max(float(g2), 0.0))), P
        P, g2 = self.unpack(best)
        return float(np.sqrt(max(g2, 0.0))), P


def congruence(P: np.ndarray, floor: float = DEFAULTS.analysis.congruence_floor):
    """(T, T⁻¹) per step with T_k'P_kT_k = I, P_k's eigenvalues first raised to ``floor``
    times its largest (P may be a solver's point, slightly indefinite): T_k = V_k Λ_k^{-1/2}."""
    ev, V = np.linalg.eigh((P + np.swapaxes(P, 1, 2)) / 2)
    ev = np.maximum(ev, floor * np.maximum(ev[:, -1:], 1e-300))
    sq = np.sqrt(ev)[:, None, :]
    return V / sq, np.swapaxes(V * sq, 1, 2)


def drop_decoupled(data, lmi: AnalysisLMI):
    """The data of :meth:`AnalysisLMI.conic` (without P cones) with the decoupled noise rows
    of each block removed: a disturbance that acts on nothing at step k (its columns of
    [Acl_k Bcl_k] and [E1_k E2_k] zero: the noise of a sensor not read at k) leaves only
    γ² - μ ≥ 0 in its row and column of (A)_k, implied by any other disturbance row. Cones
    shrink (the paper: from 10 to 8-9); the variables are the same. If no disturbance row
    would remain anywhere, the data are returned as they are."""
    q, A, b, sizes = data
    M, N, s = lmi.M, lmi.N, lmi.s
    W = lmi.W
    E = np.concatenate([lmi.loop.E1k, lmi.loop.E2k], axis=2)
    acts = np.ones((M, s), dtype=bool)
    acts[:, N:] = np.any(W[:, :, N:] != 0, axis=1) | np.any(E[:, :, N:] != 0, axis=1)
    if acts.all() or not acts[:, N:].any():
        return data
    r, c, _ = svec_order(s)
    keep = (acts[:, r] & acts[:, c]).ravel()              # (M · s(s+1)/2) rows
    return (q, A.select_rows(np.flatnonzero(keep)), b[keep],
            [int(n) for n in acts.sum(axis=1)])


@functools.lru_cache(maxsize=16)
def _conic_structure(M: int, N: int, nd: int, p_cones: bool):
    """What :meth:`AnalysisLMI.conic`'s data owe to the sizes alone, computed once per shape:
    svec positions, the rows and columns of every coefficient and their CSC sort."""
    s = N + nd
    npar = N * (N + 1) // 2
    nv = M * npar + 1
    a_t, b_t = np.triu_indices(N)
    r_s, c_s, sc_s = svec_order(s)               # LMI block svec positions
    r_p, c_p, _ = svec_order(N)                  # P cone svec positions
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
