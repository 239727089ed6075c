"""A periodic controller of the plant's order written as an observer-based one (docs/method.md §10).

The controller x_c(k+1) = Ac_k x_c + Bc_k y, u = Cc_k x_c is observer-based in the estimate
x̂_k = S_k x_c, with

    F_k = -Cc_k S_k⁻¹,    L_k = S_{k+1} Bc_k,

exactly when the estimation error x - S_k x_c evolves on its own, that is when S solves the
periodic non-symmetric Riccati equation

    R_k(S) = S_{k+1} Ac_k - A_k S_k - B_k Cc_k + S_{k+1} Bc_k C_k S_k = 0

(Alazard & Apkarian, "Exact observer-based structures for arbitrary compensators", 1999, in
periodic form). Its solutions are the left invariant subspaces [I, -S_k] of the periodic closed
loop on [x; x_c] of dimension N_d, one per choice of N_d of its 2 N_d modes that is closed under
conjugation (those modes become A - LC's, the others A - BF's). :func:`observer_form` picks the
modes whose left eigenvectors of the monodromy lie nearest to a reference S (the bound's
storage-minimising estimate) and polishes the subspace by Newton's method on R.
"""

from __future__ import annotations

import numpy as np

from mrdesign.settings import DEFAULTS, Settings


def riccati_residual(A, B, C, Ac, Bc, Cc, S) -> np.ndarray:
    """R_k(S) of the module docstring, stacked over k."""
    nxt = (np.arange(A.shape[0]) + 1) % A.shape[0]
    Sn = S[nxt]
    return Sn @ Ac - A @ S - B @ Cc + Sn @ Bc @ C @ S


def _newton(A, B, C, Ac, Bc, Cc, S, steps: int, rtol: float):
    """S after at most ``steps`` Newton steps on R (dense Jacobian over all k), and whether
    ‖R‖ ended within ``rtol`` of max(1, ‖S‖)."""
    M, N, _ = S.shape
    nxt = (np.arange(M) + 1) % M
    eye, n2 = np.eye(N), N * N
    for _ in range(steps + 1):
        R = riccati_residual(A, B, C, Ac, Bc, Cc, S)
        if not np.all(np.isfinite(R)):
            return S, False
        if np.linalg.norm(R) <= rtol * max(1.0, float(np.linalg.norm(S))):
            return S, True
        # dR_k = dS_{k+1} (Ac_k + Bc_k C_k S_k) + (S_{k+1} Bc_k C_k - A_k) dS_k, with
        # vec(X dS Y) = (Y' ⊗ X) vec(dS) (column-major vec)
        J = np.zeros((M * n2, M * n2))
        for k in range(M):
            j = nxt[k]
            rows = slice(k * n2, (k + 1) * n2)
            J[rows, j * n2:(j + 1) * n2] += np.kron((Ac[k] + Bc[k] @ C[k] @ S[k]).T, eye)
            J[rows, k * n2:(k + 1) * n2] += np.kron(eye, S[j] @ Bc[k] @ C[k] - A[k])
        rhs = -np.concatenate([Rk.reshape(-1, order="F") for Rk in R])
        try:
            d = np.linalg.solve(J, rhs)
        except np.linalg.LinAlgError:
            return S, False
        S = S + d.reshape(M, N, N).transpose(0, 2, 1)        # back from column-major vec
    return S, False


def _invariant(Acl: np.ndarray, S_ref: np.ndarray) -> np.ndarray | None:
    """S from the left invariant subspace of the loop's monodromy (N_d modes, closed under
    conjugation, whose left eigenvectors lie nearest the rows of [I, -S_ref,0]), carried to
    every k by W_k = span(W_{k+1} Acl_k); None when [I, -S] does not exist."""
    M, n2, _ = Acl.shape
    N = n2 // 2
    Phi = np.eye(n2)
    for A in Acl:
        Phi = A @ Phi
    w, V = np.linalg.eig(Phi.T)                  # columns: left eigenvectors of Φ
    Q, _ = np.linalg.qr(np.hstack([np.eye(N), -S_ref[0]]).T)
    far = np.linalg.norm(V - Q @ (Q.T @ V), axis=0) / np.linalg.norm(V, axis=0)
    # groups: a real mode, or a complex pair (LAPACK returns the pair adjacent)
    groups, i = [], 0
    while i < len(w):
        pair = w[i].imag != 0 and i + 1 < len(w)
        groups.append([i, i + 1] if pair else [i])
        i += 2 if pair else 1
    chosen: list[int] = []
    for g in sorted(groups, key=lambda g: far[g[0]]):
        if len(chosen) + len(g) <= N:
            chosen += g
    if len(chosen) != N:
        return None
    basis = []
    for g in groups:
        if g[0] in chosen:
            v = V[:, g[0]]
            basis += [v.real, v.imag] if len(g) == 2 else [v.real]
    W = np.linalg.qr(np.array(basis).T)[0].T     # N x 2N, orthonormal rows
    Ws = [W] * M
    for k in range(M - 1, 0, -1):                # W_M = W_0, then W_k = span(W_{k+1} Acl_k)
        Ws[k] = np.linalg.qr((Ws[(k + 1) % M] @ Acl[k]).T)[0].T
    S = np.zeros((M, N, N))
    for k, Wk in enumerate(Ws):
        try:
            S[k] = -np.linalg.solve(Wk[:, :N], Wk[:, N:])
        except np.linalg.LinAlgError:
            return None
    return S


def observer_form(A, B, C, Ac, Bc, Cc, S_ref: np.ndarray, settings: Settings = DEFAULTS):
    """(S, exact): an S of the module docstring and whether it solves R = 0 to
    ``settings.observer_form_rtol``; S_ref itself (exact False) when none is found. A, B, C
    the design plant's A_k, B_k, C_k (stacked), Ac, Bc, Cc the controller's, S_ref the
    reference estimate. Newton's method runs when the Jacobian has at most
    ``settings.observer_form_max_unknowns`` unknowns (M N_d²)."""
    M, N, _ = A.shape
    steps, rtol = settings.observer_form_newton, settings.observer_form_rtol
    polish = M * N * N <= settings.observer_form_max_unknowns
    top = np.concatenate([A, B @ Cc], axis=2)
    bot = np.concatenate([Bc @ C, Ac], axis=2)
    Acl = np.concatenate([top, bot], axis=1)
    candidates = []
    S1 = _invariant(Acl, S_ref)
    if S1 is not None:
        candidates.append(S1)
    candidates.append(S_ref)
    for S in candidates:
        if polish:
            S, ok = _newton(A, B, C, Ac, Bc, Cc, S, steps, rtol)
        else:
            R = riccati_residual(A, B, C, Ac, Bc, Cc, S)
            ok = bool(np.linalg.norm(R) <= rtol * max(1.0, float(np.linalg.norm(S))))
        if ok:
            return S, True
    return S_ref, False
