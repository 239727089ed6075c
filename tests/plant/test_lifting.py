"""Lifting against simulation; the H∞ norm against an independent frequency sweep."""

import numpy as np
import pytest

from mrdesign.plant.hinf import hinf_norm_dt, hinf_peak_dt, sigma_max_at
from mrdesign.plant.lifting import compress, lift, lifted_norm

from tests.support import random_periodic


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


def test_compressed_system_has_the_same_norm():
    """compress() drops zero inputs/outputs and QR-compresses the rest: the H∞ norm is the
    same (to rounding), checked against AB13DD on the full system and a frequency sweep."""
    rng = np.random.default_rng(11)
    shrunk = 0
    for _ in range(60):
        n, m, p = (int(v) for v in rng.integers(1, 12, size=3))
        n = min(n, 4)
        A = rng.normal(size=(n, n))
        A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
        B, C = rng.normal(size=(n, m)), rng.normal(size=(p, n))
        D = rng.normal(size=(p, m)) * rng.integers(0, 2)
        dead = rng.random(m) < 0.3
        B[:, dead] = 0
        D[:, dead & (rng.random(m) < 0.5)] = 0
        C[rng.random(p) < 0.2] = 0
        small = compress(A, B, C, D)
        shrunk += small[1].shape[1] < m or small[2].shape[0] < p
        assert small[1].shape[1] <= m and small[2].shape[0] <= p
        full = hinf_norm_dt(A, B, C, D)
        assert abs(hinf_norm_dt(*small) - full) <= 1e-9 * max(1.0, full)
        w = np.linspace(0, np.pi, 7)
        for om in w:
            assert abs(sigma_max_at(*small, om) - sigma_max_at(A, B, C, D, om)) <= 1e-9 * max(1, full)
    assert shrunk > 30                          # the cases did exercise the compression


def test_lifted_norm_of_a_loop_with_idle_noise_channels():
    """A periodic loop whose noise inputs act only at some steps (zero columns of B_k, as an
    unread sensor gives): lifted_norm (compressed) equals the norm of the full lifted system."""
    rng = np.random.default_rng(5)
    Ak, Bk, Ck, Dk = random_periodic(rng, 6, 3, 3, 2, rho=0.9)
    Bk[1::2, :, 2] = 0
    Dk[:, :, 2] = 0
    full = lift(Ak, Bk, Ck, Dk)
    assert np.sum(~np.any(full[1], axis=0)) == 3
    assert compress(*full)[1].shape[1] < full[1].shape[1]
    assert abs(lifted_norm(Ak, Bk, Ck, Dk) - hinf_norm_dt(*full)) <= 1e-10 * hinf_norm_dt(*full)


def test_norm_without_inputs_or_outputs_is_zero():
    A = np.array([[0.5]])
    assert hinf_peak_dt(A, np.zeros((1, 0)), np.eye(1), np.zeros((1, 0)))[0] == 0.0
    assert compress(A, np.zeros((1, 2)), np.eye(1), np.zeros((1, 2)))[1].shape == (1, 0)
    assert lifted_norm(np.full((2, 1, 1), 0.5), np.zeros((2, 1, 1)), np.ones((2, 1, 1)),
                       np.zeros((2, 1, 1))) == 0.0


def test_the_gain_at_a_frequency_is_a_lower_bound_met_at_the_peak():
    """lifted_gain_at ≤ the exact norm at any frequency, equal (to rounding) at lifted_peak's
    frequency; inf for an unstable loop."""
    from mrdesign.plant.lifting import lifted_gain_at, lifted_peak

    from tests.support import random_periodic

    Acl, Bcl, E1, E2 = random_periodic(np.random.default_rng(7), 5, 4, 2, 3)
    g, w = lifted_peak(Acl, Bcl, E1, E2)
    assert g == lifted_norm(Acl, Bcl, E1, E2)
    assert lifted_gain_at(Acl, Bcl, E1, E2, w) == pytest.approx(g, rel=1e-9)
    for omega in np.linspace(0.0, np.pi, 17):
        assert lifted_gain_at(Acl, Bcl, E1, E2, omega) <= g * (1 + 1e-12)
    assert lifted_gain_at(3.0 * Acl, Bcl, E1, E2, w) == np.inf
