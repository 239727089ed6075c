"""Building blocks shared by the LMIs: structured gain variables, the matrix of (A), svec order,
the margin of the strict inequalities."""

from __future__ import annotations

import numpy as np

from mrdesign.settings import DEFAULTS


def margin_for(gamma_ref: float, margin_rel: float = DEFAULTS.lmi.margin_rel) -> float:
    """The margin μ = ``lmi.margin_rel`` · max(1, γ_ref) of the strict LMIs for a γ estimate
    (:mod:`mrdesign.lmi`)."""
    return margin_rel * max(1.0, float(gamma_ref))


def selector(active: np.ndarray) -> np.ndarray:
    """Rows of the identity for the active entries: (n_active, len(active))."""
    idx = np.flatnonzero(active)
    E = np.zeros((len(idx), len(active)))
    E[np.arange(len(idx)), idx] = 1.0
    return E


def sym(X):
    return (X + X.T) / 2


def gain_vars(be, active: np.ndarray, N_d: int, rows: bool):
    """Variables with the structure of F_k (rows=True) or L_k, one per k; None where inactive."""
    out = []
    for act in active:
        r = int(act.sum())
        out.append(None if r == 0 else be.var((r, N_d) if rows else (N_d, r)))
    return out


def gain_expr(v, act: np.ndarray, rows: bool, shape):
    """F_k = T̂_k' F̂_k or L_k = L̂_k Ŝ_k; a constant zero matrix when nothing is active."""
    if v is None:
        return np.zeros(shape)
    sel = selector(act)
    return sel.T @ v if rows else v @ sel


def scatter(be, vars_, active: np.ndarray, rows: bool, shape) -> np.ndarray:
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


def block_A(be, Pk, Pj, PA, PB, E1, E2, g, nd: int):
    """The matrix of (A): [[-P_k + E1'E1, E1'E2, (P_j Acl)'], [·, E2'E2 - γ²I, (P_j Bcl)'],
    [P_j Acl, P_j Bcl, -P_j]]."""
    return be.bmat([
        [-Pk + E1.T @ E1, E1.T @ E2, PA.T],
        [E2.T @ E1, E2.T @ E2 - g * np.eye(nd), PB.T],
        [PA, PB, -Pj],
    ])


def block_unreduced(be, Pk, Pj, A, B, E1, E2, g):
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


def svec_order(n: int):
    """(rows, cols, scale) of Clarabel's svec: upper triangle column by column, √2 off the
    diagonal."""
    cols = np.concatenate([np.full(c + 1, c) for c in range(n)])
    rows = np.concatenate([np.arange(c + 1) for c in range(n)])
    return rows, cols, np.where(rows == cols, 1.0, np.sqrt(2.0))
