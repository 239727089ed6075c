"""Theorem 5.1 in periodic form as problem data: the analysis LMI (A), its certificate form,
and the congruence that rescales it."""

from __future__ import annotations

import functools

import numpy as np

from mrdesign.lmi.blocks import block_unreduced, svec_order, sym
from mrdesign.settings import DEFAULTS
from mrdesign.solvers.sparse import CSC, CooPlan


@functools.lru_cache(maxsize=16)
def _analysis_structure(M: int, N: int, nd: int, p_cones: bool):
    """What :func:`analysis_conic`'s data owe to the sizes alone, computed once per shape:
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


def analysis_conic(Acl, Bcl, E1k, E2k, mu: float, p_cones: bool = True, margin=None):
    """The analysis LMI of :func:`analysis_lmi` as Clarabel data (q, A, b, cone sizes):
    variables P_k (upper triangle, row-major, k = 0..M-1) then γ²; cones, for each k, the
    block -(A)_k - μI of size N + n_d, then P_k - μI. Entry (r, c) of the coefficient of
    P_j[a, b] in W_k'P_jW_k (W_k = [Acl_k Bcl_k]) is W[a, r]W[b, c] + W[b, r]W[a, c].

    ``p_cones=False`` leaves out the P_k ≽ μI cones. For a stable loop they are implied: the
    state block of (A) gives P_k ≽ Acl_k'P_{k+1}Acl_k + μI, so over one period
    P_0 ≽ Φ'P_0Φ + μI, and with ρ(Φ) < 1 that makes P_0 ≻ μI (Lyapunov), and every P_k
    likewise. Clarabel then solves a quarter faster (paper's example: 40 → 30 ms).

    ``margin`` (M, s, s): the blocks -(A)_k - μ·margin_k instead of -(A)_k - μI
    (:func:`congruence_analysis`)."""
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


def drop_decoupled(data, Acl, Bcl, E1k, E2k):
    """The data of :func:`analysis_conic` (without P cones) with the decoupled noise rows of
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
    r, c, _ = svec_order(s)
    keep = (acts[:, r] & acts[:, c]).ravel()              # (M · s(s+1)/2) rows
    return (q, A.select_rows(np.flatnonzero(keep)), b[keep],
            [int(n) for n in acts.sum(axis=1)])


def congruence(P: np.ndarray, floor: float = DEFAULTS.congruence_floor):
    """(T, T⁻¹) per step with T_k'P_kT_k = I, P_k's eigenvalues first raised to ``floor``
    times its largest (P may be a solver's point, slightly indefinite): T_k = V_k Λ_k^{-1/2}."""
    ev, V = np.linalg.eigh((P + np.swapaxes(P, 1, 2)) / 2)
    ev = np.maximum(ev, floor * np.maximum(ev[:, -1:], 1e-300))
    sq = np.sqrt(ev)[:, None, :]
    return V / sq, np.swapaxes(V * sq, 1, 2)


def certificate_conic(Acl, Bcl, E1k, E2k, g2: float):
    """The certificate LMI of :func:`certificate_lmi` as Clarabel data: the analysis data of
    :func:`analysis_conic` (μ = 0) with γ² a constant and the last variable t instead, which
    enters every cone as -t·I; minimise -t."""
    q, A, b, sizes = analysis_conic(Acl, Bcl, E1k, E2k, 0.0)
    M, N, _ = Acl.shape
    nd = Bcl.shape[2]
    s = N + nd
    sv, svp = s * (s + 1) // 2, N * (N + 1) // 2
    r_s, c_s, _ = svec_order(s)
    r_p, c_p, _ = svec_order(N)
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
    return sym(X)


def analysis_expr(be, Acl, Bcl, E1k, E2k, mu: float, p_cones: bool = True):
    """The analysis LMI through a backend's expression layer: min γ² s.t. -(A)_k ≽ μI (in the
    form with -P_{k+1} eliminated, :func:`mrdesign.lmi.blocks.block_unreduced`) and, with
    ``p_cones``, P_k ≽ μI. Returns the handles (P list, γ²)."""
    M, N, _ = Acl.shape
    P = [be.sym_var(N) for _ in range(M)]
    g = be.scalar_var()
    for k in range(M):
        j = (k + 1) % M
        be.psd(-block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g), mu)
        if p_cones:
            be.psd(P[k], mu)
    be.minimize(g)
    return P, g


def certificate_expr(be, Acl, Bcl, E1k, E2k, g2: float):
    """The certificate LMI through a backend's expression layer: max t s.t. (A) ≼ -t·I and
    P_k ≽ t·I at the constant γ² = ``g2``. Returns the handles (P list, t)."""
    M, N, _ = Acl.shape
    P = [be.sym_var(N) for _ in range(M)]
    t = be.scalar_var()
    for k in range(M):
        j = (k + 1) % M
        blk = block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g2)
        be.psd(-blk - t * np.eye(blk.shape[0]))
        be.psd(P[k] - t * np.eye(N))
    be.minimize(-t)
    return P, t
