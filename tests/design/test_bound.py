"""The optimality bound (docs/method.md §10): below every observer-based design, attained by its
recovered controller, and equal to an independent LTI H∞ synthesis when single-rate."""

from __future__ import annotations

import dataclasses
import json

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg
from typer.testing import CliRunner

from mrdesign.lmi.bound import BoundNotApplicable
from mrdesign.methods.bound import bound
from mrdesign.cli import app
from mrdesign.design.algorithm import synthesize
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.settings import DEFAULTS
from mrdesign.spec import spec_from_dict

from tests.support import SPECS
from tests.support import random_spec

runner = CliRunner()
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def test_paper_bound_and_gap(paper_result):
    r = bound(paper_result.plant, paper_result.E1k, paper_result.E2k)
    assert r.info.status == "optimal"
    assert r.gamma == pytest.approx(30.5945, abs=2e-3)           # docs/method.md §10: 30.59456
    assert abs(r.lifted_hinf_norm - r.gamma) <= 1e-3 * r.gamma    # the controller attains it
    assert r.rho_closed_loop < 1
    assert paper_result.gamma >= r.gamma * (1 - 1e-5)
    assert paper_result.gamma / r.gamma < 1.001                  # Algorithm 1 is near optimal
    d = bound(paper_result.plant, paper_result.E1k, paper_result.E2k, direct=True)
    assert d.gamma <= r.gamma * (1 + 1e-6)                        # a larger class does better
    assert abs(d.lifted_hinf_norm - d.gamma) <= 1e-3 * d.gamma


def test_bound_below_algorithm1_on_random_problems():
    """On 12 seeded random problems (both input models) every bound the SDP solves reliably
    is below the Algorithm 1 design and attained by its controller; at least 10 are."""
    from mrdesign.design.bound import bound_summary
    reliable = 0
    models = set()
    for seed in range(12):
        rng = np.random.default_rng(500 + seed)
        spec = random_spec(rng, max_size=40)
        res = synthesize(spec, iterations=2)
        doc, b = bound_summary(res.plant, res.E1k, res.E2k, res.gamma)
        if not doc["reliable"]:
            assert doc["gamma_bound"] is None and doc["gap"] is None and doc["reason"]
            continue
        reliable += 1
        models.add(spec.input_model)
        assert res.gamma >= b.gamma * (1 - 1e-5), (seed, res.gamma, b.gamma)
        assert abs(b.lifted_hinf_norm - b.gamma) <= 1e-3 * b.gamma
        assert doc["gap"] == pytest.approx(res.gamma / b.lifted_hinf_norm)
    assert reliable >= 10 and models == {"zero", "hold"}


def _lti_hinf_projection(A, B1, B2, C1, C2, D11, D21):
    """Discrete-time H∞ synthesis by the projection lemma (Gahinet & Apkarian 1994), with no
    controller variables: an LMI formulation independent of docs/method.md §10 (D12 = 0, D22 = 0)."""
    n, nd, p = A.shape[0], B1.shape[1], C1.shape[0]
    NR = scipy.linalg.null_space(B2.T)                    # [B2' D12'] with D12 = 0
    NS = scipy.linalg.null_space(np.hstack([C2, D21]))
    R, S = cp.Variable((n, n), symmetric=True), cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    WR = scipy.linalg.block_diag(NR, np.eye(p))
    MR = cp.bmat([[A @ R @ A.T - R, A @ R @ C1.T], [C1 @ R @ A.T, -g * np.eye(p) + C1 @ R @ C1.T]])
    # the B1/D11 terms enter as + [B1; D11] (1/γ) [B1; D11]' — by a Schur complement:
    BD = np.vstack([B1, D11])
    LR = cp.bmat([[WR.T @ MR @ WR, WR.T @ BD], [BD.T @ WR, -g * np.eye(nd)]])
    WS = NS
    MS = cp.bmat([[A.T @ S @ A - S, A.T @ S @ B1], [B1.T @ S @ A, -g * np.eye(nd) + B1.T @ S @ B1]])
    CD = np.hstack([C1, D11])
    LS = cp.bmat([[WS.T @ MS @ WS, WS.T @ CD.T], [CD @ WS, -g * np.eye(p)]])
    eps = 1e-7
    cons = [(LR + LR.T) / 2 << -eps * np.eye(LR.shape[0]),
            (LS + LS.T) / 2 << -eps * np.eye(LS.shape[0]),
            cp.bmat([[R, np.eye(n)], [np.eye(n), S]]) >> eps * np.eye(2 * n)]
    cp.Problem(cp.Minimize(g), cons).solve(solver="CLARABEL")
    return float(g.value)


def test_single_rate_bound_equals_lti_hinf_synthesis():
    rng = np.random.default_rng(3)
    n, m, q = 3, 1, 2
    A = rng.normal(size=(n, n))
    A *= 1.1 / np.abs(np.linalg.eigvals(A)).max()
    B, C = rng.normal(size=(n, m)), rng.normal(size=(q, n))
    spec = spec_from_dict({"plant": {"A": A.tolist(), "B": B.tolist(), "C": C.tolist()},
                           "sensors": [{"period": 1}] * q, "actuators": [{"period": 1}] * m})
    pl, _, E1k, E2k = plant_from_spec(spec)
    assert pl.M == 1
    # the projection lemma characterises controllers with a direct term, so compare --direct
    b = bound(pl, E1k, E2k, direct=True)
    assert abs(b.lifted_hinf_norm - b.gamma) <= 1e-3 * b.gamma
    # the same LTI problem: d = [dv; dw], z = x, u = control, y = C x + dw
    B1 = np.hstack([B, np.zeros((n, q))])
    D21 = np.hstack([np.zeros((q, m)), np.eye(q)])
    ref = _lti_hinf_projection(A, B1, B, np.eye(n), C, np.zeros((n, m + q)), D21)
    assert abs(b.gamma - ref) <= 1e-3 * ref, (b.gamma, ref)


def test_bound_not_applicable_when_z_uses_e(paper_spec):
    import copy
    import yaml
    data = yaml.safe_load(paper_spec.source_text)
    data["evaluation"] = {"E1": [[0, 0, 0, 1, 0, 0]]}     # z = e1
    s = spec_from_dict(copy.deepcopy(data))
    pl, _, E1k, E2k = plant_from_spec(s)
    with pytest.raises(BoundNotApplicable, match="E12 = 0"):
        bound(pl, E1k, E2k)


def test_bound_cli_and_controller_file(tmp_path):
    r = runner.invoke(app, ["bound", str(SPECS / "paper.yaml"), "--out", str(tmp_path / "b"),
                            "--json"], env=ENV)
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["reliable"] and doc["gamma_bound"] == pytest.approx(30.5947, abs=2e-3)
    with np.load(tmp_path / "b.npz", allow_pickle=False) as z:
        assert z["Ac"].shape == (12, 3, 3) and z["Bc"].shape == (12, 3, 2)
        assert z["Cc"].shape == (12, 2, 3) and z["Dc"].shape == (12, 2, 2)
    a = runner.invoke(app, ["analyze", "--gains", str(tmp_path / "b.npz"), "--json",
                            "--rtol", "1e-3"], env=ENV)
    assert a.exit_code == 0, a.stderr
    rep = json.loads(a.stdout)
    assert rep["lifted_hinf_norm"] == pytest.approx(doc["gamma_bound"], rel=1e-3)
    assert rep["stability"]["rho_feedback"] is None and rep["stability"]["stable"]


def test_synth_reports_gap(tmp_path):
    r = runner.invoke(app, ["synth", str(SPECS / "paper.yaml"), "-n", "2", "--json",
                            "--out", str(tmp_path / "p")], env=ENV)
    doc = json.loads(r.stdout)
    assert doc["gamma_bound"] == pytest.approx(30.5947, abs=2e-3)
    assert doc["gap"] == pytest.approx(doc["gamma"] / doc["gamma_bound"])
    assert doc["gap"] > 1
    r = runner.invoke(app, ["synth", str(SPECS / "paper.yaml"), "-n", "1", "--json",
                            "--no-bound", "--out", str(tmp_path / "q")], env=ENV)
    assert "gap" not in json.loads(r.stdout)


def test_synth_file_bound_from_its_thread_is_the_serial_one(tmp_path):
    """synth_file computes the bound in a second thread while Algorithm 1 runs: the same
    numbers as bound_summary called afterwards, bit for bit."""
    from mrdesign.api import synth_file
    from mrdesign.design.bound import bound_summary

    _, res, doc = synth_file(SPECS / "paper.yaml", tmp_path / "p", iterations=1)
    serial, _ = bound_summary(res.plant, res.E1k, res.E2k, res.gamma)
    assert serial["reliable"] and doc["bound"]["reliable"]
    assert doc["gamma_bound"] == serial["gamma_bound"]
    assert doc["gap"] == serial["gap"] == res.gamma / serial["gamma_bound"]
    assert doc["bound"]["controller_lifted_hinf_norm"] == serial["controller_lifted_hinf_norm"]


@pytest.mark.parametrize("with_bound", [True, False])
def test_synth_file_shares_the_cores_with_the_bound(with_bound, tmp_path, monkeypatch):
    """While the bound's SDP runs beside the design, the design's analyses keep their two
    chains in turn (hsd.threads 1, as for two processes); without the bound, the settings
    as given."""
    import mrdesign.design.algorithm
    from mrdesign.api import synth_file
    from mrdesign.errors import SolverError

    seen = []

    def record(*args, settings, **kwargs):
        seen.append(settings)
        raise SolverError("initial gains (Theorems 5.2, 5.3)", "infeasible")

    monkeypatch.setattr(mrdesign.design.algorithm, "synthesize", record)
    given = DEFAULTS.replace(hsd={"threads": 2})
    with pytest.raises(SolverError):
        synth_file(SPECS / "paper.yaml", tmp_path / "p", iterations=1, with_bound=with_bound,
                   settings=given)
    assert seen[0].hsd.threads == (1 if with_bound else 2)


def test_synth_file_failure_with_the_bound_running_writes_nothing(tmp_path, monkeypatch):
    """Algorithm 1 failing while the bound's thread runs: its error comes out, no file."""
    import mrdesign.design.algorithm
    from mrdesign.api import synth_file
    from mrdesign.errors import SolverError

    def fail(*args, **kwargs):
        raise SolverError("initial gains (Theorems 5.2, 5.3)", "infeasible")

    monkeypatch.setattr(mrdesign.design.algorithm, "synthesize", fail)
    with pytest.raises(SolverError, match="infeasible"):
        synth_file(SPECS / "paper.yaml", tmp_path / "p", iterations=1)
    assert list(tmp_path.iterdir()) == []


def test_the_reported_bound_is_attained_and_the_sdp_value_kept_beside_it():
    """γ* is the right end of what is known, the recovered controller's exact norm (attained:
    no printed 'best' beaten by its own controller); the SDP's value, a lower bound only up to
    its margin and tolerance, is kept beside it, and the gap is taken against γ*."""
    from mrdesign.design.bound import bound_summary
    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.spec import load_spec

    plant, _, E1k, E2k = plant_from_spec(load_spec(SPECS / "paper.yaml"))
    doc, r = bound_summary(plant, E1k, E2k, gamma=30.6)
    assert doc["gamma_bound"] == doc["controller_lifted_hinf_norm"] == r.lifted_hinf_norm
    assert doc["gamma_sdp"] == r.gamma and doc["interval"] == sorted([r.gamma,
                                                                       r.lifted_hinf_norm])
    assert doc["gap"] == 30.6 / r.lifted_hinf_norm
    out = CliRunner().invoke(app, ["bound", str(SPECS / "paper.yaml")],
                             env={"COLUMNS": "200"}).stdout
    assert f"γ* = {r.lifted_hinf_norm:.6f}" in out and "attained" in out


def test_the_bound_tries_its_margins_until_its_controller_reaches_it(paper_result):
    """bound() solves the SDP with each of Settings.bound.margins in turn until the
    recovered controller reaches γ* within bound.rtol: on the paper the first (1e-8) does,
    with an SDP value no higher than with 1e-6 (a smaller margin, a larger feasible set); a
    margin of 0.5 lifts the SDP far above what its controller attains (unreliable), and the
    next margin is then used; when none is reliable, the first result is returned."""
    plant, E1k, E2k = paper_result.plant, paper_result.E1k, paper_result.E2k
    r = bound(plant, E1k, E2k)
    assert r.margin == DEFAULTS.bound.margins[0] and r.reliable(DEFAULTS.bound.rtol)
    wide = bound(plant, E1k, E2k, settings=DEFAULTS.replace(bound={"margins": (1e-6,)}))
    assert wide.margin == 1e-6 and r.gamma <= wide.gamma * (1 + 1e-7)
    huge = DEFAULTS.replace(bound={"margins": (0.5,)})
    off = bound(plant, E1k, E2k, settings=huge)
    assert off.info.status == "optimal" and not off.reliable(DEFAULTS.bound.rtol)
    assert off.gamma > 2 * off.lifted_hinf_norm
    ladder = bound(plant, E1k, E2k, settings=DEFAULTS.replace(bound={"margins": (0.5, 1e-8)}))
    assert ladder.margin == 1e-8 and ladder.gamma == r.gamma
    none = bound(plant, E1k, E2k, settings=DEFAULTS.replace(bound={"rtol": 0.0}))
    assert none.margin == DEFAULTS.bound.margins[0] and none.gamma == r.gamma


def test_the_bound_of_a_degenerate_sdp_says_whether_it_holds():
    """Corpus he1, whose SDP has a degenerate optimum: Clarabel ends it optimal or
    optimal_inaccurate depending on the machine's rounding (both seen on CPUs of one kind), so
    the status is not asserted; what must hold is the report's contract. The recovered
    controller is a real controller, so its exact norm is attained; γ* is given exactly when
    the SDP solved to optimality and that norm is within bound.rtol of the SDP's value, and is
    then that norm; otherwise no γ* and a reason naming the status."""
    from mrdesign.design.bound import bound_summary
    from mrdesign.spec import load_spec
    from tests.support import ROOT

    plant, _, E1k, E2k = plant_from_spec(load_spec(ROOT / "bench" / "plants" / "he1.yaml"))
    doc, r = bound_summary(plant, E1k, E2k)
    assert r.info.status in ("optimal", "optimal_inaccurate")
    assert r.margin in DEFAULTS.bound.margins
    assert np.isfinite(r.lifted_hinf_norm) and r.rho_closed_loop < 1
    within = abs(r.lifted_hinf_norm - r.gamma) <= DEFAULTS.bound.rtol * r.gamma
    assert doc["reliable"] == (r.info.status == "optimal" and within)
    if doc["reliable"]:
        assert doc["gamma_bound"] == r.lifted_hinf_norm
        assert doc["interval"] == sorted([r.gamma, r.lifted_hinf_norm])
    else:
        assert doc["gamma_bound"] is None and doc["gamma_bound_unreliable"] == r.gamma
        assert r.info.status in doc["reason"]


def test_the_bound_walks_its_remedies_past_a_failed_solve(paper_result):
    """Settings.bound.remedies is a ladder: a first entry that cannot solve (two iterations)
    is followed by the next, and the result is the one that entry alone gives."""
    pl = paper_result.plant
    E1k, E2k = paper_result.E1k, paper_result.E2k
    alone = bound(pl, E1k, E2k, settings=DEFAULTS.replace(bound={"remedies": DEFAULTS.bound.remedies[:1]}))
    assert alone.reliable(DEFAULTS.bound.rtol)
    failing = {**DEFAULTS.bound.remedies[0], "max_iter": 2}
    walked = bound(pl, E1k, E2k, settings=DEFAULTS.replace(bound={"remedies": (failing, *DEFAULTS.bound.remedies[:1])}))
    assert walked.reliable(DEFAULTS.bound.rtol) and walked.info.status == "optimal"
    assert walked.gamma == alone.gamma
    assert DEFAULTS.bound.remedies[1] == {"tol_gap_rel": 1e-7}


def test_observer_gains_read_an_observer_based_controller_back(paper_result):
    """A bound result made from a known observer-based controller, x_c = S⁻¹ D⁻¹ x̂ with a
    periodic symmetric S_k = X_k - Y_k⁻¹ and a scaling D: the storage reading returns its F
    and L, with the schedule's zeros exactly zero."""

    from mrdesign.design.bound import observer_gains
    from mrdesign.methods.bound import BoundResult
    from mrdesign.lmi.bound import Controller
    from mrdesign.solvers.backends import SolveInfo

    pl = paper_result.plant
    F, L = paper_result.F, paper_result.L
    M, N = pl.M, pl.N_d
    rng = np.random.default_rng(3)
    d = np.exp(rng.standard_normal(N))
    Y = np.array([np.eye(N) + 0.1 * (G @ G.T) for G in rng.standard_normal((M, N, N))])
    S = np.array([np.eye(N) * 2 + 0.1 * (G + G.T) for G in rng.standard_normal((M, N, N))])
    X = S + np.linalg.inv(Y)
    Si = np.linalg.inv(S)
    nxt = (np.arange(M) + 1) % M
    Cc = -F @ (d[:, None] * S)                                 # u = -F x̂ = -F D S x_c
    Bc = Si[nxt] @ (L / d[None, :, None])                      # x_c(k+1) ∋ S⁻¹ D⁻¹ L y
    ctrl = Controller(Ac=np.zeros((M, N, N)), Bc=Bc, Cc=Cc, Dc=np.zeros((M, pl.m, pl.q)))
    r = BoundResult(gamma=1.0, direct=False, controller=ctrl, lifted_hinf_norm=1.0,
                    rho_closed_loop=0.5, info=SolveInfo("bound", "optimal", None), X=X, Y=Y, scaling=d)
    Fr, Lr = observer_gains(pl, r, exact=False)
    np.testing.assert_allclose(Fr, F, rtol=1e-9, atol=1e-9 * np.abs(F).max())
    np.testing.assert_allclose(Lr, L, rtol=1e-9, atol=1e-9 * np.abs(L).max())
    assert np.all(Fr[pl.T == 0] == 0.0) and np.all(np.swapaxes(Lr, 1, 2)[pl.S == 0] == 0.0)
    assert observer_gains(pl, dataclasses.replace(r, direct=True)) is None
    assert observer_gains(pl, dataclasses.replace(r, X=None)) is None


def test_the_bound_controller_read_as_observer_based_is_a_start(paper_result):
    """On the paper both readings of the bound's controller are stabilising observer-based
    designs below the initial gains of Theorems 5.2 and 5.3: the exact one has the recovered
    controller's exact norm (its loop is the bound's loop), the storage reading a norm above
    the SDP's γ* (an approximate reading cannot beat the bound)."""
    from mrdesign.design.bound import observer_gains
    from mrdesign.plant.lifting import lifted_norm
    from mrdesign.plant.periodic import closed_loop, monodromy, spectral_radius

    pl, E1k, E2k = paper_result.plant, paper_result.E1k, paper_result.E2k
    r = bound(pl, E1k, E2k)
    norms = []
    for exact in (True, False):
        F, L = observer_gains(pl, r, exact=exact)
        Acl, Bcl = closed_loop(pl, F, L)
        assert spectral_radius(monodromy(Acl)) < 1
        norms.append(lifted_norm(Acl, Bcl, E1k, E2k))
    assert norms[0] == pytest.approx(r.lifted_hinf_norm, rel=1e-7)
    assert r.gamma * (1 - 1e-6) <= norms[1] < paper_result.gamma_history[0]
    assert norms[0] < norms[1]


def _disguised(pl, F, L, rng):
    """The observer-based controller (F, L) in random periodic coordinates x_c = T_k x̂:
    (Ac, Bc, Cc, T⁻¹)."""
    M, N = pl.M, pl.N_d
    T = np.eye(N) + 0.3 * rng.standard_normal((M, N, N))
    Ti = np.linalg.inv(T)
    nxt = (np.arange(M) + 1) % M
    Ac = T[nxt] @ (pl.Ak - pl.Bk @ F - L @ pl.Ck) @ Ti
    return Ac, T[nxt] @ L, -F @ Ti, Ti


def test_observer_form_finds_the_estimate_of_a_disguised_observer(paper_result):
    """An observer-based design in random periodic controller coordinates x_c = T_k x̂:
    observer_form solves the periodic Riccati equation (from a reference 10 % off), and the
    gains it reads give a loop with the design's exact norm (whichever modes it gave A - LC)."""
    from mrdesign.design.observer_form import observer_form, riccati_residual
    from mrdesign.plant.lifting import lifted_norm
    from mrdesign.plant.periodic import closed_loop

    pl, F, L = paper_result.plant, paper_result.F, paper_result.L
    A, B, C = pl.Ak, pl.Bk, pl.Ck
    rng = np.random.default_rng(5)
    Ac, Bc, Cc, Ti = _disguised(pl, F, L, rng)
    nxt = (np.arange(pl.M) + 1) % pl.M
    assert np.abs(riccati_residual(A, B, C, Ac, Bc, Cc, Ti)).max() < 1e-12
    S, exact = observer_form(A, B, C, Ac, Bc, Cc, Ti * (1 + 0.1 * rng.standard_normal(Ti.shape)))
    assert exact
    R = riccati_residual(A, B, C, Ac, Bc, Cc, S)
    assert np.linalg.norm(R) <= 1e-9 * max(1.0, np.linalg.norm(S))
    Fr = -Cc @ np.linalg.inv(S)
    Lr = S[nxt] @ Bc
    want = lifted_norm(*closed_loop(pl, F, L), paper_result.E1k, paper_result.E2k)
    got = lifted_norm(*closed_loop(pl, Fr, Lr), paper_result.E1k, paper_result.E2k)
    assert got == pytest.approx(want, rel=1e-7)


def test_observer_form_takes_the_mode_choice_with_the_smallest_gains(paper_result):
    """Every mode choice of the disguised observer's loop solves the Riccati equation and
    gives the same loop; the candidates come ordered by the size of their gains, and
    observer_form returns the smallest-gain one, polished. With fewer choices allowed than
    there are, the one choice nearest the reference is the only candidate."""
    from mrdesign.design.observer_form import (_invariants, gain_size, observer_form,
                                               riccati_residual)

    pl, F, L = paper_result.plant, paper_result.F, paper_result.L
    A, B, C = pl.Ak, pl.Bk, pl.Ck
    Ac, Bc, Cc, Ti = _disguised(pl, F, L, np.random.default_rng(7))
    Acl = np.concatenate([np.concatenate([A, B @ Cc], axis=2),
                          np.concatenate([Bc @ C, Ac], axis=2)], axis=1)
    cands = _invariants(Acl, Ti, Bc, Cc, DEFAULTS.starts.observer_form_choices)
    sizes = [gain_size(S, Bc, Cc) for S in cands]
    assert len(cands) > 2 and sizes == sorted(sizes) and sizes[0] < sizes[-1]
    for S in cands:
        R = riccati_residual(A, B, C, Ac, Bc, Cc, S)
        assert np.linalg.norm(R) <= 1e-6 * max(1.0, np.linalg.norm(S))
    S, exact = observer_form(A, B, C, Ac, Bc, Cc, Ti)
    assert exact and gain_size(S, Bc, Cc) == pytest.approx(sizes[0], rel=1e-6)
    assert len(_invariants(Acl, Ti, Bc, Cc, 1)) == 1


def test_the_exact_reading_of_the_bound_is_the_bound_loop():
    """specs/lateral.yaml: the bound's controller written exactly as observer-based gives a
    loop whose exact norm is the recovered controller's (the bound's loop), below the
    storage reading's."""
    from mrdesign.design.bound import observer_gains
    from mrdesign.plant.lifting import lifted_norm
    from mrdesign.plant.periodic import closed_loop
    from mrdesign.spec import load_spec

    pl, _, E1k, E2k = plant_from_spec(load_spec(SPECS / "lateral.yaml"))
    r = bound(pl, E1k, E2k)
    exact = lifted_norm(*closed_loop(pl, *observer_gains(pl, r)), E1k, E2k)
    approx = lifted_norm(*closed_loop(pl, *observer_gains(pl, r, exact=False)), E1k, E2k)
    assert exact == pytest.approx(r.lifted_hinf_norm, rel=1e-6)
    assert exact < approx
