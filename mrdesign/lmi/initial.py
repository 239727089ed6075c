"""The initial-gain LMIs as problem objects: Theorem 5.2 (observer, :class:`ObserverLMI`) and
Theorem 5.3 (state feedback, :class:`FeedbackLMI`), each added to a backend by ``expr`` and its
gains recovered from the solution by ``gains``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.lmi.blocks import gain_expr, gain_vars, sym
from mrdesign.plant.periodic import DesignPlant


@dataclass(frozen=True)
class ObserverLMI:
    """Theorem 5.2 for a design plant, its LMIs imposed with ``margin``: minimise γ_L over
    P_k ≻ 0 and Y_k (the structure of L_k); L_k = -P_{k+1}^{-1} Y_k S_k."""

    plant: DesignPlant
    margin: float

    def expr(self, be):
        """The LMI added to ``be``; the handles (P, Y, γ_L)."""
        plant, margin = self.plant, self.margin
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

    def gains(self, be, handles) -> np.ndarray:
        """L (M, N_d, q) from the solved handles of :meth:`expr`."""
        plant = self.plant
        P, Yv, _ = handles
        M, N_d, q = plant.M, plant.N_d, plant.q
        L = np.zeros((M, N_d, q))
        for k in range(M):
            if Yv[k] is None:
                continue
            j = (k + 1) % M
            idx = np.flatnonzero(plant.S[k])
            L[k][:, idx] = -np.linalg.solve(sym(be.value(P[j])), be.value(Yv[k]))
        return L


@dataclass(frozen=True)
class FeedbackLMI:
    """Theorem 5.3 for a design plant and its evaluation, its LMIs imposed with ``margin``:
    minimise γ_F over X_k ≻ 0 and Y_k (the structure of F_k); F_k = T_k Y_k X_k^{-1}."""

    plant: DesignPlant
    E1k: np.ndarray
    E2k: np.ndarray
    margin: float

    def expr(self, be):
        """The LMI added to ``be``; the handles (X, Y, γ_F)."""
        plant, E1k, E2k, margin = self.plant, self.E1k, self.E2k, self.margin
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

    def gains(self, be, handles) -> np.ndarray:
        """F (M, m, N_d) from the solved handles of :meth:`expr`."""
        plant = self.plant
        X, Yv, _ = handles
        M, N_d, m = plant.M, plant.N_d, plant.m
        F = np.zeros((M, m, N_d))
        for k in range(M):
            if Yv[k] is None:
                continue
            idx = np.flatnonzero(plant.T[k])
            # F̂_k = Ŷ_k X_k^{-1}  ⇔  X_k F̂_k' = Ŷ_k'  (X_k symmetric)
            F[k][idx, :] = np.linalg.solve(sym(be.value(X[k])), be.value(Yv[k]).T).T
        return F
