"""The optimality bound's SDP as problem data (docs/method.md §10): the linearising change of variables of
Scherer, Gahinet & Chilali in periodic form, for a general periodic controller of order N_d on
the same schedule, and the controller recovered from its solution."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.errors import MrDesignError
from mrdesign.lmi.blocks import sym
from mrdesign.plant.periodic import DesignPlant


class BoundNotApplicable(MrDesignError):
    """The bound needs E12 = 0 (z independent of the estimation error)."""

    exit_code = 2


@dataclass(frozen=True)
class Controller:
    """x_c(k+1) = Ac_k x_c + Bc_k y(k),  u(k) = Cc_k x_c + Dc_k y(k)."""

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray


@dataclass(frozen=True)
class BoundLMI:
    """The bound SDP of a plant with evaluation E1k, E2k: minimise γ over X_k, Y_k, Â_k, B̂_k,
    Ĉ_k (and D̂_k with ``direct``) subject to one LMI per k; the controller recovered from a
    solution, and a general controller's closed loop. Needs E12 = 0
    (:class:`BoundNotApplicable`, raised on construction)."""

    plant: DesignPlant
    E1k: np.ndarray
    E2k: np.ndarray
    direct: bool = False

    def __post_init__(self):
        if np.any(self.E1k[:, :, self.plant.N_d:] != 0):
            raise BoundNotApplicable("the optimality bound needs z independent of the "
                                     "estimation error (E12 = 0); this evaluation uses e, so "
                                     "no bound is computed")

    def data(self):
        """(A, B, B1, C, D21, C1, D11) per k: the plant from u, d = [dv; dw] to y, z."""
        plant, N_d, M = self.plant, self.plant.N_d, self.plant.M
        B1 = np.concatenate([plant.B2k, np.zeros((M, N_d, plant.q2))], axis=2)
        D21 = np.concatenate([np.zeros((M, plant.q, plant.m2)), plant.Dk], axis=2)
        return plant.Ak, plant.Bk, B1, plant.Ck, D21, self.E1k[:, :, :N_d], self.E2k

    def closed_loop(self, c: Controller):
        """(A, B, C, D) per k of the plant with a general periodic controller, on [x; x_c]."""
        A, B, B1, C, D21, C1, D11 = self.data()
        top = np.concatenate([A + B @ c.Dc @ C, B @ c.Cc], axis=2)
        bot = np.concatenate([c.Bc @ C, c.Ac], axis=2)
        Acl = np.concatenate([top, bot], axis=1)
        Bcl = np.concatenate([B1 + B @ c.Dc @ D21, c.Bc @ D21], axis=1)
        Ccl = np.concatenate([C1, np.zeros_like(C1)], axis=2)
        return Acl, Bcl, Ccl, D11

    def expr(self, be, margin: float):
        """The SDP added to ``be`` (an expression backend), its LMIs ≽ ``margin``·I.
        Returns the handles (X, Y, Â, B̂, Ĉ, D̂ or None, γ)."""
        A, B, B1, C, D21, C1, D11 = self.data()
        M, N, m, q = self.plant.M, self.plant.N_d, self.plant.m, self.plant.q
        nd, p, direct = B1.shape[2], C1.shape[1], self.direct
        I = np.eye(N)
        X = [be.sym_var(N) for _ in range(M)]
        Y = [be.sym_var(N) for _ in range(M)]
        Ah = [be.var((N, N)) for _ in range(M)]
        Bh = [be.var((N, q)) for _ in range(M)]
        Ch = [be.var((m, N)) for _ in range(M)]
        Dh = [be.var((m, q)) for _ in range(M)] if direct else None
        g = be.scalar_var()
        for k in range(M):
            j = (k + 1) % M
            AX = A[k] @ X[k] + B[k] @ Ch[k]
            Ak_, B1k = A[k], B1[k]
            if direct:
                Ak_ = A[k] + B[k] @ Dh[k] @ C[k]
                B1k = B1[k] + B[k] @ Dh[k] @ D21[k]
            YA = Y[j] @ A[k] + Bh[k] @ C[k]
            YB = Y[j] @ B1[k] + Bh[k] @ D21[k]
            XC = X[k] @ C1[k].T
            Z = None
            blk = be.bmat([
                [X[j], I, AX, Ak_, B1k, Z],
                [I, Y[j], Ah[k], YA, YB, Z],
                [AX.T, Ah[k].T, X[k], I, Z, XC],
                [Ak_.T if direct else A[k].T, YA.T, I, Y[k], Z, C1[k].T],
                [B1k.T if direct else B1[k].T, YB.T, Z, Z, g * np.eye(nd), D11[k].T],
                [Z, Z, XC.T, C1[k], D11[k], g * np.eye(p)],
            ])
            be.psd(blk, margin)
        be.minimize(g)
        return X, Y, Ah, Bh, Ch, Dh, g

    def controller(self, be, handles) -> Controller:
        """The controller of a solved :meth:`expr` (N_k = I - Y_k X_k, M_k = I)."""
        X, Y, Ah, Bh, Ch, Dh, _ = handles
        A, B, _, C, _, _, _ = self.data()
        M, N, m, q = self.plant.M, self.plant.N_d, self.plant.m, self.plant.q
        I = np.eye(N)
        Xv = [sym(be.value(x)) for x in X]
        Yv = [sym(be.value(y)) for y in Y]
        Ac, Bc = np.zeros((M, N, N)), np.zeros((M, N, q))
        Cc, Dc = np.zeros((M, m, N)), np.zeros((M, m, q))
        for k in range(M):
            j = (k + 1) % M
            Nj = I - Yv[j] @ Xv[j]          # N_k = I - Y_k X_k, M_k = I
            D = be.value(Dh[k]) if self.direct else np.zeros((m, q))
            Cc[k] = be.value(Ch[k]) - D @ C[k] @ Xv[k]
            Bc[k] = np.linalg.solve(Nj, be.value(Bh[k]) - Yv[j] @ B[k] @ D)
            rhs = (be.value(Ah[k]) - Nj @ Bc[k] @ C[k] @ Xv[k] - Yv[j] @ B[k] @ Cc[k]
                   - Yv[j] @ (A[k] + B[k] @ D @ C[k]) @ Xv[k])
            Ac[k] = np.linalg.solve(Nj, rhs)
            Dc[k] = D
        return Controller(Ac, Bc, Cc, Dc)
