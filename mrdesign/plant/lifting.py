"""Lifting over one period (docs/method.md §9) and the H∞ norm of the lifted LTI system.

The lifted system maps x(0) and the stacked disturbance [d(0); …; d(M-1)] to x(M) and the
stacked output [z(0); …; z(M-1)]. It is LTI with the same l2-induced norm as the periodic
system and involves no LMI, so its H∞ norm (:mod:`mrdesign.plant.hinf`) is an independent
check of the LMI γ.
"""

from __future__ import annotations

import numpy as np

from mrdesign.plant.hinf import hinf_peak_dt, sigma_max_at
from mrdesign.settings import DEFAULTS, Settings


def lift(Ak: np.ndarray, Bk: np.ndarray, Ck: np.ndarray, Dk: np.ndarray):
    """(Φ, Γ, Ψ, Θ) of the periodic system x⁺ = A_k x + B_k d, z = C_k x + D_k d."""
    M, N, nd = Bk.shape
    p = Ck.shape[1]
    Phi = np.eye(N)
    # trans[k] = Φ(k, 0) = A_{k-1} ⋯ A_0 for k = 0..M
    trans = [Phi]
    for k in range(M):
        Phi = Ak[k] @ Phi
        trans.append(Phi)
    Psi = np.zeros((M * p, N))
    Theta = np.zeros((M * p, M * nd))
    # G = the state at time k per unit d(0), ..., d(k-1) (N x k·nd), one product per step
    G = np.zeros((N, 0))
    for k in range(M):
        Psi[k * p:(k + 1) * p] = Ck[k] @ trans[k]
        Theta[k * p:(k + 1) * p, :k * nd] = Ck[k] @ G
        Theta[k * p:(k + 1) * p, k * nd:(k + 1) * nd] = Dk[k]
        G = np.hstack([Ak[k] @ G, Bk[k]])
    return trans[M], G, Psi, Theta


def compress(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray):
    """A system with the same H∞ norm as (A, B, C, D) and fewer inputs and outputs.

    Inputs with a zero column of [B; D] and outputs with a zero row of [C D] are dropped.
    Then, with more outputs than N + inputs, [C D] = Q R (Q with orthonormal columns) and R
    replaces it: G(z)'G(z) is unchanged, so is every singular value. The same on the inputs,
    transposed. A lifted loop has many of both (M·n_d inputs, most of them noise channels
    not read at their step; M·p outputs): `m60-n6`'s lifted system goes from 240 x 360 to
    147 x 159, and the norm's cost falls with it."""
    n = A.shape[0]
    cols = np.any(B, axis=0) | np.any(D, axis=0)
    rows = np.any(C, axis=1) | np.any(D, axis=1)
    B, C, D = B[:, cols], C[rows], D[rows][:, cols]
    m, p = B.shape[1], C.shape[0]
    if p > n + m:
        R = np.linalg.qr(np.hstack([C, D]), mode="r")
        C, D = R[:, :n], R[:, n:]
        p = C.shape[0]
    if m > n + p:
        R = np.linalg.qr(np.vstack([B, D]).T, mode="r")
        B, D = R[:, :n].T, R[:, n:].T
    return A, B, C, D


def lifted_norm(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
                settings: Settings = DEFAULTS) -> float:
    """l2-induced norm of the periodic closed loop via its lifted system (compressed to
    fewer inputs and outputs with the same norm, :func:`compress`)."""
    return lifted_peak(Acl, Bcl, E1k, E2k, settings=settings)[0]


def lifted_peak(Acl, Bcl, E1k, E2k, hint: float | None = None,
                settings: Settings = DEFAULTS) -> tuple[float, float]:
    """(l2-induced norm, the lifted system's peak frequency in rad/period) of the periodic
    closed loop, as :func:`lifted_norm`; ``hint``: a frequency to try first."""
    return hinf_peak_dt(*compress(*lift(Acl, Bcl, E1k, E2k)), hint=hint, settings=settings)


def lifted_gain_at(Acl, Bcl, E1k, E2k, omega: float) -> float:
    """The lifted system's largest singular value at frequency ω (rad/period): a lower bound
    of the l2-induced norm, one complex solve instead of the norm's search (inf when the loop
    is not stable)."""
    A, B, C, D = compress(*lift(Acl, Bcl, E1k, E2k))
    if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf")
    if A.size == 0 or B.shape[1] == 0 or C.shape[0] == 0:
        return hinf_peak_dt(A, B, C, D)[0]
    return sigma_max_at(A, B, C, D, omega)
