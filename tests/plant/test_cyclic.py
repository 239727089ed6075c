"""The cyclic reformulation against the periodic form, on seeded random problems."""

from __future__ import annotations

import numpy as np
import pytest

from mrdesign.plant.cyclic import (cycle_signal, cyclic, cyclic_closed_loop, simulate_lti,
    simulate_periodic)
from mrdesign.design.algorithm import synthesize
from mrdesign.errors import SolverError
from mrdesign.plant.lifting import lifted_norm
from mrdesign.methods.analysis import analysis_lmi, cyclic_analysis_lmi
from mrdesign.methods.initial import initial_feedback, initial_observer
from mrdesign.plant.periodic import closed_loop, monodromy, plant_from_spec, spectral_radius
from tests.support import random_spec
from mrdesign.checks.verify import check_certificate
from mrdesign.lmi.loop import Loop
from mrdesign.settings import DEFAULTS


#: loops whose l2-induced norm is above this are redrawn: on them the dense cyclic LMI (γ² of
#: 1e5 and more) can end in Clarabel's numerical_error at every remedy, and whether it does
#: moves with the BLAS kernel (seed 19: ν = 39.9 with OpenBLAS's Haswell kernels, whose
#: initial gains differ from the Sandybridge kernels' ν = 784 loop, which no remedy solves)
NU_MAX = 200.0


def designed_loop(rng, max_size):
    """A random problem and a stabilising observer-based loop for it (Theorems 5.2, 5.3),
    with an l2-induced norm of at most :data:`NU_MAX`."""
    for _ in range(20):
        spec = random_spec(rng, max_size)
        pl, _, E1k, E2k = plant_from_spec(spec)
        try:
            L, _, _ = initial_observer(pl)
            F, _, _ = initial_feedback(pl, E1k, E2k)
        except SolverError:
            continue
        Acl, Bcl = closed_loop(pl, F, L)
        if (spectral_radius(monodromy(Acl)) < 0.999
                and lifted_norm(Acl, Bcl, E1k, E2k) <= NU_MAX):
            return spec, pl, F, L, E1k, E2k
    raise AssertionError("no stabilisable random problem drawn")


def _check(seed, max_size):
    rng = np.random.default_rng(seed)
    spec, pl, F, L, E1k, E2k = designed_loop(rng, max_size)
    Acl, Bcl = closed_loop(pl, F, L)
    AG, BG, CG, DG = cyclic_closed_loop(pl, F, L, E1k, E2k)
    # ρ(Ã)^M = ρ(Φ)
    rho_c = spectral_radius(AG) ** pl.M
    rho_p = spectral_radius(monodromy(Acl))
    assert abs(rho_c - rho_p) <= 1e-8 * max(1.0, rho_p)
    # the cyclic LMI's optimum is the lifted norm (Theorem 5.1 (iii)); the periodic analysis'
    # point is moved inside (A), so its γ is certified by its own P (numpy eigenvalues of the
    # unreduced blocks) and lies above the norm, by what that move costs: within the
    # verification's tolerance (3.7e-4 on seed 19 with OpenBLAS's Sandybridge kernels, 2e-5
    # with Haswell's), not the solver's
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    gp, Pp, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, allow_inaccurate=True)
    gc, _, _ = cyclic_analysis_lmi(AG, BG, CG, DG, nu, allow_inaccurate=True)
    assert abs(gc - nu) <= 1e-4 * nu, (spec.M, pl.N_d, gc, nu)
    assert check_certificate(Pp, gp, Acl, Bcl, E1k, E2k).valid
    assert nu * (1 - 1e-9) <= gp <= nu * (1 + DEFAULTS.verify.lifted_rtol), (gp, nu)


@pytest.mark.parametrize("seed", range(20))
def test_periodic_and_cyclic_analysis_agree(seed):
    _check(seed, max_size=24)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20, 40))
def test_periodic_and_cyclic_analysis_agree_larger(seed):
    _check(seed, max_size=64)


def test_cyclic_simulation_reproduces_periodic():
    rng = np.random.default_rng(7)
    spec, pl, F, L, E1k, E2k = designed_loop(rng, 48)
    Acl, Bcl = closed_loop(pl, F, L)
    steps = 5 * pl.M + 3
    d = rng.normal(size=(steps, pl.n_d))
    z = simulate_periodic(Acl, Bcl, E1k, E2k, d)
    # the generic cyclic form, driven by the cycled disturbance
    At, Bt, Ct, Dt = cyclic(Acl, Bcl, E1k, E2k)
    zt = simulate_lti(At, Bt, Ct, Dt, cycle_signal(d, pl.M))
    p = E1k.shape[1]
    picked = np.array([zt[k, (k % pl.M) * p:(k % pl.M + 1) * p] for k in range(steps)])
    np.testing.assert_allclose(picked, z, atol=1e-10)
    assert np.abs(zt).sum() == pytest.approx(np.abs(picked).sum())  # nothing elsewhere
    # the paper's layout (eqs. 41-42): inputs [d̃v; d̃w], state [x̃; ẽ]
    AG, BG, CG, DG = cyclic_closed_loop(pl, F, L, E1k, E2k)
    dt = np.hstack([cycle_signal(d[:, :pl.m2], pl.M), cycle_signal(d[:, pl.m2:], pl.M)])
    zg = simulate_lti(AG, BG, CG, DG, dt)
    np.testing.assert_allclose(zg, zt, atol=1e-10)


def test_cyclic_design_runs_and_matches_periodic_start():
    rng = np.random.default_rng(11)
    spec = random_spec(rng, 24, formulation="cyclic")
    rc = synthesize(spec, iterations=3)
    rp = synthesize(spec, iterations=3, backend=None)
    import dataclasses
    spec_p = dataclasses.replace(spec, design=dataclasses.replace(spec.design,
                                                                  formulation="periodic"))
    rp = synthesize(spec_p, iterations=3)
    assert rc.gamma_history[0] == pytest.approx(rp.gamma_history[0], rel=1e-9)
    h = np.asarray(rc.gamma_history)
    assert np.all(h[1:] <= h[:-1] * (1 + 1e-6))
    assert rc.ok and rp.ok
