"""Internal state scaling: results that do not depend on the units of the states.

A plant whose states are in very different units (x' = T x, T = diag(1e-3, 1, 1e3)) has the
same γ as the original, but its LMIs are badly scaled: entries of A_k, B_k, C_k and of P_k
span many orders of magnitude and interior-point solvers end in numerical errors. So
``synthesize`` and ``bound`` solve in balanced state coordinates x = D x_b, D diagonal:

    A_b = D⁻¹ A_k D,  B_b = D⁻¹ B_k,  B2_b = D⁻¹ B2_k,  C_b = C_k D,  E1_b = E1_k diag(D, D)

(the observer error e = x - x̂ transforms like x; z and the noise inputs are unchanged, so every
γ is the same), and map the gains back: F_k = F_b D⁻¹, L_k = D L_b.

D balances the pattern matrix G = [[Σ_k |A_k|, b], [c, 0]], b the row sums of |[B_k B2_k]|
and c the column sums of |[C_k; E1_k]|: the states against each other and against their
inputs and outputs (:func:`balance`, computed to machine precision). Because the balanced
form of G is unique, a plant given in other state units, x' = T x, is solved in the *same*
coordinates: the initial gains of Theorems 5.2 and 5.3 (which weight the states with I and so
are not unit-free by themselves), every iterate and the final γ are those of the original
plant up to solver tolerance.

The checks (``verify``, ``analyze``) use :func:`loop_scaling` instead: powers of 2, so the
scaled loop is an *exact* similarity of the given one and a certificate found there is a proof
for it; a loop whose scales agree within ``settings.numerics.scaling_threshold`` is left as it is.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mrdesign.plant.periodic import DesignPlant
from mrdesign.settings import DEFAULTS, Settings

def strongly_connected(adj: np.ndarray) -> bool:
    """Whether the directed graph with adjacency ``adj`` (n x n, bool) is strongly connected:
    every node reaches every other (transitive closure by repeated squaring; these graphs
    have a few dozen nodes, too few to be worth importing scipy.sparse.csgraph)."""
    n = adj.shape[0]
    R = (np.asarray(adj, dtype=bool) | np.eye(n, dtype=bool)).astype(float)
    for _ in range(max(1, int(np.ceil(np.log2(max(n, 2)))))):
        R = ((R @ R) > 0).astype(float)
    return bool(R.all())


def balance(G: np.ndarray) -> np.ndarray:
    """Positive d (d[-1] = 1) that balances a non-negative G: D⁻¹ G D, D = diag(d), has equal
    row and column sums (off the diagonal).

    It is the minimiser of the convex f(u) = Σ_ij G_ij exp(u_i - u_j), d = exp(-u), found by
    Newton's method to machine precision, so it is a function of G's *balanced form* only:
    for G' = T G T⁻¹ (T positive diagonal) it returns T d up to rounding. A tiny ridge term
    keeps f strictly convex (and D moderate) when G's graph is not strongly connected; then the
    invariance is only approximate.
    """
    G = np.array(G, dtype=float)
    np.fill_diagonal(G, 0.0)
    n = G.shape[0]
    if n < 2 or not np.any(G) or not np.all(np.isfinite(G)):
        return np.ones(n)
    G = G / G.max()
    # a ridge only where it is needed: it would pull u towards 0 and spoil the invariance
    ridge = 0.0 if strongly_connected(G > 0) else 1e-3
    u = np.zeros(n - 1)                     # u_{n-1} = 0 fixes the free common factor

    def parts(u):
        uu = np.append(u, 0.0)
        W = G * np.exp(uu[:, None] - uu[None, :])
        f = W.sum() + ridge * (u @ u)
        g = (W.sum(axis=1) - W.sum(axis=0))[:-1] + 2 * ridge * u
        S = W + W.T
        H = (np.diag(S.sum(axis=1)) - S)[:-1, :-1] + 2 * ridge * np.eye(n - 1)
        return f, g, H

    f, g, H = parts(u)
    for _ in range(200):
        step = np.linalg.solve(H, -g)
        t = 1.0
        while True:
            fn, gn, Hn = parts(u + t * step)
            if fn <= f + 1e-4 * t * (g @ step) or t < 1e-12:
                break
            t /= 2
        u, f, g, H = u + t * step, fn, gn, Hn
        if np.max(np.abs(t * step)) < 1e-13:
            break
    return np.exp(-np.append(u, 0.0))


def plant_scaling(plant: DesignPlant, E1k: np.ndarray) -> np.ndarray:
    """The diagonal D (as a vector of N_d positive numbers) of the module docstring."""
    N = plant.N_d
    G = np.zeros((N + 1, N + 1))
    G[:N, :N] = np.abs(plant.Ak).sum(axis=0)
    G[:N, N] = np.abs(np.concatenate([plant.Bk, plant.B2k], axis=2)).sum(axis=(0, 2))
    G[N, :N] = (np.abs(plant.Ck).sum(axis=(0, 1))
                + (np.abs(E1k[:, :, :N]) + np.abs(E1k[:, :, N:])).sum(axis=(0, 1)))
    return balance(G)[:N]


def scale_plant(plant: DesignPlant, E1k: np.ndarray, d: np.ndarray):
    """(plant_b, E1k_b) in the coordinates x = D x_b."""
    di = 1.0 / d
    scaled = dataclasses.replace(
        plant, Ak=di[:, None] * plant.Ak * d[None, :], Bk=di[:, None] * plant.Bk,
        B2k=di[:, None] * plant.B2k, Ck=plant.Ck * d[None, :])
    return scaled, E1k * np.concatenate([d, d])[None, :]


def unscale_gains(F_b: np.ndarray, L_b: np.ndarray, d: np.ndarray):
    """F_k = F_b D⁻¹, L_k = D L_b."""
    return F_b / d[None, None, :], d[None, :, None] * L_b


def unscale_lyapunov(P_b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """P = D⁻¹ P_b D⁻¹ for a loop state ξ = D ξ_b (V = ξ_b' P_b ξ_b = ξ' P ξ), for one P or
    a stack P_k. For a plant scaling d: ``np.tile(d, 2)`` for the periodic loop on [x; e],
    ``np.tile(d, 2 * M)`` for the cyclic one on [x̃; ẽ]."""
    di = 1.0 / d
    return P_b * np.multiply.outer(di, di)


def loop_scaling(Acl: np.ndarray, Bcl: np.ndarray, Ccl: np.ndarray,
                 settings: Settings = DEFAULTS) -> np.ndarray:
    """Powers of 2 d for the state of a periodic loop (Acl_k, Bcl_k, Ccl_k); all ones when
    the balanced scales agree within ``settings.numerics.scaling_threshold``."""
    N = Acl.shape[1]
    G = np.zeros((N + 1, N + 1))
    G[:N, :N] = np.abs(Acl).sum(axis=0)
    G[:N, N] = np.abs(Bcl).sum(axis=(0, 2))
    G[N, :N] = np.abs(Ccl).sum(axis=(0, 1))
    d = 2.0 ** np.round(np.log2(balance(G)[:N]))
    if d.max() / d.min() <= settings.numerics.scaling_threshold:
        return np.ones(N)
    return d / 2.0 ** np.round(np.log2(np.sqrt(d.max() * d.min())))


def scale_loop(Acl, Bcl, Ccl, d: np.ndarray):
    """The loop in coordinates ξ = D ξ_b."""
    di = 1.0 / d
    return di[:, None] * Acl * d[None, :], di[:, None] * Bcl, Ccl * d[None, :]


def decay_factor(max_rho: float | None, M: int) -> float:
    """ρ0 = r^(1/M) for a requirement ρ(Φ) < r over a period of M steps; 1 without one."""
    return 1.0 if max_rho is None else float(max_rho) ** (1.0 / M)


def decay_scaled(plant: DesignPlant, rho0: float) -> DesignPlant:
    """The plant with its dynamics and inputs divided by ρ0 each step (A_k, B_k, B2_k over ρ0):
    gains (F, L/ρ0) that stabilise it give the true plant a loop with ρ(Φ) < ρ0^M (its
    monodromy matrix is the true one's over ρ0^M). The initial gains under
    ``design.max_rho`` are Theorems 5.2 and 5.3 of this plant."""
    if rho0 == 1.0:
        return plant
    return dataclasses.replace(plant, Ak=plant.Ak / rho0, Bk=plant.Bk / rho0,
                               B2k=plant.B2k / rho0)
