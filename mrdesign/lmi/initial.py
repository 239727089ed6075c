"""The initial-gain LMIs as problem data: Theorem 5.2 (observer) and Theorem 5.3 (state
feedback), each added to a backend, and the gains recovered from their solution."""

from __future__ import annotations

import numpy as np

from mrdesign.lmi.blocks import gain_expr, gain_vars, sym
from mrdesign.plant.periodic import DesignPlant


def observer_lmi(be, plant: DesignPlant, margin: float):
    """Theorem 5.2 added to ``be``: minimise γ_L over P_k ≻ 0 and Y_k (the structure of L_k).
    Returns the handles (P, Y, γ_L)."""
    M, N_d, q, m2, q2 = plant.M, plant.N_d, plant.q, plant.m2, plant.q2
    P = [be.sym_var(N_d) for _ in range(M)]
    Yv = gain_vars(be, plant.S, N_d, rows=False)  # Y_k has the structure of L_k
    gL = be.scalar_var()
    for k in range(M):
        j = (k + 1) % M
        A, B2, C, D = plant.Ak[k], plant.B2k[k], plant.Ck[k], plant.Dk[k]
        Y = gain_expr(Yv[k], plant.S[k], False, (N_d, q))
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


def observer_gains(be, plant: DesignPlant, P, Yv) -> np.ndarray:
    """L_k = -P_{k+1}^{-1} Y_k S_k from a solved :func:`observer_lmi`: L (M, N_d, q)."""
    M, N_d, q = plant.M, plant.N_d, plant.q
    L = np.zeros((M, N_d, q))
    for k in range(M):
        if Yv[k] is None:
            continue
        j = (k + 1) % M
        idx = np.flatnonzero(plant.S[k])
        L[k][:, idx] = -np.linalg.solve(sym(be.value(P[j])), be.value(Yv[k]))
    return L


def feedback_lmi(be, plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, margin: float):
    """Theorem 5.3 added to ``be``: minimise γ_F over X_k ≻ 0 and Y_k (the structure of F_k).
    Returns the handles (X, Y, γ_F)."""
    M, N_d, m, m2 = plant.M, plant.N_d, plant.m, plant.m2
    X = [be.sym_var(N_d) for _ in range(M)]
    Yv = gain_vars(be, plant.T, N_d, rows=True)  # Y_k has the structure of F_k
    gF = be.scalar_var()
    for k in range(M):
        j = (k + 1) % M
        A, B, B2 = plant.Ak[k], plant.Bk[k], plant.B2k[k]
        E11 = E1k[k][:, :N_d]
        E21 = E2k[k][:, :m2]
        p = E11.shape[0]
        Y = gain_expr(Yv[k], plant.T[k], True, (m, N_d))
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


def feedback_gains(be, plant: DesignPlant, X, Yv) -> np.ndarray:
    """F_k = T_k Y_k X_k^{-1} from a solved :func:`feedback_lmi`: F (M, m, N_d)."""
    M, N_d, m = plant.M, plant.N_d, plant.m
    F = np.zeros((M, m, N_d))
    for k in range(M):
        if Yv[k] is None:
            continue
        idx = np.flatnonzero(plant.T[k])
        # F̂_k = Ŷ_k X_k^{-1}  ⇔  X_k F̂_k' = Ŷ_k'  (X_k symmetric)
        F[k][idx, :] = np.linalg.solve(sym(be.value(X[k])), be.value(Yv[k]).T).T
    return F
