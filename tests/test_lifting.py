"""Lifting against simulation; the H∞ norm against an independent frequency sweep."""

import numpy as np

from mrdesign.lifting import hinf_peak_dt, lift, sigma_max_at

from .conftest import random_periodic


def test_lift_matches_simulation():
    rng = np.random.default_rng(3)
    Ak, Bk, Ck, Dk = random_periodic(rng, 4, 3, 2, 2)
    Phi, Gam, Psi, The = lift(Ak, Bk, Ck, Dk)
    x0, d = rng.normal(size=3), rng.normal(size=(4, 2))
    x, z = x0.copy(), []
    for k in range(4):
        z.append(Ck[k] @ x + Dk[k] @ d[k])
        x = Ak[k] @ x + Bk[k] @ d[k]
    np.testing.assert_allclose(Phi @ x0 + Gam @ d.ravel(), x, atol=1e-12)
    np.testing.assert_allclose(Psi @ x0 + The @ d.ravel(), np.concatenate(z), atol=1e-12)


def test_hinf_norm_against_frequency_sweep():
    rng = np.random.default_rng(4)
    for _ in range(5):
        Ak, Bk, Ck, Dk = random_periodic(rng, 3, 2, 2, 2, rho=0.95)
        sys = lift(Ak, Bk, Ck, Dk)
        nu, w = hinf_peak_dt(*sys)
        grid = np.linspace(0, np.pi, 4001)
        sweep = max(sigma_max_at(*sys, om) for om in grid)
        assert sweep <= nu * (1 + 1e-9)          # the sweep is a lower bound
        assert sweep >= nu * (1 - 1e-3)          # and a fine one gets close
        assert abs(sigma_max_at(*sys, w) - nu) <= 1e-8 * nu  # attained at the peak


def test_unstable_norm_is_infinite():
    A = np.array([[1.2]])
    assert hinf_peak_dt(A, np.eye(1), np.eye(1), np.zeros((1, 1)))[0] == float("inf")
