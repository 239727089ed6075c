"""Cyclic reformulation (docs/method.md §4, the paper's eqs. 24-45).

The cycled signal of v(k) holds v(k) in block ``k mod M`` of a column of M blocks and zeros
elsewhere. A periodic system (A_k, B_k, C_k, D_k) becomes the LTI system

    Ã: A_k in block (k+1 mod M, k)     B̃: B_k in block (k+1 mod M, k)
    C̃ = ⊕ C_k                          D̃ = ⊕ D_k

with the same l2-induced norm, and ρ(Ã)^M = ρ(Φ). The gains become L̃ (L_k in block (k+1, k),
eq. 37) and F̃ = ⊕ F_k (eq. 38). The paper's closed loop (eqs. 41-42) acts on [x̃; ẽ];
:func:`cyclic_closed_loop` builds it from those pieces, :func:`cyclic` builds the cyclic form
of any periodic system (for the closed loop: on the cycled [x; e], a permutation of the
paper's state).
"""

from __future__ import annotations

import numpy as np

from mrdesign.plant.periodic import DesignPlant


def _shift_blocks(X: np.ndarray) -> np.ndarray:
    """Blocks X_k placed at (k+1 mod M, k)."""
    M, r, c = X.shape
    out = np.zeros((M * r, M * c))
    for k in range(M):
        j = (k + 1) % M
        out[j * r:(j + 1) * r, k * c:(k + 1) * c] = X[k]
    return out


def _diag_blocks(X: np.ndarray) -> np.ndarray:
    M, r, c = X.shape
    out = np.zeros((M * r, M * c))
    for k in range(M):
        out[k * r:(k + 1) * r, k * c:(k + 1) * c] = X[k]
    return out


def cyclic(Ak: np.ndarray, Bk: np.ndarray, Ck: np.ndarray, Dk: np.ndarray):
    """(Ã, B̃, C̃, D̃) of the periodic system x⁺ = A_k x + B_k d, z = C_k x + D_k d."""
    return _shift_blocks(Ak), _shift_blocks(Bk), _diag_blocks(Ck), _diag_blocks(Dk)


def cyclic_gains(F: np.ndarray, L: np.ndarray):
    """(F̃, L̃): F̃ = ⊕ F_k (eq. 38), L̃ with L_k in block (k+1, k) (eq. 37)."""
    return _diag_blocks(F), _shift_blocks(L)


def cyclic_closed_loop(plant: DesignPlant, F: np.ndarray, L: np.ndarray, E1k: np.ndarray,
                       E2k: np.ndarray):
    """The paper's cyclic closed loop on [x̃; ẽ] with d̃ = [d̃v; d̃w] (eqs. 41-42).

    Ã_G = [[Ã - B̃F̃, B̃F̃], [0, Ã - L̃C̃]], B̃_G = [[B̃2, 0], [B̃2, -L̃D̃]],
    C̃_G = [Ẽ11, Ẽ12], D̃_G = [Ẽ21, Ẽ22] (the E blocks split by [x; e] and [dv; dw]).
    Note B̃ F̃ and L̃ C̃ put B_k F_k and L_k C_k in block (k+1, k), as Ã does with A_k.
    """
    N_d, m2 = plant.N_d, plant.m2
    A, B, B2, C, D = (_shift_blocks(plant.Ak), _shift_blocks(plant.Bk),
                      _shift_blocks(plant.B2k), _diag_blocks(plant.Ck), _diag_blocks(plant.Dk))
    Ft, Lt = cyclic_gains(F, L)
    BF = B @ Ft
    LC = Lt @ C
    LD = Lt @ D
    Z = np.zeros_like(A)
    AG = np.block([[A - BF, BF], [Z, A - LC]])
    BG = np.block([[B2, np.zeros((B2.shape[0], LD.shape[1]))], [B2, -LD]])
    E11, E12 = _diag_blocks(E1k[:, :, :N_d]), _diag_blocks(E1k[:, :, N_d:])
    E21, E22 = _diag_blocks(E2k[:, :, :m2]), _diag_blocks(E2k[:, :, m2:])
    return AG, BG, np.hstack([E11, E12]), np.hstack([E21, E22])


def cycle_signal(v: np.ndarray, M: int) -> np.ndarray:
    """The cycled signal of v (steps, r): (steps, M*r) with v(k) in block k mod M."""
    steps, r = v.shape
    out = np.zeros((steps, M * r))
    for k in range(steps):
        b = k % M
        out[k, b * r:(b + 1) * r] = v[k]
    return out


def simulate_lti(A, B, C, D, d: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """Output z(k), k = 0..steps-1, of x⁺ = A x + B d, z = C x + D d."""
    x = np.zeros(A.shape[0]) if x0 is None else x0.copy()
    z = []
    for dk in d:
        z.append(C @ x + D @ dk)
        x = A @ x + B @ dk
    return np.array(z)


def simulate_periodic(Ak, Bk, Ck, Dk, d: np.ndarray, x0: np.ndarray | None = None):
    M = Ak.shape[0]
    x = np.zeros(Ak.shape[1]) if x0 is None else x0.copy()
    z = []
    for k, dk in enumerate(d):
        kk = k % M
        z.append(Ck[kk] @ x + Dk[kk] @ dk)
        x = Ak[kk] @ x + Bk[kk] @ dk
    return np.array(z)
