"""Algorithm 1 on the paper's example, and the hold and output variants."""

import numpy as np
import pytest

from mrdesign.design.algorithm import synthesize
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import closed_loop
from mrdesign.settings import DEFAULTS
from mrdesign.lmi.loop import Loop
from mrdesign.lmi.analysis import AnalysisLMI

PAPER_GAMMA = 31.8283      # the paper's γ after 60 iterations
BOUND_GAMMA = 30.5945      # docs/method.md §10: no controller of this order and schedule does better


def _rho(Ak):
    Phi = np.eye(Ak.shape[1])
    for A in Ak:
        Phi = A @ Phi
    return np.abs(np.linalg.eigvals(Phi)).max()


def _lmi_A(P, k, Acl, Bcl, E1, E2, gamma):
    """docs/method.md §5 (A), assembled here independently of the library."""
    M = P.shape[0]
    j = (k + 1) % M
    nd = Bcl.shape[2]
    top = np.hstack([-P[k] + E1[k].T @ E1[k], E1[k].T @ E2[k], Acl[k].T @ P[j]])
    mid = np.hstack([E2[k].T @ E1[k], E2[k].T @ E2[k] - gamma**2 * np.eye(nd), Bcl[k].T @ P[j]])
    bot = np.hstack([P[j] @ Acl[k], P[j] @ Bcl[k], -P[j]])
    X = np.vstack([top, mid, bot])
    return (X + X.T) / 2


def test_paper_gamma(paper_result):
    r = paper_result
    assert r.status == "completed" and r.iterations == 60 and len(r.gamma_history) == 61
    assert BOUND_GAMMA * (1 - 1e-4) <= r.gamma <= PAPER_GAMMA
    assert r.ok


def test_history_non_increasing(paper_result):
    h = np.asarray(paper_result.gamma_history)
    assert np.all(h[1:] <= h[:-1] * (1 + 1e-6))
    assert h[0] > h[-1] * 1.05  # it actually improved


def test_structural_zeros_exact(paper_result):
    r = paper_result
    for k in range(r.plant.M):
        assert np.all(r.F[k][r.plant.T[k] == 0, :] == 0.0)
        assert np.all(r.L[k][:, r.plant.S[k] == 0] == 0.0)
        assert np.any(r.F[k] != 0) == bool(r.plant.T[k].any())


def test_monodromy_radii(paper_result):
    r = paper_result
    pl = r.plant
    Acl, _ = closed_loop(pl, r.F, r.L)
    radii = (_rho(pl.Ak - pl.Bk @ r.F), _rho(pl.Ak - r.L @ pl.Ck), _rho(Acl))
    assert max(radii) < 1
    st = r.verification.stability
    np.testing.assert_allclose((st.rho_feedback, st.rho_observer, st.rho_closed_loop), radii,
                               rtol=1e-9)


def test_certificate_by_numpy_eigenvalues(paper_result):
    r = paper_result
    cert = r.verification.certificate
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    top = max(np.linalg.eigvalsh(_lmi_A(cert.P, k, Acl, Bcl, r.E1k, r.E2k, r.gamma))[-1]
              for k in range(r.plant.M))
    assert top < 0
    assert min(np.linalg.eigvalsh(Pk)[0] for Pk in cert.P) > 0
    # and at a γ 1e-3 below the lifted norm no P passes the same check
    nu = r.verification.lifted_hinf_norm
    low = max(np.linalg.eigvalsh(_lmi_A(cert.P, k, Acl, Bcl, r.E1k, r.E2k, nu * 0.999))[-1]
              for k in range(r.plant.M))
    assert low > 0


def test_lmi_gamma_against_lifted_norm(paper_result):
    r = paper_result
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    nu = lifted_norm(Acl, Bcl, r.E1k, r.E2k)
    assert abs(r.gamma - nu) <= 1e-4 * nu                    # certified γ
    assert abs(r.gamma_lmi_history[-1] - nu) <= 1e-4 * nu    # the analysis LMI optimum
    # the same norm, computed from other trial frequencies: both within 2 hinf.rtol of it
    assert abs(r.gamma_history[-1] - nu) <= 2 * DEFAULTS.hinf.rtol * nu


def test_hold_and_output_design_stable_loops(hold_result, output_result):
    for r in (hold_result, output_result):
        Acl, _ = closed_loop(r.plant, r.F, r.L)
        assert _rho(Acl) < 1
        assert r.ok
        h = np.asarray(r.gamma_history)
        assert np.all(h[1:] <= h[:-1] * (1 + 1e-6))
    assert hold_result.plant.N_d == 5
    assert hold_result.gamma < hold_result.gamma_history[0]


def test_numpy_assembly_equals_the_expression_layer():
    """The analysis LMI (with and without its P cones), every Problem 1 block and the
    certificate LMI, assembled in numpy
    (backend "clarabel"), equal the same problems built through mrdesign.solvers.conic's expression
    layer (the reference, "clarabel-expr"): same variables, rows and values."""
    from mrdesign.solvers.conic import ClarabelBackend
    from mrdesign.lmi.blocks import block_unreduced, margin_for
    from mrdesign.lmi.problem1 import Problem1
    from mrdesign.methods.analysis import analysis_lmi
    from mrdesign.methods.initial import initial_feedback, initial_observer
    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.spec import load_spec

    from tests.support import SPECS

    for name in ("paper", "paper-hold", "paper-output", "patterns"):
        pl, _, E1k, E2k = plant_from_spec(load_spec(SPECS / f"{name}.yaml"))
        L, _, _ = initial_observer(pl)
        F, _, _ = initial_feedback(pl, E1k, E2k)
        Acl, Bcl = closed_loop(pl, F, L)
        mu = margin_for(30.0)
        for p_cones in (True, False):          # with the P cones, and the reduced form
            be = ClarabelBackend()
            P = [be.sym_var(Acl.shape[1]) for _ in range(pl.M)]
            g = be.scalar_var()
            for k in range(pl.M):
                j = (k + 1) % pl.M
                be.psd(-block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], g),
                       mu)
                if p_cones:
                    be.psd(P[k], mu)
            be.minimize(g)
            _same(be.conic_data(), AnalysisLMI(Acl, Bcl, E1k, E2k, mu).conic(p_cones))
        # the certificate LMI: max t s.t. -(A) ≽ tI, P ≽ tI at a fixed γ
        be = ClarabelBackend()
        P = [be.sym_var(Acl.shape[1]) for _ in range(pl.M)]
        t = be.scalar_var()
        for k in range(pl.M):
            j = (k + 1) % pl.M
            blk = block_unreduced(be, P[k], P[j], Acl[k], Bcl[k], E1k[k], E2k[k], 900.0)
            be.psd(-blk - t * np.eye(blk.shape[0]))
            be.psd(P[k] - t * np.eye(Acl.shape[1]))
        be.minimize(-t)
        _same(be.conic_data(), AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).certificate_conic(900.0))
        _, Pv, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k))
        prob = Problem1(pl, E1k, E2k, Pv, 30.0)
        for k in range(pl.M):
            if not (pl.T[k].any() or pl.S[k].any()):
                continue
            be = ClarabelBackend()
            g = be.scalar_var()
            prob.expr_block(be, k, mu, g)
            be.minimize(g)
            _same(be.conic_data(), prob.conic_block(k, mu))


def _same(a, b):
    (q1, A1, b1, s1), (q2, A2, b2, s2) = a, b
    assert s1 == s2 and A1.shape == A2.shape
    np.testing.assert_array_equal(q1, q2)
    A1, A2 = A1.toarray(), A2.toarray()
    scale = abs(A1).max()
    assert abs(A1 - A2).max() <= 1e-14 * scale
    np.testing.assert_allclose(b1, b2, rtol=0, atol=1e-14 * max(1.0, np.abs(b1).max()))


SISO_M2 = """
plant: {A: [[1.2]], B: 1, C: 1}
sensors: [{name: slow, period: 2}]
actuators: [{period: 1}]
"""

SISO_M3 = """
plant: {A: [[1.1]], B: 1, C: 1}
sensors: [{name: slow, period: 3}]
actuators: [{period: 1}]
"""


@pytest.mark.parametrize("case, rtol", [("siso-M2", 1e-5), ("siso-M3", 1e-5),
                                        ("single-rate", 2e-4)])
def test_fast_path_gives_the_reference_history(case, rtol):
    """Algorithm 1 with the numpy assembly (Problem 1 by Clarabel: ``design.fast: false``)
    against the straightforward cvxpy formulation, 10 iterations: the same γ history to
    1e-5 on two small cases whose LMI optima are (nearly) unique (unstable scalar plants
    sensed every second and every third step; measured 1.9e-6 and 1.7e-7 with OpenBLAS's
    Haswell kernels, 1.7e-6 and 3.0e-6 with its Sandybridge and Nehalem ones).

    Where the optima are faces (specs/single-rate.yaml, n = 3), which point of a face an
    interior-point method stops at moves with the rounding of the data, and the histories
    part by more: 1.2e-5 (Haswell) and 5e-5 (Sandybridge) at the first iteration, so that
    case is held to 2e-4. The barrier path reaches the same Problem 1 optima
    (test_barrier.py) at other points of their optimal faces, so its history is its own."""
    import dataclasses

    from mrdesign.spec import load_spec, spec_from_text

    from tests.support import SPECS

    spec = (load_spec(SPECS / "single-rate.yaml") if case == "single-rate"
            else spec_from_text(SISO_M2 if case == "siso-M2" else SISO_M3))
    spec = dataclasses.replace(spec, design=dataclasses.replace(spec.design, fast=False))
    # without the line search, which amplifies the paths' rounding differences
    plain = DEFAULTS.replace(algorithm={"extrapolation_steps": 0})
    a = synthesize(spec, iterations=10, backend="clarabel", settings=plain)
    b = synthesize(spec, iterations=10, backend="cvxpy-clarabel", settings=plain)
    assert len(a.gamma_history) == len(b.gamma_history) == 11
    np.testing.assert_allclose(a.gamma_history, b.gamma_history, rtol=rtol)
    assert a.ok and b.ok


def test_fast_and_reference_paths_on_the_paper(paper_spec):
    """Same γ_0 (same initial gains and analysis) on every path; after that the analysis
    optimum P and Problem 1's optimal gains are not unique (faces of optima), and which
    point an interior-point method stops at moves with rounding-level differences of the
    data, so the Clarabel paths agree only to a few 1e-3. The fast path (Problem 1 by the
    barrier method, at another point of each face) is compared at 60 iterations in
    test_barrier.py."""
    import dataclasses

    clarabel_only = dataclasses.replace(paper_spec, design=dataclasses.replace(
        paper_spec.design, fast=False))
    runs = [synthesize(spec, iterations=2, backend=be)
            for spec, be in ((clarabel_only, "clarabel"), (clarabel_only, "clarabel-expr"),
                             (clarabel_only, "cvxpy-clarabel"), (paper_spec, "clarabel"))]
    g0 = runs[0].gamma_history[0]
    for r in runs:
        assert abs(r.gamma_history[0] - g0) <= 1e-6 * g0 and r.ok
        assert np.all(np.diff(r.gamma_history) < 0)
    for r in runs[1:3]:
        np.testing.assert_allclose(r.gamma_history, runs[0].gamma_history, rtol=5e-3)


def test_early_stop_rtol(paper_spec):
    import dataclasses
    spec = dataclasses.replace(paper_spec, design=dataclasses.replace(paper_spec.design,
                                                                        rtol=0.05))
    r = synthesize(spec)
    assert r.status == "converged" and r.iterations < 10
    h = r.gamma_history
    assert (h[-2] - h[-1]) <= 0.05 * h[-2]


@pytest.mark.parametrize("flat_rtol, status", [(0.5, "converged"), (1e-9, "stopped_early")])
def test_nothing_below_a_flat_gamma_is_convergence(paper_spec, monkeypatch, flat_rtol, status):
    """Problem 1 finds nothing at iteration 5: convergence when γ fell by less than algorithm.flat_rtol
    over the last algorithm.flat_window iterations, a stop otherwise (the paper's γ falls ~1e-2 there)."""

    from mrdesign.design.run import Run
    from mrdesign.settings import DEFAULTS
    real = Run.propose

    def propose(self, P, gamma, i, F, L):
        if i == 5:
            self.converged = False
            return None
        return real(self, P, gamma, i, F, L)
    monkeypatch.setattr(Run, "propose", propose)
    settings = DEFAULTS.replace(algorithm={"flat_rtol": flat_rtol, "flat_window": 3})
    r = synthesize(paper_spec, iterations=20, settings=settings)
    assert r.status == status and len(r.gamma_history) == 6
    fell = (r.gamma_history[2] - r.gamma_history[5]) / r.gamma_history[2]
    assert 1e-9 < fell < 0.5
    assert ("has converged" in r.stop_reason) == (status == "converged")


def test_the_line_search_doubles_the_step_while_the_norm_falls():
    """Run.extrapolate on a norm that falls until t = 4 and rises after: t = 2, 4 taken,
    8 tried and refused; none with algorithm.extrapolation_steps = 0; a proposal it cannot improve is
    returned as it is."""

    from mrdesign.design.run import Run

    tried = []
    run = object.__new__(Run)
    run.methods = {"line search": __import__("collections").Counter()}

    def norm(F, L):
        return (float(F[0, 0, 0]) - 4.0) ** 2 + 1.0

    def peak(F, L, hint=None):
        tried.append(float(F[0, 0, 0]))
        return norm(F, L), 0.5
    run.peak = peak
    run.gain_at = lambda F, L, omega: -np.inf         # a lower bound that never decides
    F, L = np.zeros((1, 1, 1)), np.zeros((1, 1, 1))
    Fn, Ln = np.ones((1, 1, 1)), np.ones((1, 1, 1))
    run.settings = DEFAULTS
    Fb, Lb, g = run.extrapolate(F, L, Fn, Ln, 10.0, 0.5)
    assert tried == [2.0, 4.0, 8.0] and Fb[0, 0, 0] == 4.0 and Lb[0, 0, 0] == 4.0 and g == 1.0
    assert run.methods["line search"] == {"extended": 1}
    tried.clear()
    run.settings = DEFAULTS.replace(algorithm={"extrapolation_steps": 0})
    assert run.extrapolate(F, L, Fn, Ln, 10.0)[2] == 10.0 and tried == []
    run.settings = DEFAULTS
    assert run.extrapolate(F, L, 5 * Fn, 5 * Ln, 2.0)[2] == 2.0 and tried == [10.0]
    # a lower bound at the peak frequency that is not below the best γ refuses the step
    # without its exact norm: the same result, t = 8 never evaluated
    tried.clear()
    run.gain_at = lambda F, L, omega: norm(F, L) - 1e-9
    Fb, _, g = run.extrapolate(F, L, Fn, Ln, 10.0, 0.5)
    assert tried == [2.0, 4.0] and Fb[0, 0, 0] == 4.0 and g == 1.0


def test_the_line_search_keeps_the_history_exact_and_improves_the_hold_model(hold_result):
    """paper-hold, 5 iterations, with and without the line search: each γ is the exact
    norm of its gains (the last one checked here), the history falls, and the line search
    ends lower."""

    r = hold_result
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    assert lifted_norm(Acl, Bcl, r.E1k, r.E2k) == pytest.approx(r.gamma_history[-1], rel=1e-9)
    assert r.methods["line search"]["extended"] >= 1
    h = np.asarray(r.gamma_history)
    assert np.all(h[1:] <= h[:-1] * (1 + 1e-7))
    plain = synthesize(r.spec, iterations=5, settings=DEFAULTS.replace(algorithm={"extrapolation_steps": 0}))
    assert "line search" not in plain.methods or not plain.methods["line search"]
    assert r.gamma_history[-1] < plain.gamma_history[-1]


def test_gains_the_structured_method_cannot_analyse_are_replaced_by_the_proposal(
        paper_spec, monkeypatch):
    """When the analysis of the line search's gains fails (``quick``: the structured method
    alone), the iterate is Problem 1's own proposal: with every such analysis failing, the
    run is the run without the line search, iterate for iterate, and says so."""

    from mrdesign.design.run import Run
    from mrdesign.errors import SolverError

    real = Run.analysis

    def analysis(self, F, L, gamma_ref, i, quick=False):
        if quick:
            raise SolverError("analysis", "structured failed")
        return real(self, F, L, gamma_ref, i)
    monkeypatch.setattr(Run, "analysis", analysis)
    r = synthesize(paper_spec, iterations=4)
    plain = synthesize(paper_spec, iterations=4,
                       settings=DEFAULTS.replace(algorithm={"extrapolation_steps": 0}))
    assert r.methods["line search"]["retreated"] == r.methods["line search"]["extended"] >= 1
    assert r.gamma_history == plain.gamma_history
    assert np.array_equal(r.F, plain.F) and np.array_equal(r.L, plain.L)
    assert sum(x["outcome"].startswith("the line search's gains") for x in r.retries) >= 1
