"""The LMIs of METHOD §5-7 in periodic form, built with cvxpy and solved by Clarabel.

Each LMI has one builder. The two that Algorithm 1 solves at every iteration — the analysis
(A) with the gains as data and Problem 1 with P_k as data — are built once with cvxpy
Parameters and re-solved with new data, so cvxpy canonicalises them only once.

Strict LMIs do not exist in floating point: every ``≺ 0`` is imposed as ``≼ -μ·I`` and every
``P ≻ 0`` as ``P ≽ μ·I``. The analysis and Problem 1 take μ = :data:`MARGIN_REL` · max(1, γ_ref²)
with γ_ref the current estimate of γ: the entries of (A) scale with γ² (and P with it), and the
solver's feasibility error is relative to that scale (about 1e-10 of it with Clarabel), so a
margin relative to γ² keeps the returned certificate strictly feasible in a numpy eigenvalue
check while moving γ by about 1e-6 relative.

Structural zeros: F_k is built as T̂_k' F̂_k, where the rows of T̂_k select the actuators updated
at k and F̂_k is the variable, and L_k as L̂_k Ŝ_k likewise; a row (column) of a channel that is
not active at k is therefore a constant 0 in the problem, and exactly 0.0 in the result.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .errors import SolverError
from .periodic import DesignPlant

#: margin of the strict LMIs relative to γ² (see the module docstring)
MARGIN_REL = 1e-9
#: margin used by the initial-gain LMIs (Theorems 5.2, 5.3), which only need to be well posed
INIT_MARGIN = 1e-6

_SOLVER_OPTIONS = {
    "CLARABEL": {},
    "SCS": {"eps": 1e-9, "max_iters": 200_000},
}


@dataclass(frozen=True)
class SolveInfo:
    """What the solver said about one SDP."""

    what: str
    status: str
    solve_time: float | None


def margin_for(gamma_ref: float) -> float:
    """The margin μ of the strict LMIs for a γ estimate (module docstring)."""
    return MARGIN_REL * max(1.0, float(gamma_ref) ** 2)


def _selector(active: np.ndarray) -> np.ndarray:
    """Rows of the identity for the active entries: (n_active, len(active))."""
    idx = np.flatnonzero(active)
    E = np.zeros((len(idx), len(active)))
    E[np.arange(len(idx)), idx] = 1.0
    return E


def _sym(X):
    return (X + X.T) / 2


def _solve(problem: cp.Problem, what: str, solver: str, allow_inaccurate: bool = False,
           **kwargs) -> SolveInfo:
    opts = dict(_SOLVER_OPTIONS.get(solver, {}))
    opts.update(kwargs)
    try:
        with warnings.catch_warnings():
            # cvxpy warns about inaccurate solutions; the status is handled below instead
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **opts)
    except cp.error.SolverError as exc:
        raise SolverError(what, "solver_error", str(exc).splitlines()[0][:200]) from None
    except cp.error.DPPError as exc:  # pragma: no cover - a programming error
        raise SolverError(what, "dpp_error", str(exc)) from None
    status = problem.status
    ok = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) if allow_inaccurate else (cp.OPTIMAL,)
    if status not in ok:
        raise SolverError(what, status)
    stats = problem.solver_stats
    return SolveInfo(what, status, getattr(stats, "solve_time", None))


def _structured_gains(plant: DesignPlant):
    """cvxpy expressions F_k = T̂_k' F̂_k (m x N_d) and L_k = L̂_k Ŝ_k (N_d x q), and variables."""
    M, N_d, m, q = plant.M, plant.N_d, plant.m, plant.q
    F, L, Fv, Lv = [], [], [], []
    for k in range(M):
        Tsel = _selector(plant.T[k])
        if Tsel.shape[0]:
            v = cp.Variable((Tsel.shape[0], N_d), name=f"F{k}")
            Fv.append(v)
            F.append(Tsel.T @ v)
        else:
            Fv.append(None)
            F.append(cp.Constant(np.zeros((m, N_d))))
        Ssel = _selector(plant.S[k])
        if Ssel.shape[0]:
            v = cp.Variable((N_d, Ssel.shape[0]), name=f"L{k}")
            Lv.append(v)
            L.append(v @ Ssel)
        else:
            Lv.append(None)
            L.append(cp.Constant(np.zeros((N_d, q))))
    return F, L, Fv, Lv


def _expand(values, selectors, rows: bool, shape) -> np.ndarray:
    """Scatter solved F̂_k / L̂_k into zero arrays; inactive entries stay exactly 0.0."""
    out = np.zeros(shape)
    for k, (v, active) in enumerate(zip(values, selectors)):
        if v is None:
            continue
        idx = np.flatnonzero(active)
        if rows:
            out[k][idx, :] = v
        else:
            out[k][:, idx] = v
    return out


# --------------------------------------------------------------------------------------------
# Theorem 5.1, periodic form (A): analysis of given gains


class AnalysisLMI:
    """min γ² s.t. (A) for k = 0..M-1 with the closed loop (Acl_k, Bcl_k) as Parameters."""

    def __init__(self, E1k: np.ndarray, E2k: np.ndarray, solver: str = "CLARABEL"):
        M, p, N = E1k.shape
        nd = E2k.shape[2]
        self.M, self.N, self.nd, self.solver = M, N, nd, solver
        self.Acl = [cp.Parameter((N, N), name=f"Acl{k}") for k in range(M)]
        self.Bcl = [cp.Parameter((N, nd), name=f"Bcl{k}") for k in range(M)]
        self.P = [cp.Variable((N, N), symmetric=True, name=f"P{k}") for k in range(M)]
        self.g = cp.Variable(name="gamma2")
        self.margin = margin = cp.Parameter(nonneg=True, name="margin")
        cons = []
        for k in range(M):
            j = (k + 1) % M
            E1, E2 = E1k[k], E2k[k]
            Pk, Pj = self.P[k], self.P[j]
            PA = Pj @ self.Acl[k]
            PB = Pj @ self.Bcl[k]
            blk = cp.bmat([
                [-Pk + E1.T @ E1, E1.T @ E2, PA.T],
                [E2.T @ E1, E2.T @ E2 - self.g * np.eye(nd), PB.T],
                [PA, PB, -Pj],
            ])
            size = 2 * N + nd
            cons.append(_sym(-blk) >> margin * np.eye(size))
            cons.append(Pk >> margin * np.eye(N))
        self.problem = cp.Problem(cp.Minimize(self.g), cons)

    def solve(self, Acl: np.ndarray, Bcl: np.ndarray, gamma_ref: float | None = None,
              what: str = "analysis LMI (A)"):
        """γ, the P_k stack (M, N, N) and the solver info for the closed loop (Acl, Bcl).

        ``gamma_ref`` sets the margin μ (module docstring); without it the LMI is solved twice,
        the second time with γ_ref = the first γ.
        """
        if gamma_ref is None:
            gamma, _, _ = self.solve(Acl, Bcl, 1.0, what)
            return self.solve(Acl, Bcl, gamma, what)
        self.margin.value = margin_for(gamma_ref)
        for k in range(self.M):
            self.Acl[k].value = Acl[k]
            self.Bcl[k].value = Bcl[k]
        info = _solve(self.problem, what, self.solver)
        P = np.stack([_sym(Pk.value) for Pk in self.P])
        return float(np.sqrt(max(self.g.value, 0.0))), P, info


def analysis_block(P: np.ndarray, k: int, Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray,
                   E2k: np.ndarray, gamma: float) -> np.ndarray:
    """The matrix of (A) at time k in numpy (should be ≺ 0 for a valid certificate)."""
    M = P.shape[0]
    j = (k + 1) % M
    E1, E2 = E1k[k], E2k[k]
    nd = E2.shape[1]
    PA, PB = P[j] @ Acl[k], P[j] @ Bcl[k]
    X = np.block([
        [-P[k] + E1.T @ E1, E1.T @ E2, PA.T],
        [E2.T @ E1, E2.T @ E2 - gamma**2 * np.eye(nd), PB.T],
        [PA, PB, -P[j]],
    ])
    return _sym(X)


# --------------------------------------------------------------------------------------------
# Problem 1 (§7): gains for fixed P_k


class Problem1:
    """Problem 1 (§7): new gains F_k, L_k (structural zeros fixed) for fixed P_k (Parameters).

    With P fixed, the k-th block of (A) involves only F_k, L_k and γ², so the paper's problem
    (minimise the common γ²) has a whole face of optimal gains: only the worst block is pinned
    down. We pick one point of that face deliberately: each block gets its own γ_k² and the sum
    is minimised, so every F_k, L_k is the best for its own block; max_k γ_k² is exactly the
    optimal value of the paper's Problem 1 (``per_block=False`` gives the paper's literal form).
    On the paper's example this reaches a lower γ in the same number of iterations.

    Problem 1 only *proposes* gains: Algorithm 1 re-verifies every proposal with the analysis
    LMI, so its solution status is returned (and recorded), not raised, unless it failed.
    """

    def __init__(self, plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray,
                 solver: str = "CLARABEL", per_block: bool = True):
        M, N_d = plant.M, plant.N_d
        N, nd = 2 * N_d, plant.n_d
        self.plant, self.solver, self.M = plant, solver, M
        self.P = [cp.Parameter((N, N), symmetric=True, name=f"P{k}") for k in range(M)]
        g = [cp.Variable(name=f"gamma2_{k}") for k in range(M)] if per_block \
            else [cp.Variable(name="gamma2")] * M
        self.gk = g
        self.margin = margin = cp.Parameter(nonneg=True, name="margin")
        F, L, self.Fv, self.Lv = _structured_gains(plant)
        Z = np.zeros((N_d, N_d))
        cons = []
        for k in range(M):
            j = (k + 1) % M
            A, B, B2, C, D = plant.Ak[k], plant.Bk[k], plant.B2k[k], plant.Ck[k], plant.Dk[k]
            BF = B @ F[k]
            Acl = cp.bmat([[A - BF, BF], [Z, A - L[k] @ C]])
            Bcl = cp.bmat([[B2, np.zeros((N_d, plant.q2))], [B2, -L[k] @ D]])
            E1, E2 = E1k[k], E2k[k]
            Pk, Pj = self.P[k], self.P[j]
            PA, PB = Pj @ Acl, Pj @ Bcl
            blk = cp.bmat([
                [-Pk + E1.T @ E1, E1.T @ E2, PA.T],
                [E2.T @ E1, E2.T @ E2 - g[k] * np.eye(nd), PB.T],
                [PA, PB, -Pj],
            ])
            cons.append(_sym(-blk) >> margin * np.eye(2 * N + nd))
        objective = cp.sum(g) if per_block else g[0]
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    def solve(self, P: np.ndarray, gamma_ref: float, what: str = "Problem 1",
              **solver_options):
        """Proposed gains F (M, m, N_d), L (M, N_d, q), the bound γ and the solver info.

        ``gamma_ref`` must be the one the analysis that produced P used, so that the old gains
        are feasible. Raises SolverError unless the status is optimal or optimal_inaccurate.
        """
        self.margin.value = margin_for(gamma_ref)
        for k in range(self.M):
            self.P[k].value = _sym(P[k])
        info = _solve(self.problem, what, self.solver, allow_inaccurate=True, **solver_options)
        pl = self.plant
        F = _expand([None if v is None else v.value for v in self.Fv], pl.T, True,
                    (pl.M, pl.m, pl.N_d))
        L = _expand([None if v is None else v.value for v in self.Lv], pl.S, False,
                    (pl.M, pl.N_d, pl.q))
        bound = max(float(gk.value) for gk in self.gk)
        return F, L, float(np.sqrt(max(bound, 0.0))), info


# --------------------------------------------------------------------------------------------
# Initial gains (§6)


def initial_observer(plant: DesignPlant, solver: str = "CLARABEL",
                     margin: float = INIT_MARGIN):
    """Theorem 5.2: L_k = -P_{k+1}^{-1} Y_k S_k. Returns L (M, N_d, q), √γ_L, solver info."""
    M, N_d, q, m2, q2 = plant.M, plant.N_d, plant.q, plant.m2, plant.q2
    P = [cp.Variable((N_d, N_d), symmetric=True, name=f"PL{k}") for k in range(M)]
    gL = cp.Variable(name="gammaL")
    _, Ylist, _, Yv = _structured_gains(plant)  # Y_k has the structure of L_k
    cons = []
    for k in range(M):
        j = (k + 1) % M
        A, B2, C, D = plant.Ak[k], plant.B2k[k], plant.Ck[k], plant.Dk[k]
        Y = Ylist[k]
        PA = P[j] @ A + Y @ C
        blk = cp.bmat([
            [P[j], PA, P[j] @ B2, Y @ D],
            [PA.T, P[k] - np.eye(N_d), np.zeros((N_d, m2)), np.zeros((N_d, q2))],
            [(P[j] @ B2).T, np.zeros((m2, N_d)), gL * np.eye(m2), np.zeros((m2, q2))],
            [(Y @ D).T, np.zeros((q2, N_d)), np.zeros((q2, m2)), gL * np.eye(q2)],
        ])
        cons.append(_sym(blk) >> margin * np.eye(2 * N_d + m2 + q2))
    prob = cp.Problem(cp.Minimize(gL), cons)
    info = _solve(prob, "initial observer LMI (Theorem 5.2)", solver)
    L = np.zeros((M, N_d, q))
    for k in range(M):
        if Yv[k] is None:
            continue
        j = (k + 1) % M
        idx = np.flatnonzero(plant.S[k])
        L[k][:, idx] = -np.linalg.solve(_sym(P[j].value), Yv[k].value)
    return L, float(np.sqrt(max(gL.value, 0.0))), info


def initial_feedback(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray,
                     solver: str = "CLARABEL", margin: float = INIT_MARGIN):
    """Theorem 5.3: F_k = T_k Y_k X_k^{-1}. Returns F (M, m, N_d), √γ_F, solver info."""
    M, N_d, m, m2 = plant.M, plant.N_d, plant.m, plant.m2
    X = [cp.Variable((N_d, N_d), symmetric=True, name=f"X{k}") for k in range(M)]
    gF = cp.Variable(name="gammaF")
    Ylist, _, Yv, _ = _structured_gains(plant)  # Y_k has the structure of F_k
    cons = []
    for k in range(M):
        j = (k + 1) % M
        A, B, B2 = plant.Ak[k], plant.Bk[k], plant.B2k[k]
        E11 = E1k[k][:, :N_d]
        E21 = E2k[k][:, :m2]
        p = E11.shape[0]
        AXBY = A @ X[k] - B @ Ylist[k]
        blk = cp.bmat([
            [X[k], AXBY.T, X[k] @ E11.T],
            [AXBY, X[j] - B2 @ B2.T, -B2 @ E21.T],
            [E11 @ X[k], -E21 @ B2.T, gF * np.eye(p) - E21 @ E21.T],
        ])
        cons.append(_sym(blk) >> margin * np.eye(2 * N_d + p))
    prob = cp.Problem(cp.Minimize(gF), cons)
    info = _solve(prob, "initial feedback LMI (Theorem 5.3)", solver)
    F = np.zeros((M, m, N_d))
    for k in range(M):
        if Yv[k] is None:
            continue
        idx = np.flatnonzero(plant.T[k])
        # F̂_k = Ŷ_k X_k^{-1}  ⇔  X_k F̂_k' = Ŷ_k'  (X_k symmetric)
        F[k][idx, :] = np.linalg.solve(_sym(X[k].value), Yv[k].value.T).T
    return F, float(np.sqrt(max(gF.value, 0.0))), info
