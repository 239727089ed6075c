"""Ill-conditioned analyses: the reduced analysis solved again in congruence-scaled
coordinates (mrdesign.methods.analysis.congruence_analysis), the point moved inside by the least γ² along
the state blocks' direction (mrdesign.methods.structured.restore_state_blocks), Problem 1's barrier
retried in scaled form, and Algorithm 1's convergence rule for refused proposals."""


import numpy as np
import pytest

from mrdesign.solvers import barrier
from mrdesign.design import algorithm, run
from mrdesign.methods import analysis as SA
from mrdesign.methods.initial import initial_feedback, initial_observer
from mrdesign.methods.problem1 import problem1_barrier
from mrdesign.solvers.conic import OPTIMAL
from mrdesign.plant.lifting import lifted_norm
from mrdesign.methods.analysis import analysis_lmi, congruence_analysis, reduced_analysis
from mrdesign.lmi.analysis import congruence
from mrdesign.lmi.blocks import margin_for
from mrdesign.settings import DEFAULTS

from tests.support import random_periodic
from tests.support import SPECS
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import Hints
from mrdesign.lmi.analysis import AnalysisLMI
from mrdesign.lmi.problem1 import Problem1
from mrdesign.errors import SolverError

SETTINGS = {**DEFAULTS.clarabel.analysis_options, **DEFAULTS.clarabel.fast_analysis_options}


def _ill_loop(seed, scale=100.0, M=6, N=4, nd=3, p=2):
    """A random stable loop, half its state evaluated, in coordinates x = S_k ξ with S_k
    diagonal from 1/scale to scale: the same norm, a P whose eigenvalues span ~10 decades."""
    rng = np.random.default_rng(seed)
    Acl, Bcl, E1k, E2k = random_periodic(rng, M, N, nd, p, rho=0.9)
    E1k = E1k.copy()
    E1k[:, :, N // 2:] = 0.0
    S = np.array([np.diag(scale ** np.linspace(-1, 1, N) * (1 + 0.3 * np.sin(k)))
                  for k in range(M)])
    Si = np.linalg.inv(S)
    nxt = (np.arange(M) + 1) % M
    return Si[nxt] @ Acl @ S, Si[nxt] @ Bcl, E1k @ S, E2k


def _zmin(Acl, Bcl, E1k, E2k, mu, P, g2):
    lmi_ = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    return float(np.linalg.eigvalsh(lmi_.C + lmi_.adj(lmi_.pack(P, g2)))[:, 0].min())


def test_congruence_normalises_P_and_floors_indefinite_ones():
    rng = np.random.default_rng(3)
    G = rng.normal(size=(5, 4, 4))
    P = G @ np.swapaxes(G, 1, 2) + np.diag([1e-6, 1, 1e3, 1e5])
    T, Ti = congruence(P)
    np.testing.assert_allclose(np.swapaxes(T, 1, 2) @ P @ T, np.broadcast_to(np.eye(4), P.shape),
                               atol=1e-9)
    np.testing.assert_allclose(T @ Ti, np.broadcast_to(np.eye(4), P.shape), atol=1e-9)
    # an indefinite P: its eigenvalues raised to floor times the largest, T still invertible
    P[0] -= 2.0 * np.linalg.eigvalsh(P[0])[0] * np.eye(4) + 10 * np.eye(4)
    T, Ti = congruence(P, floor=1e-6)
    assert np.all(np.isfinite(T)) and np.linalg.cond(T[0]) <= 1.01e3
    np.testing.assert_allclose(T @ Ti, np.broadcast_to(np.eye(4), P.shape), atol=1e-9)


def test_the_margin_matrix_form_equals_the_scalar_margin():
    Acl, Bcl, E1k, E2k = _ill_loop(0, scale=3.0)
    s = Acl.shape[1] + Bcl.shape[2]
    for p_cones in (False, True):
        q, A, b, sizes = AnalysisLMI(Acl, Bcl, E1k, E2k, 1e-6).conic(p_cones)
        q2, A2, b2, sizes2 = AnalysisLMI(Acl, Bcl, E1k, E2k, 1e-6, np.broadcast_to(np.eye(s), (6, s, s))).conic(p_cones)
        np.testing.assert_array_equal(q, q2)
        np.testing.assert_array_equal(A.data, A2.data)
        np.testing.assert_allclose(b, b2, rtol=0, atol=1e-15)
        assert sizes == sizes2


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_an_ill_conditioned_analysis_is_solved_in_scaled_coordinates(seed):
    """P's eigenvalues from ~1e-5 to ~1e6: Clarabel's point moved inside along the identity-
    shaped direction costs γ more than 1e-4; the scaled solve gives a point inside (A) with its
    margin (numpy) within 2e-5 of the exact norm."""
    Acl, Bcl, E1k, E2k = _ill_loop(seed)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    status, x, _ = reduced_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), SETTINGS, None)
    plain = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    moved = plain.restore_margin(x) if x is not None else None
    assert status != OPTIMAL or moved is None or np.sqrt(moved[-1]) > nu * (1 + 1e-4)
    g, P, info = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True, structured=False))
    assert info.method == "clarabel (congruence-scaled)"
    assert nu <= g <= nu * (1 + 2e-5)
    assert _zmin(Acl, Bcl, E1k, E2k, mu, P, g * g) >= 0
    assert np.linalg.eigvalsh(P)[:, 0].min() >= mu


def test_congruence_analysis_from_a_poor_reference_still_certifies():
    """From P_ref = I (no information) the scaled problem is the plain one: its point, if any,
    is inside (A) by numpy and its γ is an upper bound of the exact norm."""
    Acl, Bcl, E1k, E2k = _ill_loop(1, scale=10.0)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    P_ref = np.broadcast_to(np.eye(Acl.shape[1]), Acl.shape).copy()
    status, y, _, P_raw = congruence_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), P_ref, SETTINGS)
    assert status == OPTIMAL and P_raw.shape == Acl.shape
    plain = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    P, g2 = plain.unpack(y)
    assert np.sqrt(g2) >= nu * (1 - 1e-9)
    assert _zmin(Acl, Bcl, E1k, E2k, mu, P, g2) >= 0


@pytest.mark.parametrize("better", [False, True])
def test_congruence_passes_stop_after_one_that_did_not_improve(monkeypatch, better):
    """Passes that improve the best point but stay above the norm's tolerance go on to
    analysis.congruence_passes; a pass that solved and did not improve an optimal point ends them (the
    n = 12 sweep row: two more passes of 30 s each, both worse). The point kept is the best."""
    Acl, Bcl, E1k, E2k = _ill_loop(0)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    # Clarabel's reduced point, moved inside: optimal, above nu (1 + 1e-4) for a gamma_ref
    # set below the norm, so the passes start
    status, x, _ = reduced_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), SETTINGS, None)
    assert status == OPTIMAL
    first = AnalysisLMI(Acl, Bcl, E1k, E2k, mu).restore_margin(x)
    g_first = float(np.sqrt(first[-1]))
    ref = g_first / 1.01
    monkeypatch.setattr(SA, "margin_for", lambda g, rel=None: mu)       # the same μ as `first`
    calls = []

    def fake(lmi, P_ref, options, gamma_ref=1.0, settings=None):
        calls.append(1)
        y = first.copy()
        y[-1] *= (1 - 1e-3 * len(calls)) ** 2 if better else (1 + 1e-3 * len(calls)) ** 2
        return OPTIMAL, y, 0.0, P_ref

    monkeypatch.setattr(SA, "congruence_analysis", fake)
    g, P, info = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), ref, hints=Hints(stable=True, structured=False))
    if better:
        assert len(calls) == DEFAULTS.analysis.congruence_passes
        assert g == pytest.approx(g_first * (1 - 1e-3 * DEFAULTS.analysis.congruence_passes), rel=1e-12)
        assert info.method == "clarabel (congruence-scaled)"
    else:
        assert len(calls) == 1
        assert g == pytest.approx(g_first, rel=1e-12) and info.method == "clarabel"


def test_restore_state_blocks_gives_the_least_gamma_of_its_P():
    """A point outside (A) (a solver's) is moved inside: every block ≽ 0 by numpy, its γ² is
    the least for its P (lowering it by 1e-9 relative leaves (A)), and it is an upper bound
    of the exact norm."""
    Acl, Bcl, E1k, E2k = _ill_loop(2, scale=3.0)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    _, x, _ = reduced_analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), SETTINGS, None)
    lmi_ = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    x = x.copy()
    x[-1] *= 1 - 1e-4                        # now certainly outside
    assert np.linalg.eigvalsh(lmi_.C + lmi_.adj(x))[:, 0].min() < 0
    y = lmi_.restore_state_blocks(x)
    assert np.linalg.eigvalsh(lmi_.C + lmi_.adj(y))[:, 0].min() >= 0
    assert nu <= np.sqrt(y[-1]) <= nu * (1 + 1e-4)
    lower = y.copy()
    lower[-1] *= 1 - 1e-9
    assert np.linalg.eigvalsh(lmi_.C + lmi_.adj(lower))[:, 0].min() < 0
    # and inside() refuses a point far outside (A) rather than bumping its γ²
    assert lmi_.inside(np.full_like(x, -1.0)) is None


def test_inside_raises_gamma_only_for_rounding():
    Acl, Bcl, E1k, E2k = _ill_loop(0, scale=1.0)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    mu = margin_for(nu)
    g, P, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True))
    lmi_ = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    y = lmi_.pack(P, g * g)
    assert lmi_.inside(y) is y or np.array_equal(lmi_.inside(y), y)
    tight = lmi_.least_gamma2(y)
    y2 = lmi_.pack(P, tight * (1 - 1e-11))   # just outside, in the γ block only
    out = lmi_.inside(y2)
    assert out is not None and tight * (1 - 1e-11) < out[-1] <= tight * (1 + 1e-8)
    y3 = lmi_.pack(P, tight * (1 - 1e-3))    # outside by far more than rounding
    assert lmi_.inside(y3) is None


def test_problem1_barrier_retry_in_scaled_form_gives_the_same_optimum(monkeypatch):
    """When the barrier's start fails ("not strictly feasible") the blocks are solved after the
    congruence diag(T_k, I, T_j), with the margin μ/2 on (A)'s rows and none on P_j: forced
    here on the paper's first Problem 1, the optimal γ_k² agree with the direct solve to 1e-5
    relative (the margin on P_j moves them by up to ~2e-6 there)."""
    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.spec import load_spec

    plant, _, E1k, E2k = plant_from_spec(load_spec(SPECS / "paper.yaml"))
    F, _, _ = initial_feedback(plant, E1k, E2k, "clarabel")
    L, _, _ = initial_observer(plant, "clarabel")
    from mrdesign.plant.periodic import closed_loop
    Acl, Bcl = closed_loop(plant, F, L)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    _, P, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, hints=Hints(stable=True))
    ks = [k for k in range(plant.M) if plant.T[k].any() or plant.S[k].any()]
    direct = problem1_barrier(Problem1(plant, E1k, E2k, P, nu, F, L), ks)
    real = barrier.problem1_blocks
    calls = []

    def first_fails(*args, **kw):
        calls.append(args[0])
        if len(calls) == 1:
            raise SolverError("barrier method", "infeasible_start", "the old gains")
        return real(*args, **kw)

    monkeypatch.setattr(barrier, "problem1_blocks", first_fails)
    retried = problem1_barrier(Problem1(plant, E1k, E2k, P, nu, F, L), ks)
    assert len(calls) == 2
    # the scaled slack's P_j blocks are the identity (T'P_jT = I)
    n2, nd = 2 * plant.N_d, plant.n_d
    np.testing.assert_allclose(calls[1][:, n2 + nd:, n2 + nd:],
                               np.broadcast_to(np.eye(n2), (len(ks), n2, n2)), atol=1e-8)
    for k in ks:
        # a larger set (less margin): never higher, beyond the barrier's tolerance, and
        # lower by the margin's effect only
        assert retried[k][2] <= direct[k][2] * (1 + 1e-7)
        assert abs(retried[k][2] - direct[k][2]) <= 1e-5 * abs(direct[k][2])


def _converged_run(monkeypatch, excess):
    """One paper iteration with every proposal's exact norm set to γ (1 + excess)."""
    from mrdesign.spec import load_spec

    real_norm = run.Run.norm
    state = {"gamma": None}

    def norm(self, F, L):
        g = real_norm(self, F, L)
        if state["gamma"] is None:
            state["gamma"] = g
            return g
        return state["gamma"] * (1 + excess)

    real_peak = run.Run.peak

    def peak(self, F, L, hint=None):
        return norm(self, F, L), real_peak(self, F, L, hint)[1]

    monkeypatch.setattr(run.Run, "norm", norm)
    monkeypatch.setattr(run.Run, "peak", peak)
    return algorithm.synthesize(load_spec(SPECS / "paper.yaml"), iterations=1)


def test_a_solved_problem1_without_decrease_ends_the_run_at_once(monkeypatch):
    r = _converged_run(monkeypatch, 1e-6)
    tried = [(t["backend"], t["P"], t["outcome"]) for t in r.retries if t["step"] == "problem1"]
    # the barrier's solve from the analysis P, refused as converged; the centred P's solve
    # likewise; no Clarabel setting, no SCS on a P already settled
    assert tried and all(o == "refused, converged" for _, _, o in tried)
    assert len({p for _, p, _ in tried}) == len(tried)
    assert "cvxpy-scs" not in {b for b, _, _ in tried}
    assert r.status == "converged" and "has converged" in r.stop_reason   # not trouble


def test_refused_proposals_do_not_go_to_scs(monkeypatch):
    r = _converged_run(monkeypatch, 1e-3)
    tried = [(t["backend"], t["outcome"]) for t in r.retries if t["step"] == "problem1"]
    assert ("clarabel", "refused") in tried          # Clarabel's settings are still tried
    assert all(b != "cvxpy-scs" for b, _ in tried)   # SCS is for failures only
    assert r.status == "stopped_early"


def test_analyze_tries_the_reduced_analysis_when_the_full_one_does_not_certify(monkeypatch):
    """analyze's second route: when the full analysis gives no P that certifies
    (forced: it fails, and every certificate LMI fails too), the reduced analysis of the stable
    loop is solved and its P, checked in numpy, certifies the lifted norm within 1e-4."""
    from mrdesign.checks import verify as analysis
    from mrdesign.errors import SolverError

    Acl, Bcl, E1k, E2k = _ill_loop(0)
    stab = analysis.StabilityReport(None, None,
                                    analysis.spectral_radius(analysis.monodromy(Acl)))
    real, calls = analysis.analysis_lmi, []

    def analysis_lmi(*a, hints=analysis.Hints(), **k):
        calls.append(hints.stable)
        if not hints.stable:
            raise SolverError("analysis LMI (A)", "numerical_error")
        return real(*a, hints=hints, **k)

    def no_certificate_lmi(*a, **k):
        raise SolverError("certificate LMI (A)", "numerical_error")

    monkeypatch.setattr(analysis, "analysis_lmi", analysis_lmi)
    monkeypatch.setattr(analysis, "certificate_lmi", no_certificate_lmi)
    r = analysis.analyze_loop(Acl, Bcl, E1k, E2k, stab, [], rtol=1e-4)
    assert calls == [False, True]
    assert r.certificate.valid and r.certificate.status.startswith("analysis P")
    nu = r.lifted_hinf_norm
    assert nu <= r.certificate.gamma <= nu * (1 + 1e-4)


def test_problem1s_ladder_is_one_list_in_its_order():
    """methods.problem1.problem1_attempts is the order Algorithm 1 tries Problem 1 in: the
    barrier method first (analysis P, then centred) when it runs, the backend's options from
    the analysis P, two of them from a centred P, the fallback backend, and last the barrier
    method from another structured form's P; without the barrier method none of its steps,
    and no fallback step when the backend is the fallback."""
    from mrdesign.methods.problem1 import problem1_attempts

    n = len(DEFAULTS.clarabel.problem1_options["clarabel"])
    with_barrier = problem1_attempts("clarabel", True)
    assert [(a.P, a.barrier) for a in with_barrier[:2]] == [("analysis", True),
                                                            ("centred", True)]
    assert (with_barrier[-1].P, with_barrier[-1].barrier) == ("other form", True)
    plain = problem1_attempts("clarabel", False)
    assert [a.P for a in plain] == ["analysis"] * n + ["centred"] * 2 + ["centred"]
    assert plain[-1].backend == DEFAULTS.clarabel.fallback_backend
    assert not any(a.barrier for a in plain) and with_barrier[2:-1] == plain
    scs = problem1_attempts("cvxpy-scs", False)
    assert all(a.backend == "cvxpy-scs" for a in scs)
