"""The periodic bounded-real Riccati equation of a stable closed loop at a level γ above its
l2-induced norm:

    P_k = A_k'P_{k+1}A_k + C_k'C_k + S_k R_k⁻¹ S_k',    P_M = P_0,
    S_k = A_k'P_{k+1}B_k + C_k'D_k,    R_k = γ²I - B_k'P_{k+1}B_k - D_k'D_k ≻ 0

(A_k, B_k, C_k, D_k) = (Acl_k, Bcl_k, E1_k, E2_k). Its stabilising solution makes every block
of the analysis LMI (A) at γ positive semidefinite and singular (the Schur complement of R_k
is the equation), so it lies on the boundary of the LMI's set at γ. That is the wrong P for
Problem 1, which needs a central one, but a good *shape*: the analysis in its congruence
coordinates (:func:`mrdesign.methods.analysis.analysis_lmi`, the "Riccati-scaled" form) is
well-conditioned where a loop's P spans many decades.

P_0 is the stabilising solution of the lifted system's Riccati equation (lifting,
:mod:`mrdesign.plant.lifting`: the same γ-level, one LTI equation), solved by scipy's
``solve_discrete_are`` with the indefinite weight Θ'Θ - γ²I; the others follow by the
recursion above from P_M = P_0.
"""

from __future__ import annotations

import numpy as np

from mrdesign.plant.lifting import compress, lift
from mrdesign.linalg.blas import scipy_linalg


def periodic_riccati(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
                     gamma: float) -> np.ndarray:
    """The stabilising solution P (M, N, N) of the equation in the module docstring at γ.
    Raises ``np.linalg.LinAlgError`` when there is none (γ at or below the norm, or a loop
    that is not stable) or R_k is not positive definite."""
    M, N, _ = Acl.shape
    g2 = float(gamma) ** 2
    # the lifted system with its inputs and outputs compressed (the same C'C, C'D, D'D and
    # the same B up to an orthogonal map of the inputs: the same solution)
    A, B, C, D = compress(*lift(Acl, Bcl, E1k, E2k))
    m = B.shape[1]
    try:
        X = scipy_linalg().solve_discrete_are(A, B, C.T @ C, D.T @ D - g2 * np.eye(m),
                                              s=C.T @ D)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise np.linalg.LinAlgError(f"no stabilising solution at γ = {gamma:g}: {exc}") from None
    X = (X + X.T) / 2
    # the bounded-real lemma: γ is above the norm iff the stabilising X is positive
    # semidefinite with γ²I - Γ'XΓ - Θ'Θ positive definite (raises otherwise)
    np.linalg.cholesky(g2 * np.eye(m) - B.T @ X @ B - D.T @ D)
    ev = np.linalg.eigvalsh(X)
    if ev[0] < -1e-9 * max(1.0, abs(ev[-1])):
        raise np.linalg.LinAlgError(f"γ = {gamma:g} is not above the norm (X is indefinite)")
    P = np.empty((M, N, N))
    P[0] = Pn = X
    for k in range(M - 1, 0, -1):
        Pk = _step(Acl[k], Bcl[k], E1k[k], E2k[k], Pn, g2)
        P[k] = Pn = Pk
    if not np.all(np.isfinite(P)):
        raise np.linalg.LinAlgError("the recursion overflowed")
    return P


def _step(A, B, C, D, Pn, g2: float) -> np.ndarray:
    """P_k from P_{k+1} (the recursion of the module docstring), symmetrised; LinAlgError when
    R_k is not positive definite."""
    R = g2 * np.eye(B.shape[1]) - B.T @ Pn @ B - D.T @ D
    S = A.T @ Pn @ B + C.T @ D
    L = np.linalg.cholesky((R + R.T) / 2)
    Y = np.linalg.solve(L, S.T)
    Pk = A.T @ Pn @ A + C.T @ C + Y.T @ Y
    return (Pk + Pk.T) / 2


def residual(Acl, Bcl, E1k, E2k, P: np.ndarray, gamma: float) -> float:
    """max_k ‖P_k - (right-hand side at P_{k+1})‖ / max(1, ‖P_k‖), P_M = P_0: how well P
    solves the equation (P_0 is not made by the recursion, so k = 0 checks the lifted
    solution against it)."""
    M = Acl.shape[0]
    g2 = float(gamma) ** 2
    out = 0.0
    for k in range(M):
        Pk = _step(Acl[k], Bcl[k], E1k[k], E2k[k], P[(k + 1) % M], g2)
        out = max(out, float(np.linalg.norm(P[k] - Pk) / max(1.0, np.linalg.norm(P[k]))))
    return out
