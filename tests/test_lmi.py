"""The LMIs of METHOD §5-7: against the lifted norm, across backends, and their structure."""

import numpy as np
import pytest

from mrdesign.lifting import lifted_norm
from mrdesign.lmi import analysis_lmi, initial_feedback, initial_observer, problem1
from mrdesign.periodic import closed_loop, monodromy, plant_from_spec, spectral_radius

from .conftest import random_periodic


@pytest.mark.parametrize("seed", range(6))
def test_analysis_lmi_equals_lifted_norm(seed):
    rng = np.random.default_rng(100 + seed)
    M = int(rng.integers(1, 5))
    Ak, Bk, Ck, Dk = random_periodic(rng, M, 3, 2, 2, rho=0.9)
    g, P, info = analysis_lmi(Ak, Bk, Ck, Dk)
    nu = lifted_norm(Ak, Bk, Ck, Dk)
    assert info.status == "optimal"
    assert abs(g - nu) <= 1e-4 * nu
    assert all(np.linalg.eigvalsh(Pk)[0] > 0 for Pk in P)


def test_unstable_loop_is_infeasible():
    from mrdesign.errors import SolverError
    A = np.array([[[1.1, 0.0], [0.0, 0.5]]])
    with pytest.raises(SolverError, match="infeasible"):
        analysis_lmi(A, np.ones((1, 2, 1)), np.ones((1, 1, 2)), np.zeros((1, 1, 1)), 1.0)


def test_initial_gains_stabilise_with_exact_zeros(paper_spec):
    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    L, gL, _ = initial_observer(pl)
    F, gF, _ = initial_feedback(pl, E1k, E2k)
    assert spectral_radius(monodromy(pl.Ak - L @ pl.Ck)) < 1
    assert spectral_radius(monodromy(pl.Ak - pl.Bk @ F)) < 1
    for k in range(pl.M):
        assert np.all(F[k][pl.T[k] == 0, :] == 0.0)
        assert np.all(L[k][:, pl.S[k] == 0] == 0.0)


def test_backends_agree(paper_spec):
    """The direct Clarabel assembly and the cvxpy reference solve the same problems."""
    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    L1, g1, _ = initial_observer(pl, "clarabel")
    L2, g2, _ = initial_observer(pl, "cvxpy-clarabel")
    assert abs(g1 - g2) <= 1e-5 * g1
    F1, f1, _ = initial_feedback(pl, E1k, E2k, "clarabel")
    F2, f2, _ = initial_feedback(pl, E1k, E2k, "cvxpy-clarabel")
    assert abs(f1 - f2) <= 1e-5 * f1
    Acl, Bcl = closed_loop(pl, F1, L1)
    a1, _, _ = analysis_lmi(Acl, Bcl, E1k, E2k, backend="clarabel")
    a2, _, _ = analysis_lmi(Acl, Bcl, E1k, E2k, backend="cvxpy-clarabel")
    assert abs(a1 - a2) <= 1e-6 * a1


def test_problem1_proposals_improve_on_the_old_gains(paper_spec):
    """With P from the analysis the old gains are feasible in Problem 1, so an accurate
    solve's bound is at most the old γ, and every proposal (per block or the paper's common
    γ) has an exact norm below it; structural zeros stay exactly zero."""
    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    L, _, _ = initial_observer(pl)
    F, _, _ = initial_feedback(pl, E1k, E2k)
    Acl, Bcl = closed_loop(pl, F, L)
    g, P, _ = analysis_lmi(Acl, Bcl, E1k, E2k)
    statuses = []
    for per_block in (True, False):
        Fx, Lx, bound, info = problem1(pl, E1k, E2k, P, g, per_block=per_block)
        statuses.append(info.status)
        if info.status == "optimal":
            assert bound <= g * (1 + 1e-5)  # both solves are accurate to about 1e-6
        for k in range(pl.M):
            assert np.all(Fx[k][pl.T[k] == 0, :] == 0.0)
            assert np.all(Lx[k][:, pl.S[k] == 0] == 0.0)
        Acl2, Bcl2 = closed_loop(pl, Fx, Lx)
        assert lifted_norm(Acl2, Bcl2, E1k, E2k) < g * 0.99
    assert "optimal" in statuses
