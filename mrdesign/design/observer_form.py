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
conjugation (those modes become A - LC's, the others A - BF's). Every choice gives the same
closed loop, but not equally well-conditioned gains: :func:`observer_form` takes the choice
whose gains are smallest (among all of them, when there are not too many; else the modes whose
left eigenvectors of the monodromy lie nearest to a reference S, the bound's storage-minimising
estimate) and polishes the subspace by Newton's method on R.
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


def _groups(w: np.ndarray) -> list[list[int]]:
    """The modes as groups: a real eigenvalue, or a complex pair (LAPACK returns the pair
    adjacent)."""
    groups, i = [], 0
    while i < len(w):
        pair = w[i].imag != 0 and i + 1 < len(w)
        groups.append([i, i + 1] if pair else [i])
        i += 2 if pair else 1
    return groups


def _choices(groups: list[list[int]], N: int, limit: int):
    """Every set of groups with N modes in all, as lists of group indices; None when there
    are more than ``limit``."""
    out: list[list[int]] = []

    def walk(i: int, left: int, cur: list[int]) -> bool:
        if left == 0:
            out.append(list(cur))
            return len(out) <= limit
        if i == len(groups):
            return True
        if len(groups[i]) <= left:
            cur.append(i)
            if not walk(i + 1, left - len(groups[i]), cur):
                return False
            cur.pop()
        return walk(i + 1, left, cur)

    return out if walk(0, N, []) else None


def _carried(Acl: np.ndarray, V: np.ndarray, groups, chosen: list[int]) -> np.ndarray | None:
    """S_k of the left invariant subspace spanned by the chosen groups' left eigenvectors of
    the monodromy, carried to every k by W_k = span(W_{k+1} Acl_k); None when [I, -S] does
    not exist."""
    M, n2, _ = Acl.shape
    N = n2 // 2
    basis = []
    for i in chosen:
        v = V[:, groups[i][0]]
        basis += [v.real, v.imag] if len(groups[i]) == 2 else [v.real]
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
    return S if np.all(np.isfinite(S)) else None


def gain_size(S: np.ndarray, Bc: np.ndarray, Cc: np.ndarray) -> float:
    """The largest entry of the gains F_k = -Cc_k S_k⁻¹ and L_k = S_{k+1} Bc_k that S gives."""
    try:
        F = np.linalg.solve(np.swapaxes(S, 1, 2), np.swapaxes(Cc, 1, 2))
    except np.linalg.LinAlgError:
        return np.inf
    L = S[(np.arange(S.shape[0]) + 1) % S.shape[0]] @ Bc
    return float(max(np.abs(F).max(initial=0.0), np.abs(L).max(initial=0.0)))


def _invariants(Acl: np.ndarray, S_ref: np.ndarray, Bc: np.ndarray, Cc: np.ndarray,
                limit: int) -> list[np.ndarray]:
    """Solutions S of R = 0 from the left invariant subspaces of the loop's monodromy, best
    first. With at most ``limit`` mode choices, every one, ordered by the size of the gains
    it gives (:func:`gain_size`): all of them give the same loop, but an ill-conditioned S
    (gains of 10⁴-10⁶) gives a loop in coordinates the analysis LMI cannot solve in. With
    more, the one choice whose left eigenvectors lie nearest the rows of [I, -S_ref,0]."""
    M, n2, _ = Acl.shape
    N = n2 // 2
    Phi = np.eye(n2)
    for A in Acl:
        Phi = A @ Phi
    w, V = np.linalg.eig(Phi.T)                  # columns: left eigenvectors of Φ
    groups = _groups(w)
    choices = _choices(groups, N, limit)
    if choices is None:
        Q, _ = np.linalg.qr(np.hstack([np.eye(N), -S_ref[0]]).T)
        far = np.linalg.norm(V - Q @ (Q.T @ V), axis=0) / np.linalg.norm(V, axis=0)
        near: list[int] = []
        size = 0
        for i in sorted(range(len(groups)), key=lambda i: far[groups[i][0]]):
            if size + len(groups[i]) <= N:
                near.append(i)
                size += len(groups[i])
        choices = [near] if size == N else []
    found = [S for S in (_carried(Acl, V, groups, c) for c in choices) if S is not None]
    return sorted(found, key=lambda S: gain_size(S, Bc, Cc))


def observer_form(A, B, C, Ac, Bc, Cc, S_ref: np.ndarray, settings: Settings = DEFAULTS):
    """(S, exact): an S of the module docstring and whether it solves R = 0 to
    ``settings.starts.observer_form_rtol``; S_ref itself (exact False) when none is found. A, B, C
    the design plant's A_k, B_k, C_k (stacked), Ac, Bc, Cc the controller's, S_ref the
    reference estimate. The first ``settings.starts.observer_form_tries`` subspaces of
    :func:`_invariants` are polished in turn, and the first exact one returned: the one with
    the smallest gains when the mode choices were enumerated. Newton's method runs when the
    Jacobian has at most ``settings.starts.observer_form_max_unknowns`` unknowns (M N_d²)."""
    M, N, _ = A.shape
    steps, rtol = settings.starts.observer_form_newton, settings.starts.observer_form_rtol
    polish = M * N * N <= settings.starts.observer_form_max_unknowns
    top = np.concatenate([A, B @ Cc], axis=2)
    bot = np.concatenate([Bc @ C, Ac], axis=2)
    Acl = np.concatenate([top, bot], axis=1)
    candidates = _invariants(Acl, S_ref, Bc, Cc, settings.starts.observer_form_choices)
    candidates = candidates[:settings.starts.observer_form_tries] + [S_ref]
    for S in candidates:
        if polish:
            S, ok = _newton(A, B, C, Ac, Bc, Cc, S, steps, rtol)
        else:
            R = riccati_residual(A, B, C, Ac, Bc, Cc, S)
            ok = bool(np.linalg.norm(R) <= rtol * max(1.0, float(np.linalg.norm(S))))
        if ok:
            return S, True
    return S_ref, False
