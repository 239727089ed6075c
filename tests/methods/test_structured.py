"""The structured analysis method (mrdesign.methods.structured): its Schur complement and block
factor against dense algebra, its optimum against Clarabel and the lifted norm, its point
checked by numpy eigenvalues, and the fallback to Clarabel."""


import numpy as np
import pytest

from mrdesign.methods import structured as AI
from mrdesign.solvers import ckernel
from mrdesign.lmi.blocks import margin_for
from mrdesign.methods import analysis as SA
from mrdesign.plant.lifting import lifted_norm

from tests.support import random_periodic
from mrdesign.settings import DEFAULTS
from tests.support import ROOT
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import Hints
from mrdesign.lmi.analysis import AnalysisLMI
from mrdesign.errors import SolverError

#: the structured method for every loop size (N = 3 here)
ANY_SIZE = DEFAULTS.replace(structured={"min_states": 1})
#: ... without its last form (the Riccati-scaled one), for tests of the forms before it
NO_RICCATI = ANY_SIZE.replace(structured={"riccati": False})


def _dense_G(L: AnalysisLMI) -> np.ndarray:
    """The columns A_i of 𝒜*, each (M, s, s) flattened."""
    cols = []
    for i in range(L.nv):
        e = np.zeros(L.nv)
        e[i] = 1.0
        cols.append(L.adj(e).ravel())
    return np.stack(cols, axis=1)


def _problem(seed: int, M: int = 5, N: int = 3, nd: int = 2, p: int = 2):
    rng = np.random.default_rng(seed)
    return random_periodic(rng, M, N, nd, p, rho=0.85)


@pytest.mark.parametrize("seed", range(3))
def test_adjoint_and_schur_complement_match_dense_algebra(seed):
    Acl, Bcl, E1k, E2k = _problem(seed)
    L = AnalysisLMI(Acl, Bcl, E1k, E2k, 1e-6)
    G = _dense_G(L)
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((L.M, L.s, L.s))
    X = X + np.swapaxes(X, 1, 2)
    # 𝒜 is the adjoint of 𝒜*
    assert np.allclose(L.op(X), G.T @ X.ravel(), atol=1e-12)
    R = rng.standard_normal((L.M, L.s, L.s))
    U = R @ np.swapaxes(R, 1, 2) + np.eye(L.s)
    H = np.stack([G.T @ (U @ G[:, i].reshape(L.M, L.s, L.s) @ U).ravel()
                  for i in range(L.nv)], axis=1)
    r = rng.standard_normal(L.nv)
    x = AI.schur(L, U, DEFAULTS.structured.ridge)(r)
    assert np.linalg.norm(H @ x - r) <= 1e-9 * np.linalg.norm(r)


def test_block_factor_refuses_too_few_blocks():
    with pytest.raises(SolverError):
        AI.BlockCyclic(np.ones((2, 1, 1)), np.zeros((2, 1, 1)), np.zeros(2), 1.0)


@pytest.mark.parametrize("seed", range(3))
def test_optimum_matches_clarabel_and_the_lifted_norm(seed):
    Acl, Bcl, E1k, E2k = _problem(10 + seed, M=6)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    g2, P, its, _, zmin = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu))
    g_clarabel, _, _ = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True))
    assert abs(np.sqrt(g2) - g_clarabel) <= 1e-6 * g_clarabel
    assert abs(np.sqrt(g2) - nu) <= 1e-5 * nu
    assert 0 < its <= DEFAULTS.hsd.max_iter
    # the point itself, by numpy eigenvalues: every block of the LMI and every P_k
    L = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    y = np.concatenate([P[:, L.pairs[0], L.pairs[1]].ravel(), [g2]])
    Z = L.C + L.adj(y)
    assert np.isclose(np.linalg.eigvalsh(Z)[:, 0].min(), zmin)
    assert zmin >= -0.5 * mu
    for k in range(L.M):
        blk = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, np.sqrt(g2))
        assert np.linalg.eigvalsh(blk)[-1] < 0
    assert np.linalg.eigvalsh(P)[:, 0].min() > 0


@pytest.mark.parametrize("M", [1, 2])
def test_a_short_period_is_solved_repeated(M):
    """M < 3 has no block-cyclic Schur complement: the loop is solved repeated to period
    r·M ≥ 3, and the averaged P (of period M) is a point of the period-M LMI at the same
    optimum: γ at Clarabel's and the exact norm, every block negative by numpy."""
    Acl, Bcl, E1k, E2k = _problem(30 + M, M=M)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    g2, P, _, _, zmin = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu))
    assert P.shape == (M, 3, 3)
    g_clarabel, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True))
    assert info.method == "clarabel"
    assert abs(np.sqrt(g2) - g_clarabel) <= 1e-6 * g_clarabel
    assert abs(np.sqrt(g2) - nu) <= 1e-5 * nu
    assert zmin >= -0.5 * mu
    for k in range(M):
        assert np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, np.sqrt(g2)))[-1] < 0
    _, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True))
    assert info.method == "structured"


def test_the_noise_scaled_form_has_the_same_optimum():
    """With the noise inputs scaled by s = 2^-j (γ ≈ 100 here, s = 1/128) the method solves
    the same set of P: the same γ, and its P satisfies the unscaled LMI by numpy."""
    Acl, Bcl, E1k, E2k = _problem(40, M=6)
    Bcl, E2k = 40.0 * Bcl, 40.0 * E2k
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    s = AI.noise_scale(nu)
    assert s == 2.0 ** -np.round(np.log2(nu)) and s < 1 / 50
    assert AI.noise_scale(0.5) == 1.0
    mu = margin_for(nu)
    for scale in (1.0, s):
        g2, P, _, _, zmin = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), scale=scale)
        assert abs(np.sqrt(g2) - nu) <= 1e-5 * nu
        assert zmin >= -0.5 * mu
        for k in range(6):
            blk = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, np.sqrt(g2))
            assert np.linalg.eigvalsh(blk)[-1] < 0


@pytest.mark.parametrize("scaling, method", [(True, "structured (noise-scaled)"),
                                             (False, "clarabel after structured")])
def test_a_failed_structured_solve_is_tried_noise_scaled(monkeypatch, scaling, method):
    Acl, Bcl, E1k, E2k = _problem(41, M=6)
    Bcl, E2k = 40.0 * Bcl, 40.0 * E2k
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    real, scales = AI.analysis, []

    def plain_fails(*args, scale=1.0, **kwargs):
        scales.append(scale)
        if scale == 1.0:
            raise SolverError("structured method", "stalled", "stalled")
        return real(*args, scale=scale, **kwargs)
    monkeypatch.setattr(AI, "analysis", plain_fails)
    st = NO_RICCATI.replace(structured={"noise_scaling": scaling})
    g, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=st, hints=Hints(stable=True))
    assert info.method == method and abs(g - nu) <= 1e-5 * nu
    assert scales == ([1.0, AI.noise_scale(nu)] if scaling else [1.0])
    if scaling:                       # the scaled form first once it was the one that worked
        scales.clear()
        SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=st, hints=Hints(stable=True, structured_first="structured (noise-scaled)"))
        assert scales == [AI.noise_scale(nu)]


def test_analysis_lmi_uses_it_for_large_problems(monkeypatch):
    """From structured.min_states on (here forced by structured.min_states = 1; with N = 3 the method runs in C
    when the kernel is built), with or without the compiled kernel."""
    Acl, Bcl, E1k, E2k = _problem(20, M=6)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    g0, _, info0 = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True))
    assert info0.method == "clarabel"            # small: below structured.min_states
    monkeypatch.setenv(ckernel.ENV, "numpy")
    gn, _, infon = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True))
    assert infon.method == "structured" and abs(gn - g0) <= 1e-6 * g0
    monkeypatch.delenv(ckernel.ENV)
    g1, P1, info1 = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True))
    assert info1.method == "structured" and info1.status == "optimal"
    assert abs(g1 - g0) <= 1e-6 * g0
    # not for the full problem (an unstable or unknown loop), nor with explicit settings
    _, _, info2 = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=False))
    assert info2.method == "clarabel"


def test_failure_falls_back_to_clarabel(monkeypatch):
    Acl, Bcl, E1k, E2k = _problem(21, M=6)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)

    def broken(*args, **kwargs):
        raise SolverError("structured method", "stalled", "no convergence in 30 iterations")

    monkeypatch.setattr(AI, "analysis", broken)
    g, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True))
    assert info.method == "clarabel after structured" and abs(g - nu) <= 1e-5 * nu
    _, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True, structured=False))
    assert info.method == "clarabel"


def test_a_point_short_of_the_margin_is_not_used(monkeypatch):
    Acl, Bcl, E1k, E2k = _problem(22, M=6)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    real = AI.analysis

    def short(*args, **kwargs):
        g2, P, its, t, _ = real(*args, **kwargs)
        return g2, P, its, t, -1.0                # an LMI block violated by 1
    monkeypatch.setattr(AI, "analysis", short)
    _, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=NO_RICCATI, hints=Hints(stable=True))
    assert info.method == "clarabel after structured"


@pytest.mark.parametrize("excess, method", [(0.5, "structured"), (3.0, "structured"),
                                             (30.0, "clarabel after structured")])
def test_a_point_above_the_optimum_is_used_within_its_tolerance(monkeypatch, excess, method):
    """A structured point whose γ exceeds the exact norm by less than
    analysis.structured_gamma_rtol (1e-4) is used; by more, the other forms are tried, and when none
    does better the best point within analysis.structured_keep_rtol (1e-3) is used; beyond that
    Clarabel solves the problem."""
    Acl, Bcl, E1k, E2k = _problem(23, M=6)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    real = AI.analysis
    assert DEFAULTS.analysis.structured_gamma_rtol == 1e-4 and DEFAULTS.analysis.structured_keep_rtol == 1e-3

    def high(*args, **kwargs):
        g2, P, its, t, zmin = real(*args, **kwargs)
        return (nu * (1 + excess * DEFAULTS.analysis.structured_gamma_rtol)) ** 2, P, its, t, zmin
    monkeypatch.setattr(AI, "analysis", high)
    g, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=NO_RICCATI, hints=Hints(stable=True))
    assert info.method == method
    if method == "structured":
        assert g == pytest.approx(nu * (1 + excess * 1e-4), rel=1e-12)
    else:
        assert abs(g - nu) <= 1e-5 * nu


def test_algorithm1_with_the_structured_analysis(monkeypatch):
    """A loop with N = 10 states (n = 5, M = 6) runs Algorithm 1 with every analysis by the
    structured method: its γ history is non-increasing and falls, the design verifies, and its
    analysis γ equal the exact norms of the iterates. Against the same run with Clarabel's
    analyses: both analyse the same initial gains, and there the two methods agree at the
    analysis tolerance. After that the runs follow different points of each analysis' optimal
    face (their P differ, so their Problem 1 proposals do), and rounding decides which path
    ends lower: only what holds for each path is asserted."""
    import sys

    from mrdesign.design.algorithm import synthesize
    from mrdesign.spec import spec_from_dict

    sys.path.insert(0, str(ROOT / "bench"))
    from run import random_spec

    spec = spec_from_dict(random_spec(5, 6, 501))
    a = synthesize(spec, iterations=4)
    b = synthesize(spec, iterations=4,                        # Clarabel's analyses only
                   settings=DEFAULTS.replace(algorithm={"structured_give_up": 0}))
    assert dict(a.methods["analysis"]) == {"structured": 5}
    assert dict(b.methods["analysis"]) == {"clarabel": 5}
    for r in (a, b):
        assert r.ok
        h = np.array(r.gamma_history)
        assert np.all(np.diff(h) <= DEFAULTS.algorithm.accept_rtol * h[:-1])
        assert h[-1] < h[0]
        np.testing.assert_allclose(r.gamma_lmi_history, r.gamma_history, rtol=1e-5)
    # the same initial gains (Theorems 5.2, 5.3), so the same exact norm, and both analyses of
    # that one loop within the certificate's tolerance of each other
    np.testing.assert_allclose(a.gamma_history[0], b.gamma_history[0], rtol=1e-9)
    np.testing.assert_allclose(a.gamma_lmi_history[0], b.gamma_lmi_history[0],
                               rtol=DEFAULTS.verify.certificate_rtols[1])


@pytest.mark.parametrize("fails, expect", [
    # every call fails: given up after algorithm.structured_give_up (2), Clarabel alone after that
    (lambda i: True, {"clarabel after structured": 2, "clarabel": 3}),
    # every second call fails: a success resets the count, it is never given up
    (lambda i: i % 2 == 0, {"clarabel after structured": 3, "structured": 2}),
])
def test_algorithm1_gives_up_a_failing_structured_method(monkeypatch, fails, expect):
    """The structured method stalling on every analysis of a run (the n = 12 sweep case) is
    not tried again after two consecutive failures; the design is the same as Clarabel's."""
    import sys

    from mrdesign.design.algorithm import synthesize
    from mrdesign.spec import spec_from_dict

    assert DEFAULTS.algorithm.structured_give_up == 2
    sys.path.insert(0, str(ROOT / "bench"))
    from run import random_spec

    real, calls = AI.analysis, []

    def flaky(*args, **kwargs):
        calls.append(1)
        if fails(len(calls) - 1):
            raise SolverError("structured method", "stalled", "stalled at a relative gap of 1.2e-04")
        return real(*args, **kwargs)

    monkeypatch.setattr(AI, "analysis", flaky)
    spec = spec_from_dict(random_spec(5, 6, 501))
    # one structured solve per analysis (no noise-, congruence- or Riccati-scaled try, no line
    # search whose gains are analysed first): counts are calls
    a = synthesize(spec, iterations=4, settings=DEFAULTS.replace(structured={"noise_scaling": False, "congruence": False, "riccati": False}, algorithm={"extrapolation_steps": 0}))
    assert dict(a.methods["analysis"]) == expect
    assert len(calls) == sum(v for k, v in expect.items() if "structured" in k)
    assert a.ok


@pytest.mark.parametrize("kernel", ["c", "numpy"])
def test_a_stalled_dual_still_gives_the_primal_optimum(kernel, monkeypatch):
    """The first analysis of the corpus' L-1011 model (bench/plants/ac6.yaml, N = 14): the
    dual residual of the normal-equation steps grows while the primal point converges, so the
    gap stops near 2e-6 and the stopping rule (1e-6) is never met. The last point within
    hsd.reltol_ok and hsd.dtol_ok is returned, at the exact norm to 1e-5 and inside the LMI
    (numpy eigenvalues); with those tolerances as tight as the rule's, the method fails."""
    from mrdesign.plant.periodic import closed_loop
    from mrdesign.spec import load_spec
    from tests.support import first_step

    if kernel == "c" and not ckernel.available():
        pytest.skip("the C extension is not built")
    if kernel == "numpy":
        monkeypatch.setenv(ckernel.ENV, "numpy")
    plant, E1k, E2k, F, L, _, nu = first_step(load_spec(ROOT / "bench/plants/ac6.yaml"))
    Acl, Bcl = closed_loop(plant, F, L)
    mu = margin_for(nu)
    g2, P, its, _, zmin = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu))
    assert nu * (1 - 1e-9) <= np.sqrt(g2) <= nu * (1 + 1e-5) and zmin >= 0
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    assert np.linalg.eigvalsh(lmi.C + lmi.adj(lmi.pack(P, g2)))[:, 0].min() >= 0
    strict = DEFAULTS.replace(hsd={"reltol_ok": DEFAULTS.hsd.reltol, "dtol_ok": DEFAULTS.hsd.dtol})
    with pytest.raises(SolverError):
        AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), strict)


def test_a_solver_point_outside_the_lmi_is_moved_inside_before_it_is_returned(monkeypatch):
    """A Clarabel point outside (A) by its tolerance can claim a γ below the exact norm (the
    corpus' tg1 at h = 0.5 ms: 16.2 against 24.3). Every point analysis_lmi returns from the
    full problems is moved inside: here Clarabel's point is spoiled (P shrunk by 1 %, γ² by
    10 %: outside, below the norm), and the returned one is feasible by numpy at a γ at or
    above the norm."""
    from mrdesign.solvers import ladder

    Acl, Bcl, E1k, E2k = _problem(42, M=6)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    real = ladder.conic_with_remedies

    def spoiled(data, *args, **kwargs):
        x, info = real(data, *args, **kwargs)
        M, N, _ = Acl.shape
        x = x.copy()
        x[:M * N * (N + 1) // 2] *= 0.99
        x[M * N * (N + 1) // 2] *= 0.9
        return x, info
    monkeypatch.setattr(SA, "conic_with_remedies", spoiled)
    g, P, _ = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=False))
    assert g >= nu * (1 - 1e-9)
    for k in range(6):
        assert np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, g))[-1] < 0


def _large_gamma_loop_where_only_congruence_forms_solve(monkeypatch):
    """A loop with γ ≈ 100 (seed 43, noise inputs x 40), its exact norm, and the list that
    records, per structured solve, whether it ran in congruence coordinates (with a margin):
    the plain and noise-scaled forms are forced to fail."""
    Acl, Bcl, E1k, E2k = _problem(43, M=6)
    Bcl, E2k = 40.0 * Bcl, 40.0 * E2k
    real, forms = AI.analysis, []

    def only_with_margin(lmi, *args, **kwargs):
        forms.append(lmi.margin is not None)
        if lmi.margin is None:
            raise SolverError("structured method", "stalled", "stalled")
        return real(lmi, *args, **kwargs)
    monkeypatch.setattr(AI, "analysis", only_with_margin)
    return (Acl, Bcl, E1k, E2k), lifted_norm(Acl, Bcl, E1k, E2k), forms


def test_the_congruence_scaled_form_solves_where_the_others_fail(monkeypatch):
    """With the plain and noise-scaled structured forms failing (forced), the structured
    method in the coordinates of the previous analysis' P (here Clarabel's P of the same loop,
    perturbed by 10 %) is used: γ at the exact norm, its P feasible by numpy in the original
    coordinates. Without a previous P, or with structured.congruence off, the Riccati-scaled form
    would be next: with that off too, Clarabel solves it."""
    (Acl, Bcl, E1k, E2k), nu, forms = _large_gamma_loop_where_only_congruence_forms_solve(
        monkeypatch)
    _, P_ref, _ = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True, structured=False))
    P_ref = P_ref * 1.1
    g, P, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True, P_prev=P_ref))
    assert info.method == "structured (congruence-scaled)" and forms == [False, False, True]
    assert abs(g - nu) <= 1e-5 * nu
    for k in range(6):
        assert np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, g))[-1] < 0
    no_riccati = ANY_SIZE.replace(structured={"riccati": False})
    for settings, P_prev in ((no_riccati, None), (no_riccati.replace(structured={"congruence": False}), P_ref)):
        _, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=settings,
                                     hints=Hints(stable=True, P_prev=P_prev))
        assert info.method == "clarabel after structured"


def test_the_riccati_scaled_form_and_the_best_point_short_of_the_optimum(monkeypatch):
    """With the plain and noise-scaled forms failing and no previous P, the structured method
    in the coordinates of the periodic Riccati solution is used: γ at the exact norm, its P
    feasible by numpy. When no point counts as optimal (analysis.structured_gamma_rtol 0) the best
    one within analysis.structured_keep_rtol is used, with its form; with that 0 too, Clarabel's."""
    (Acl, Bcl, E1k, E2k), nu, forms = _large_gamma_loop_where_only_congruence_forms_solve(
        monkeypatch)
    g, P, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True))
    assert info.method == "structured (Riccati-scaled)" and forms == [False, False, True]
    assert abs(g - nu) <= 1e-5 * nu
    for k in range(6):
        assert np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, g))[-1] < 0
    strict = ANY_SIZE.replace(analysis={"structured_gamma_rtol": 0.0})
    g2, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=strict, hints=Hints(stable=True))
    assert info.method == "structured (Riccati-scaled)" and nu < g2 <= nu * (1 + 1e-3)
    _, _, info = SA.analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=strict.replace(analysis={"structured_keep_rtol": 0.0}), hints=Hints(stable=True))
    assert info.method == "clarabel after structured"


def test_blas_threads_for_large_blocks_and_shared_by_processes(monkeypatch):
    """One thread by default; large blocks take structured.threads (0: the cores), small ones one;
    several processes side by side share the cores, a set structured.threads is kept; the compiled
    method's two chains take two threads unless the processes side by side use the cores."""
    import os

    from mrdesign.linalg.blas import blas_threads, chain_threads, shared_threads

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert blas_threads(DEFAULTS, 10 ** 6) == 1
    big = (60, 78)                          # m60-n6's loop: M = 60 blocks of 78 unknowns
    assert 60 * 78 ** 3 >= DEFAULTS.hsd.threads_from > 12 * 36 ** 3
    assert chain_threads(DEFAULTS, *big) == 2 and chain_threads(DEFAULTS, 12, 36) == 1
    assert chain_threads(shared_threads(DEFAULTS, 2), *big) == 1
    assert shared_threads(DEFAULTS, 4).structured.threads == DEFAULTS.structured.threads
    assert chain_threads(DEFAULTS.replace(hsd={"threads": 8}), *big) == 2
    auto = DEFAULTS.replace(structured={"threads": 0})
    assert blas_threads(auto, DEFAULTS.structured.threads_from - 1) == 1
    assert blas_threads(auto, DEFAULTS.structured.threads_from) == 2
    assert blas_threads(DEFAULTS.replace(structured={"threads": 3}), 10 ** 6) == 3
    assert shared_threads(auto, 2).structured.threads == 1
    assert shared_threads(auto, 1) is auto
    two = DEFAULTS.replace(structured={"threads": 2})
    assert shared_threads(two, 8).structured.threads == 2
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert chain_threads(DEFAULTS, *big) == 1


@pytest.mark.skipif(not ckernel.available(), reason="the C kernel is not built")
def test_the_threaded_schur_complement_gives_the_same_optimum():
    """The compiled method with its BLAS on two threads (every block counted large): the
    same γ as on one, at the exact norm."""
    Acl, Bcl, E1, E2 = _problem(11, M=6, N=8, nd=2, p=3)
    g = lifted_norm(Acl, Bcl, E1, E2)
    mu = margin_for(g, DEFAULTS.lmi.margin_rel)
    one = DEFAULTS.replace(structured={"threads": 1})
    two = DEFAULTS.replace(structured={"threads": 2, "threads_from": 1})
    g1 = np.sqrt(AI.analysis(AnalysisLMI(Acl, Bcl, E1, E2, mu), one)[0])
    g2 = np.sqrt(AI.analysis(AnalysisLMI(Acl, Bcl, E1, E2, mu), two)[0])
    assert g1 == pytest.approx(g, rel=1e-6) and g2 == pytest.approx(g1, rel=1e-7)
