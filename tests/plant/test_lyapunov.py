"""Discrete Lyapunov equations (mrdesign.plant.lyapunov), checked by their residuals."""

import numpy as np

from mrdesign.plant.lyapunov import discrete_lyapunov, periodic_lyapunov
from mrdesign.settings import DEFAULTS


def test_discrete_lyapunov_small_in_numpy_and_large_by_scipy():
    """X = a X a' + q, both ways, checked by its residual."""
    rng = np.random.default_rng(3)
    for n in (2, DEFAULTS.numerics.lyapunov_direct_max - 1, DEFAULTS.numerics.lyapunov_direct_max + 2):
        a = rng.normal(size=(n, n))
        a *= 0.95 / np.abs(np.linalg.eigvals(a)).max()
        q = rng.normal(size=(n, n))
        q = q @ q.T + np.eye(n)
        x = discrete_lyapunov(a, q)
        assert np.abs(x - a @ x @ a.T - q).max() <= 1e-10 * np.abs(x).max()
        assert np.linalg.eigvalsh((x + x.T) / 2)[0] > 0


def test_periodic_lyapunov_solves_the_periodic_equation():
    """Q_k = A_k'Q_{k+1}A_k + I for every k (Q_M = Q_0), Q_k symmetric positive definite,
    on both sides of the direct/scipy size limit."""
    rng = np.random.default_rng(5)
    for M, N in ((1, 3), (4, 2), (7, DEFAULTS.numerics.lyapunov_direct_max + 1)):
        A = rng.normal(size=(M, N, N))
        A *= 0.8 / np.linalg.norm(A, 2, axis=(1, 2))[:, None, None]   # contractions: stable
        Q = periodic_lyapunov(A)
        for k in range(M):
            res = Q[k] - A[k].T @ Q[(k + 1) % M] @ A[k] - np.eye(N)
            assert np.abs(res).max() <= 1e-10 * np.abs(Q).max()
            assert np.array_equal(Q[k], Q[k].T) and np.linalg.eigvalsh(Q[k])[0] >= 1.0 - 1e-9
