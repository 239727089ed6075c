"""The decay-rate requirement ``design.max_rho``: ρ(Φ) < r for the closed loop's monodromy
matrix Φ, as an LMI that Problem 1 can carry beside (A).

With ρ0 = r^(1/M), ρ(Φ) < r holds exactly when some Q_k ≻ 0 (M-periodic) satisfies

    ρ0² Q_k - Acl_k' Q_{k+1} Acl_k ≻ 0,   k = 0 .. M-1,

the periodic Lyapunov inequality of the loop scaled by 1/ρ0 per step. For the current gains
Q is the solution of Q_k = (Acl_k/ρ0)' Q_{k+1} (Acl_k/ρ0) + I (:meth:`DecayLMI.certificate`),
which leaves the margin ρ0² I. With Q fixed, the Schur complement form

    [[ρ0² Q_k, -Acl_k' Q_{k+1}], [-Q_{k+1} Acl_k, Q_{k+1}]] ≻ 0

is affine in the gains, each free entry of F̂_k, L̂_k entering Acl_k as a rank-one term u z'
(:func:`mrdesign.lmi.problem1.problem1_uz`): the same structure as Problem 1's block, so
Problem 1's barrier method solves it beside (A) (:func:`mrdesign.solvers.barrier.stacked_blocks`).
The slack is laid out as (A)'s, of size 4N_d + n_d, the n_d rows of the noise an identity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.linalg.sparse import CSC
from mrdesign.lmi.blocks import svec_order
from mrdesign.plant.periodic import DesignPlant, monodromy, spectral_radius


@dataclass(frozen=True)
class DecayLMI:
    """ρ(Φ) < ρ0^M for the loops of ``plant`` (the design plant, in Problem 1's coordinates)."""

    plant: DesignPlant
    rho0: float

    @property
    def r(self) -> float:
        return self.rho0 ** self.plant.M

    def met(self, Acl: np.ndarray) -> bool:
        """Whether the loop's ρ(Φ) is below r (numpy eigenvalues of its monodromy matrix)."""
        return spectral_radius(monodromy(Acl)) < self.r

    def certificate(self, Acl: np.ndarray) -> np.ndarray | None:
        """Q_k = (Acl_k/ρ0)' Q_{k+1} (Acl_k/ρ0) + I, or None when ρ(Φ) ≥ r."""
        from mrdesign.plant.lyapunov import periodic_lyapunov

        if not self.met(Acl):
            return None
        Q = periodic_lyapunov(Acl / self.rho0)
        return Q if np.all(np.isfinite(Q)) else None

    def barrier_blocks(self, structure, Q: np.ndarray):
        """The slacks of blocks ``structure.ks`` (a :class:`Problem1Structure`) in the
        barrier's form S0 - Σ θ_i (a_i b_i' + b_i a_i'): (S0, a, b), no γ² in them."""
        plant, N = self.plant, self.plant.N_d
        n2, o = 2 * N, 2 * N + plant.n_d
        size = o + n2
        ks = structure.ks
        Qk, Qj = Q[ks], Q[(ks + 1) % plant.M]
        Acl0 = np.zeros((len(ks), n2, n2))
        Acl0[:, :N, :N] = plant.Ak[ks]
        Acl0[:, N:, N:] = plant.Ak[ks]
        S0 = np.zeros((len(ks), size, size))
        S0[:, :n2, :n2] = self.rho0 ** 2 * Qk
        S0[:, n2:o, n2:o] = np.eye(o - n2)
        S0[:, o:, o:] = Qj
        S0[:, o:, :n2] = -Qj @ Acl0
        S0[:, :n2, o:] = np.swapaxes(S0[:, o:, :n2], 1, 2)
        a = np.zeros_like(structure.b)
        a[:, :, o:] = structure.U @ np.swapaxes(Qj, 1, 2)            # Q_j u_i
        b = structure.b.copy()
        b[:, :, n2:] = 0.0                                           # z's Acl part only
        return S0, a, b


def conic_slack(S0: np.ndarray, a: np.ndarray, b: np.ndarray, nvar: int,
                gamma_rows: slice | None = None):
    """One block's slack S0 + γ² J - Σ θ_i (a_i b_i' + b_i a_i') ⪰ 0 as Clarabel data in the
    variables (γ², θ_1 .. θ_nvar) of :meth:`Problem1.conic_block`: (A, b, [size]) with
    b - A x in the PSD cone (svec); ``gamma_rows`` the rows of J (None: no γ²)."""
    size = S0.shape[0]
    rows_s, cols_s, sc = svec_order(size)
    cols = np.zeros((len(rows_s), 1 + nvar))
    if gamma_rows is not None:
        J = np.zeros((size, size))
        J[gamma_rows, gamma_rows] = np.eye(gamma_rows.stop - gamma_rows.start)
        cols[:, 0] = -J[rows_s, cols_s] * sc
    T = np.einsum("ip,iq->ipq", a[:nvar], b[:nvar])
    T = T + np.swapaxes(T, 1, 2)
    cols[:, 1:] = (T[:, rows_s, cols_s] * sc).T
    r, c = np.nonzero(cols)
    return CSC.from_coo(r, c, cols[r, c], cols.shape), S0[rows_s, cols_s] * sc, [size]
