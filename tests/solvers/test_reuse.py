"""The reduced analysis of design.fast: decoupled rows dropped, our own Ruiz equilibration, one
Clarabel solver reused across a run (mrdesign.methods.analysis.reduced_analysis, mrdesign.solvers.conic)."""

import numpy as np
import pytest

from mrdesign.solvers.conic import SolverCache, ruiz_scaling, solve_psd_conic
from mrdesign.plant.lifting import lifted_norm
from mrdesign.methods.analysis import reduced_analysis, analysis_lmi
from mrdesign.lmi.analysis import drop_decoupled
from mrdesign.lmi.blocks import margin_for
from mrdesign.plant.periodic import closed_loop, plant_from_spec
from mrdesign.linalg.sparse import CSC
from mrdesign.settings import DEFAULTS

from tests.support import random_periodic
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import Hints
from mrdesign.lmi.analysis import AnalysisLMI

BASE = {"tol_gap_rel": 1e-7, "iterative_refinement_enable": False}


def _loop(seed, M=4, N=3, nd=3, p=2, dead=()):
    """A random stable loop whose disturbances ``dead`` = [(k, j)] act on nothing at k."""
    rng = np.random.default_rng(seed)
    Acl, Bcl, E1k, E2k = random_periodic(rng, M, N, nd, p, rho=0.9)
    for k, j in dead:
        Bcl[k][:, j] = 0.0
        E2k[k][:, j] = 0.0
    return Acl, Bcl, E1k, E2k


def _scaled_max(A: CSC, d, e, sizes):
    cols = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
    v = np.abs(A.data * d[cols] * e[A.indices])
    col = np.zeros(A.shape[1])
    np.maximum.at(col, cols, v)
    cone_of = np.repeat(np.arange(len(sizes)), [n * (n + 1) // 2 for n in sizes])
    cone = np.zeros(len(sizes))
    np.maximum.at(cone, cone_of[A.indices], v)
    return col, cone, cone_of


def test_ruiz_scaling_equilibrates_columns_and_cones():
    """Columns and cones of E A D have their largest entry near 1, one factor per cone, and
    the scaled problem has the optimum of the original (x = d ∘ x̃)."""
    Acl, Bcl, E1k, E2k = _loop(1)
    Acl[2] *= 30.0                                   # badly scaled data, as large γ give
    Acl[2] /= max(np.abs(np.linalg.eigvals(Acl[2])).max(), 1) * 1.2
    q, A, b, sizes = AnalysisLMI(Acl, Bcl, E1k, E2k, 1e-8).conic(False)
    d, e = ruiz_scaling(A, sizes)
    col, cone, cone_of = _scaled_max(A, d, e, sizes)
    raw, raw_cone, _ = _scaled_max(A, np.ones_like(d), np.ones_like(e), sizes)
    assert np.ptp(np.log(col)) < 0.5 * np.ptp(np.log(raw))
    assert np.all((cone > 0.3) & (cone < 3)) and np.all((col > 0.1) & (col < 3))
    for c in range(len(sizes)):                      # one factor per cone
        assert np.ptp(e[cone_of == c]) == 0.0
    s0 = solve_psd_conic(q, A, b, sizes, BASE)
    st0, x0 = s0.status, s0.x
    cols = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
    As = CSC(A.shape, A.indptr, A.indices, A.data * d[cols] * e[A.indices])
    s1 = solve_psd_conic(q * d, As, b * e, sizes, {**BASE, **DEFAULTS.clarabel.reuse_options})
    st1, x1 = s1.status, s1.x
    assert st0 == st1 == "optimal"
    assert abs((x1 * d)[-1] - x0[-1]) <= 1e-6 * x0[-1]


def test_decoupled_rows_are_dropped_with_the_same_optimum():
    """Disturbance j at step k acting on nothing: its row of (A)_k is γ² - μ only. Dropping
    those rows shrinks exactly those cones and keeps the optimum; with none, nothing
    changes."""
    dead = [(0, 2), (1, 0), (1, 2), (3, 1)]
    Acl, Bcl, E1k, E2k = _loop(2, dead=dead)
    full = AnalysisLMI(Acl, Bcl, E1k, E2k, 1e-8).conic(False)
    q, A, b, sizes = drop_decoupled(full, AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0))
    assert sizes == [6 - 1, 6 - 2, 6, 6 - 1] and full[3] == [6] * 4
    assert A.shape == (sum(n * (n + 1) // 2 for n in sizes), full[1].shape[1])
    assert b.size == A.shape[0]
    s0, s1 = solve_psd_conic(*full, BASE), solve_psd_conic(q, A, b, sizes, BASE)
    (st0, x0), (st1, x1) = (s0.status, s0.x), (s1.status, s1.x)
    assert st0 == st1 == "optimal"
    assert abs(x1[-1] - x0[-1]) <= 1e-6 * x0[-1]
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    assert abs(np.sqrt(x1[-1]) - nu) <= 1e-5 * nu
    clean = _loop(3)
    data = AnalysisLMI(*clean, 1e-8).conic(False)
    assert drop_decoupled(data, AnalysisLMI(*clean, 0.0)) is data
    # a variable with no entry (an empty last column) keeps its empty column
    qf, Af, bf, sf = full
    wide = CSC((Af.shape[0], Af.shape[1] + 1), np.append(Af.indptr, Af.indptr[-1]), Af.indices,
               Af.data)
    _, Aw, _, _ = drop_decoupled((np.append(qf, 0.0), wide, bf, sf), AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0))
    assert Aw.shape == (A.shape[0], A.shape[1] + 1) and np.array_equal(Aw.indptr[:-1], A.indptr)
    assert np.array_equal(Aw.indices, A.indices) and np.array_equal(Aw.data, A.data)


def test_a_reused_solver_gives_what_a_new_one_gives(paper_spec):
    """The paper's initial loop and two perturbations of its gains: the analyses through one
    SolverCache equal, bit for bit, those with a new solver each; the cache is used from the
    second problem on, and not for another pattern."""
    from mrdesign.methods.initial import initial_feedback, initial_observer

    pl, _, E1k, E2k = plant_from_spec(paper_spec)
    L, _, _ = initial_observer(pl)
    F, _, _ = initial_feedback(pl, E1k, E2k)
    cache = SolverCache()
    for scale in (1.0, 0.97, 1.02):
        Acl, Bcl = closed_loop(pl, F * scale, L)
        g_ref = lifted_norm(Acl, Bcl, E1k, E2k)
        mu = margin_for(g_ref)
        settings = {**BASE, "tol_gap_rel": 1e-7}
        st1, x1, _ = reduced_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), settings, cache)
        st2, x2, _ = reduced_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), settings, None)
        assert st1 == st2 == "optimal" and np.array_equal(x1, x2)
        assert abs(np.sqrt(x1[-1]) - g_ref) <= 1e-5 * g_ref
    assert cache.reused == 2
    other = _loop(4, M=pl.M, N=Acl.shape[1], nd=Bcl.shape[2], p=E1k.shape[1])
    reduced_analysis(AnalysisLMI(*other, 1e-8), settings, cache)
    assert cache.reused == 2                         # another pattern: a new solver


def test_the_cache_keeps_only_updatable_solvers():
    """Clarabel refuses updates with chordal decomposition (or presolve) on, and with its own
    equilibration on an update would keep the first problem's scaling: never kept then."""
    Acl, Bcl, E1k, E2k = _loop(5)
    data = AnalysisLMI(Acl, Bcl, E1k, E2k, 1e-8).conic(False)
    cache = SolverCache()
    for _ in range(2):
        solve_psd_conic(*data, BASE, reuse=cache)            # Clarabel's defaults: chordal on
    assert cache.reused == 0
    for _ in range(2):
        solve_psd_conic(*data, {**BASE, **DEFAULTS.clarabel.reuse_options}, reuse=cache)
    assert cache.reused == 1


@pytest.mark.parametrize("seed", range(3))
def test_analysis_lmi_with_reuse_equals_the_lifted_norm(seed):
    """analysis_lmi(stable=True) takes the reduced path; its γ is the exact norm and its P
    keeps P_k ≽ μI, also through a shared cache."""
    Acl, Bcl, E1k, E2k = _loop(10 + seed, M=3 + seed, dead=[(0, 1)])
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    cache = SolverCache()
    for _ in range(2):
        g, P, info = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True, reuse=cache, structured=False))
        assert info.status == "optimal" and abs(g - nu) <= 1e-5 * nu
        assert np.linalg.eigvalsh(P)[:, 0].min() >= margin_for(nu) * (1 - 1e-6)
    assert cache.reused == 1


@pytest.mark.parametrize("seed", range(3))
def test_the_reduced_analysis_point_is_moved_inside_A(seed):
    """Clarabel's point of the reduced analysis is outside (A) by up to its feasibility
    tolerance (checked here: its blocks Z_k have negative eigenvalues beyond the margin);
    analysis_lmi returns it moved inside (analysis_ipm.restore_margin): every block of (A) at
    the returned (P, γ), assembled independently (lmi.analysis_block), is negative definite,
    and γ is still the norm to 2e-7."""

    Acl, Bcl, E1k, E2k = _loop(10 + seed, M=3 + seed, dead=[(0, 1)])
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    status, x, _ = reduced_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), {**BASE, **DEFAULTS.clarabel.fast_analysis_options}, None)
    lmi_ = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    assert status == "optimal"
    assert np.linalg.eigvalsh(lmi_.C + lmi_.adj(x))[:, 0].min() < -mu
    g, P, info = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True, structured=False))
    assert info.method == "clarabel" and nu <= g <= nu * (1 + 2e-7)
    top = max(np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, g))[-1]
              for k in range(len(P)))
    assert top < 0


def test_restore_margin_keeps_inside_points_and_tightens_gamma():
    """restore_margin: a point inside (A) with its margin is returned as it is; a point pushed
    outside comes back with every Z_k ≽ 0 (numpy eigenvalues) and the least γ² for its P:
    some block is singular there, and a γ² 1e-6 smaller is outside again."""

    Acl, Bcl, E1k, E2k = _loop(21, M=4, dead=[(1, 0)])
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    g, P, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True))
    lmi_ = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    a, b, _ = lmi_.pairs
    y = np.concatenate([P[:, a, b].ravel(), [g * g]])
    assert lmi_.restore_margin(y) is y

    def zmin(v):
        return np.linalg.eigvalsh(lmi_.C + lmi_.adj(v))[:, 0].min()

    out = y.copy()
    out[:-1] *= 1 - 1e-4                     # P shrunk: the state blocks lose their margin
    assert zmin(out) < 0
    back = lmi_.restore_margin(out)
    assert zmin(back) >= 0
    assert zmin(back) <= 1e-9 * g * g
    lower = back.copy()
    lower[-1] *= 1 - 1e-6
    assert zmin(lower) < 0
