"""The symplectic-pencil H∞ norm against SLICOT AB13DD and against frequency grids."""


import numpy as np
import pytest

from mrdesign.plant.hinf import crossings, hinf_peak_ab13dd, hinf_peak_dt, sigma_max_at
from mrdesign.plant.lifting import compress, lift
from mrdesign.settings import DEFAULTS

from tests.support import random_periodic


def _system(rng, radius: float, d_scale: float):
    n, m, p = (int(v) for v in rng.integers(1, 9, size=3))
    A = rng.normal(size=(n, n))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    B, C = rng.normal(size=(n, m)), rng.normal(size=(p, n))
    return A, B, C, rng.normal(size=(p, m)) * d_scale


@pytest.mark.parametrize("radius", [0.5, 0.99, 0.9999])
def test_pencil_norm_is_ab13dds(radius):
    """Random systems, lightly damped ones among them, with and without feedthrough: the
    same norm as AB13DD to 1e-8 (both are within 2e-10 of the supremum, up to the rounding
    of a frequency response near a pole), attained at the returned frequency."""
    rng = np.random.default_rng(int(radius * 1e4))
    for _ in range(80):
        sys = _system(rng, radius, float(rng.choice([0.0, 0.1, 1.0, 10.0])))
        g, w = hinf_peak_dt(*sys)
        ref = hinf_peak_ab13dd(*sys)[0]
        assert g == pytest.approx(ref, rel=1e-8)
        assert sigma_max_at(*sys, w) == pytest.approx(g, rel=1e-12)


def test_crossings_are_where_a_singular_value_equals_gamma():
    """Every frequency returned has a singular value equal to γ, and every sign change of
    σ_max - γ on a fine grid lies next to one."""
    rng = np.random.default_rng(5)
    found = 0
    for _ in range(20):
        A, B, C, D = _system(rng, 0.95, 0.5)
        grid = np.linspace(0.0, np.pi, 3001)
        smax = np.array([sigma_max_at(A, B, C, D, w) for w in grid])
        gamma = 0.5 * (smax.max() + max(smax.min(), np.linalg.norm(D, 2)))
        w = crossings(A, B, C, D, gamma, DEFAULTS.hinf.unit_circle_rtol)
        for x in w:
            G = C @ np.linalg.solve(np.exp(1j * x) * np.eye(len(A)) - A, B) + D
            assert np.min(np.abs(np.linalg.svd(G, compute_uv=False) - gamma)) <= 1e-7 * gamma
        for i in np.flatnonzero(np.diff(np.sign(smax - gamma))):
            assert np.min(np.abs(w - grid[i])) <= 2 * (grid[1] - grid[0])
            found += 1
    assert found >= 20


def test_lifted_loops_with_dominant_feedthrough():
    """Lifted loops of a long period, whose D carries almost all of the norm (‖D‖ within 1e-3
    of it), and loops whose ‖D‖ is the norm up to 1e-9 (AB13DD takes over): AB13DD's norm."""
    rng = np.random.default_rng(8)
    close = 0
    for M in (6, 24):
        for _ in range(6):
            sys = compress(*lift(*random_periodic(rng, M, 3, 2, 2, rho=0.6)))
            g = hinf_peak_dt(*sys)[0]
            assert g == pytest.approx(hinf_peak_ab13dd(*sys)[0], rel=1e-9)
            close += np.linalg.norm(sys[3], 2) >= (1 - 1e-3) * g
    assert close >= 3
    A, B, C, D = _system(rng, 0.5, 1.0)
    D = np.zeros_like(D)
    D[0, 0] = 10.0
    static = (A, B * 1e-6, C * 1e-6, D)              # ‖D‖ = 10 is the norm to 1e-11
    assert hinf_peak_dt(*static)[0] == pytest.approx(hinf_peak_ab13dd(*static)[0], rel=1e-12)


def test_no_sweeps_means_ab13dd():
    """With no rise of the lower bound allowed the norm is AB13DD's, to the last bit; with
    the default, it differs from it in the last bits (a different computation)."""
    rng = np.random.default_rng(9)
    s0 = DEFAULTS.replace(hinf={"max_sweeps": 0})
    differ = 0
    for _ in range(10):
        sys = _system(rng, 0.9, 1.0)
        ref = hinf_peak_ab13dd(*sys)
        assert hinf_peak_dt(*sys, settings=s0) == ref
        differ += hinf_peak_dt(*sys)[0] != ref[0]
    assert differ >= 1


def test_the_hint_frequency_is_tried():
    """A peak away from 0, π and the resonant pole's frequency is found from its hint with
    one pencil test: with one sweep allowed the pencil answers at the hint itself; without
    the hint that sweep must raise the bound and the answer is AB13DD's (the fallback)."""
    rng = np.random.default_rng(12)
    one = DEFAULTS.replace(hinf={"max_sweeps": 1})
    tried = 0
    for _ in range(40):
        sys = _system(rng, 0.95, 0.3)
        g, w = hinf_peak_dt(*sys)
        if not 1e-3 < w < np.pi - 1e-3:
            continue
        assert hinf_peak_dt(*sys, hint=w, settings=one) == (pytest.approx(g, rel=1e-12), w)
        if hinf_peak_dt(*sys, settings=one) == hinf_peak_ab13dd(*sys):
            tried += 1
        assert hinf_peak_dt(*sys, hint=float("nan"))[0] == pytest.approx(g, rel=1e-12)
    assert tried >= 5
