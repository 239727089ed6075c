"""Problem 1 (eq. 51) as problem data: for fixed P_k, the blocks of (A) affine in the structured
gains F_k, L_k."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.linalg.sparse import CSC
from mrdesign.lmi.blocks import block_A, gain_expr, margin_for, svec_order
from mrdesign.plant.periodic import DesignPlant


@dataclass(frozen=True)
class Problem1:
    """Problem 1 (eq. 51) for a fixed analysis P: new gains F_k, L_k (structural zeros
    fixed) that minimise γ² subject to (A) with P_k fixed. ``gamma_ref`` is the γ of the
    analysis that gave P (it sets the margin μ, so that the old gains ``F_old``, ``L_old``
    are feasible)."""

    plant: DesignPlant
    E1k: np.ndarray
    E2k: np.ndarray
    P: np.ndarray
    gamma_ref: float
    F_old: np.ndarray | None = None
    L_old: np.ndarray | None = None

    def mu(self, margin_rel: float) -> float:
        """The margin μ of its LMIs (:func:`mrdesign.lmi.blocks.margin_for`)."""
        return margin_for(self.gamma_ref, margin_rel)

    @property
    def has_old_gains(self) -> bool:
        return self.F_old is not None and self.L_old is not None

    def active(self) -> list[int]:
        """The blocks with a gain to choose (an actuator updated or a sensor read at k)."""
        return [k for k in range(self.plant.M) if self.plant.T[k].any() or self.plant.S[k].any()]

    def expr_block(self, be, k: int, mu: float, g):
        """Adds block k to ``be`` (an expression backend) with new variables F̂_k, L̂_k;
        returns them."""
        plant, E1k, E2k, P = self.plant, self.E1k, self.E2k, self.P
        M, N_d, m, q, nd = plant.M, plant.N_d, plant.m, plant.q, plant.n_d
        j = (k + 1) % M
        A, B, B2, C, D = plant.Ak[k], plant.Bk[k], plant.B2k[k], plant.Ck[k], plant.Dk[k]
        rT, rS = int(plant.T[k].sum()), int(plant.S[k].sum())
        Fv = be.var((rT, N_d)) if rT else None
        Lv = be.var((N_d, rS)) if rS else None
        Fk = gain_expr(Fv, plant.T[k], True, (m, N_d))
        Lk = gain_expr(Lv, plant.S[k], False, (N_d, q))
        Pj = P[j]
        BF = B @ Fk
        Z = np.zeros((N_d, N_d))
        Acl = be.bmat([[A - BF, BF], [Z, A - Lk @ C]])  # affine in F_k, L_k
        Bcl = be.bmat([[B2, np.zeros((N_d, plant.q2))], [B2, -(Lk @ D)]])
        PA, PB = Pj @ Acl, Pj @ Bcl
        be.psd(-block_A(be, P[k], Pj, PA, PB, E1k[k], E2k[k], g, nd), mu)
        return Fv, Lv

    def conic_block(self, k: int, mu: float):
        """Block k of Problem 1 as Clarabel data (q, A, b, [size]) with the variables of
        :meth:`expr_block` after a leading γ_k²: γ_k², F̂_k (row-major), L̂_k (row-major);
        assembled from the outer products of :meth:`parts`."""
        X0, PU, Zv = self.parts(k, mu)
        n2, nd = 2 * self.plant.N_d, self.plant.n_d
        o = n2 + nd
        size = o + n2
        # -(A) has -[[0, z (P_j u)'], [(P_j u) z', 0]]; its svec lives in the upper-right block
        rows_s, cols_s, sc_s = svec_order(size)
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

    def parts(self, k: int, mu: float):
        """Block k of Problem 1 in structured form: the slack -(A) - μI is
        X0 + γ_k² Jγ - Σ_i θ_i (b_i a_i' + a_i b_i') with a_i = [0; P_j u_i], b_i = [z_i; 0].
        Returns (X0 (size, size), PU (nvar, 2N): the P_j u_i, Zv (nvar, 2N + n_d): the z_i).

        The gains enter (A) only through P_j Acl and P_j Bcl, and each entry of F̂_k or L̂_k
        (row-major, F̂ first) contributes a rank-one term (P_j u) z' there (u, z from the plant's
        columns and rows: :func:`problem1_uz`)."""
        U, Zv = problem1_uz(self.plant, k)
        PU = U @ self.P[(k + 1) % self.plant.M].T                # (nvar, 2N): P_j u
        return self.x0([k], mu)[0], PU, Zv

    def x0(self, ks, mu: float) -> np.ndarray:
        """The constant parts X0 of Problem 1's blocks ``ks``, stacked (len(ks), size, size):
        the slack -(A) - μI at F = L = 0, γ = 0 (filled block by block: np.block is slow)."""
        plant, E1k, E2k, P = self.plant, self.E1k, self.E2k, self.P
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


def problem1_uz(plant: DesignPlant, k: int):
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


class Problem1Structure:
    """What the barrier's batch of Problem 1 blocks ``ks`` needs that does not depend on P
    (the u and z of every gain entry, padded to the largest block; where each block's
    variables sit in F and L): built once per Algorithm 1 run, not once per iteration."""

    def __init__(self, plant: DesignPlant, ks):
        N = plant.N_d
        n2, o = 2 * N, 2 * N + plant.n_d
        self.ks = np.asarray(ks, dtype=int)
        uz = [problem1_uz(plant, k) for k in ks]
        self.nmax = nmax = max(U.shape[0] for U, _ in uz)
        B = len(ks)
        self.U = np.zeros((B, nmax, n2))
        self.b = np.zeros((B, nmax, o + n2))
        self.active = np.zeros((B, nmax), dtype=bool)
        # positions of each block's variables in [F.ravel(), L.ravel()] (F (M, m, N),
        # L (M, N, q)), F̂_k's rows ta and L̂_k's columns sa, row-major as in problem1_uz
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
