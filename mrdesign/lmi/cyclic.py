"""The paper's dense cyclic forms as problem data: Theorem 5.1 (iii) with one full P̃, and
Problem 1 (eq. 51) with that P̃ fixed (docs/method.md §4, §5, §7)."""

from __future__ import annotations

import numpy as np

from mrdesign.lmi.blocks import block_A, block_unreduced, gain_expr, gain_vars
from mrdesign.plant.cyclic import cyclic_closed_loop
from mrdesign.plant.periodic import DesignPlant


def cyclic_analysis_expr(be, AG: np.ndarray, BG: np.ndarray, CG: np.ndarray, DG: np.ndarray,
                         mu: float):
    """min γ² s.t. [[Ã'P̃Ã - P̃ + C̃'C̃, Ã'P̃B̃ + C̃'D̃], [·, B̃'P̃B̃ + D̃'D̃ - γ²I]] ≼ -μI,
    P̃ ≽ μI added to ``be``. Returns the handles (P̃, γ²)."""
    n = AG.shape[0]
    P = be.sym_var(n)
    g = be.scalar_var()
    be.psd(-block_unreduced(be, P, P, AG, BG, CG, DG, g), mu)
    be.psd(P, mu)
    be.minimize(g)
    return P, g


def cyclic_problem1_expr(be, plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray,
                         P: np.ndarray, mu: float):
    """Problem 1 in cyclic form added to ``be``: for the fixed full P̃ (on the paper's [x̃; ẽ]
    state), minimise γ² over the structured F_k, L_k. Returns the handles (F̂, L̂, γ²)."""
    M, N_d, m, q = plant.M, plant.N_d, plant.m, plant.q
    m2, q2 = plant.m2, plant.q2
    Fv = gain_vars(be, plant.T, N_d, rows=True)
    Lv = gain_vars(be, plant.S, N_d, rows=False)
    g = be.scalar_var()
    Fk = [gain_expr(Fv[k], plant.T[k], True, (m, N_d)) for k in range(M)]
    Lk = [gain_expr(Lv[k], plant.S[k], False, (N_d, q)) for k in range(M)]
    # the constant part (gains zero) and the gain-dependent blocks, all in the paper's layout
    AG0, BG, CG, DG = cyclic_closed_loop(plant, np.zeros((M, m, N_d)), np.zeros((M, N_d, q)),
                                         E1k, E2k)
    nx = M * N_d

    def grid(rows, cols):
        return [[None] * cols for _ in range(rows)]

    # B̃F̃ and L̃C̃, L̃D̃ have B_k F_k, L_k C_k, L_k D_k in block (k+1, k)
    BF, LC, LD = grid(M, M), grid(M, M), grid(M, M)
    for k in range(M):
        j = (k + 1) % M
        BF[j][k] = plant.Bk[k] @ Fk[k]
        LC[j][k] = Lk[k] @ plant.Ck[k]
        LD[j][k] = Lk[k] @ plant.Dk[k]
    for blocks, rows, cols in ((BF, N_d, N_d), (LC, N_d, N_d), (LD, N_d, q2)):
        for k in range(M):  # bmat needs a size in every row and column
            if blocks[k][k] is None:
                blocks[k][k] = np.zeros((rows, cols))
    BFt, LCt, LDt = be.bmat(BF), be.bmat(LC), be.bmat(LD)
    Zx = np.zeros((nx, nx))
    AG = be.bmat([[-BFt, BFt], [Zx, -LCt]]) + AG0
    BGv = be.bmat([[np.zeros((nx, M * m2)), np.zeros((nx, M * q2))],
                   [np.zeros((nx, M * m2)), -LDt]]) + BG
    nd = BG.shape[1]
    be.psd(-block_A(be, P, P, P @ AG, P @ BGv, CG, DG, g, nd), mu)
    be.minimize(g)
    return Fv, Lv, g
