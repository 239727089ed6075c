"""Discrete Lyapunov equations: the one-period X = a X a' + q and the periodic
Q_k = A_k'Q_{k+1}A_k + I, whose solution is the interior direction of the analysis LMI (A)
that the certificate checks (:func:`mrdesign.checks.verify.moved_inside`) and the analyses
(:func:`mrdesign.methods.structured.restore_margin`) move P along."""

from __future__ import annotations

import numpy as np

from mrdesign.settings import DEFAULTS, Settings
from mrdesign.linalg.blas import scipy_linalg


def discrete_lyapunov(a: np.ndarray, q: np.ndarray, settings: Settings = DEFAULTS) -> np.ndarray:
    """X = a X a' + q. Small ones (N < ``settings.numerics.lyapunov_direct_max``, the size below which
    scipy.linalg.solve_discrete_lyapunov does the same) as (I - a⊗a) vec X =
    vec q in numpy, as scipy's ``solve_discrete_lyapunov`` does there: a small design then
    never imports scipy.linalg (0.12-0.16 s here, most of it the package's import, for a
    6x6 solve); larger ones by scipy's bilinear method."""
    n = a.shape[0]
    if n >= settings.numerics.lyapunov_direct_max:
        return scipy_linalg().solve_discrete_lyapunov(a, q)
    x = np.linalg.solve(np.eye(n * n) - np.kron(a, a), q.reshape(-1))
    return x.reshape(n, n)


def periodic_lyapunov(Acl: np.ndarray, settings: Settings = DEFAULTS) -> np.ndarray:
    """Q_k with Q_k = A_k' Q_{k+1} A_k + I, Q_M = Q_0, for a stable periodic A_k: Q_0 from
    Q_0 = Φ'Q_0Φ + W (Φ = A_{M-1}...A_0, W = Σ_k T_k'T_k, T_k = A_{k-1}...A_0), then the
    recursion from Q_M = Q_0 down to Q_0 again, each symmetrised."""
    M, N, _ = Acl.shape
    Phi = np.eye(N)
    W = np.zeros((N, N))
    for k in range(M - 1, -1, -1):
        W = Acl[k].T @ W @ Acl[k] + np.eye(N)
        Phi = Phi @ Acl[k]
    X = discrete_lyapunov(Phi.T, W, settings)
    Q = np.empty((M, N, N))
    for k in range(M - 1, -1, -1):
        X = Acl[k].T @ X @ Acl[k] + np.eye(N)
        Q[k] = (X + X.T) / 2
    return Q
