"""The LMIs of docs/method.md §5-7: against the lifted norm, across backends, and their structure."""

import numpy as np
import pytest

from mrdesign.plant.lifting import lifted_norm
from mrdesign.methods.analysis import analysis_lmi
from mrdesign.methods.initial import initial_feedback, initial_observer
from mrdesign.methods.problem1 import problem1
from mrdesign.plant.periodic import closed_loop, monodromy, plant_from_spec, spectral_radius

from tests.support import random_periodic
from mrdesign.lmi.loop import Loop
from mrdesign.lmi.problem1 import Problem1


@pytest.mark.parametrize("seed", range(6))
def test_analysis_lmi_equals_lifted_norm(seed):
    rng = np.random.default_rng(100 + seed)
    M = int(rng.integers(1, 5))
    Ak, Bk, Ck, Dk = random_periodic(rng, M, 3, 2, 2, rho=0.9)
    g, P, info = analysis_lmi(Loop(Ak, Bk, Ck, Dk))
    nu = lifted_norm(Ak, Bk, Ck, Dk)
    assert info.status == "optimal"
    assert abs(g - nu) <= 1e-4 * nu
    assert all(np.linalg.eigvalsh(Pk)[0] > 0 for Pk in P)


def test_unstable_loop_is_infeasible():
    from mrdesign.errors import SolverError
    A = np.array([[[1.1, 0.0], [0.0, 0.5]]])
    with pytest.raises(SolverError, match="infeasible"):
        analysis_lmi(Loop(A, np.ones((1, 2, 1)), np.ones((1, 1, 2)), np.zeros((1, 1, 1))), 1.0)


def test_initial_gains_stabilise_with_exact_zeros(paper_spec):
    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    L, gL, _ = initial_observer(pl)
    F, gF, _ = initial_feedback(pl, E1k, E2k)
    assert spectral_radius(monodromy(pl.Ak - L @ pl.Ck)) < 1
    assert spectral_radius(monodromy(pl.Ak - pl.Bk @ F)) < 1
    for k in range(pl.M):
        assert np.all(F[k][pl.T[k] == 0, :] == 0.0)
        assert np.all(L[k][:, pl.S[k] == 0] == 0.0)


@pytest.mark.parametrize("which", ["observer", "feedback"])
def test_initial_gain_lmi_is_retried_when_its_solve_fails(paper_spec, monkeypatch, which):
    """A failed first solve of an initial-gain LMI (insufficient_progress: seen on a random
    n = 4, M = 12 plant of bench/run.py with OpenBLAS's Haswell kernels) is retried with the
    remedies' settings; the gains are the retry's; an infeasible one is not retried."""
    import mrdesign.solvers.ladder as lmi
    from mrdesign.errors import SolverError

    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    solve = (lambda: initial_observer(pl)) if which == "observer" else (
        lambda: initial_feedback(pl, E1k, E2k))
    G0, g0, _ = solve()
    real, calls = lmi.solve_once, []

    def failing(status):
        def _solve(be, what, allow_inaccurate=False):
            calls.append(what)
            if len(calls) == 1:
                raise SolverError(what, status)
            return real(be, what, allow_inaccurate)
        return _solve

    monkeypatch.setattr(lmi, "solve_once", failing("insufficient_progress"))
    G1, g1, _ = solve()
    assert len(calls) == 2 and g1 == pytest.approx(g0, rel=1e-4)
    # the observer LMI's optimal L is not unique (its solve ends optimal_inaccurate on the
    # paper; the retry's L differs by 9 %): its gains are checked as gains
    loop = pl.Ak - G1 @ pl.Ck if which == "observer" else pl.Ak - pl.Bk @ G1
    assert spectral_radius(monodromy(loop)) < 1
    pattern = pl.S[:, None, :] if which == "observer" else pl.T[:, :, None]
    assert np.all(np.broadcast_to(pattern, G1.shape)[G1 != 0])
    calls.clear()
    monkeypatch.setattr(lmi, "solve_once", failing("infeasible"))
    with pytest.raises(SolverError, match="no periodic"):
        solve()
    assert len(calls) == 1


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
    a1, _, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), backend="clarabel")
    a2, _, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), backend="cvxpy-clarabel")
    assert abs(a1 - a2) <= 1e-6 * a1


def test_problem1_proposals_improve_on_the_old_gains(paper_spec):
    """With P from the analysis the old gains are feasible in Problem 1, so an accurate
    solve's bound is at most the old γ, and every proposal (per block or the paper's common
    γ) has an exact norm below it; structural zeros stay exactly zero."""
    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    L, _, _ = initial_observer(pl)
    F, _, _ = initial_feedback(pl, E1k, E2k)
    Acl, Bcl = closed_loop(pl, F, L)
    g, P, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k))
    statuses = []
    for per_block in (True, False):
        Fx, Lx, bound, info = problem1(Problem1(pl, E1k, E2k, P, g), per_block=per_block)
        statuses.append(info.status)
        if info.status == "optimal":
            assert bound <= g * (1 + 1e-5)  # both solves are accurate to about 1e-6
        for k in range(pl.M):
            assert np.all(Fx[k][pl.T[k] == 0, :] == 0.0)
            assert np.all(Lx[k][:, pl.S[k] == 0] == 0.0)
        Acl2, Bcl2 = closed_loop(pl, Fx, Lx)
        assert lifted_norm(Acl2, Bcl2, E1k, E2k) < g * 0.99
    assert "optimal" in statuses
