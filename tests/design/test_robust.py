"""Solver trouble inside Algorithm 1 (issue 8.2): retries, the SCS fallback, stopping early
with the best verified gains, and exit codes that never pass an unverified γ."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import mrdesign.design.run as design
from mrdesign.design import start as start_module
from mrdesign.design.algorithm import synthesize
from mrdesign.cli import app
from mrdesign.errors import SolverError
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import closed_loop

from mrdesign.spec import load_spec
from mrdesign.settings import DEFAULTS

from tests.support import SPECS

SPEC = SPECS / "single-rate.yaml"     # M = 1: the fastest design; the paths are the same


@pytest.fixture(scope="module")
def spec():
    return load_spec(SPEC)


def failing(real, when):
    """`real` (problem1 or analysis_lmi), raising SolverError whenever when(what, backend)."""
    def wrapper(*args, backend="clarabel", what="", **kw):
        if when(what, backend):
            raise SolverError(what, "numerical_error", "injected by the test")
        return real(*args, backend=backend, what=what, **kw)
    return wrapper


def test_problem1_falls_back_to_scs(spec, monkeypatch):
    monkeypatch.setattr(design, "problem1", failing(
        design.problem1, lambda what, be: what.endswith("iteration 1") and be != "cvxpy-scs"))
    r = synthesize(spec, iterations=3)
    assert r.status == "completed" and r.ok and r.iterations == 3
    tries = [t for t in r.retries if t["iteration"] == 1]
    # the barrier method with the analysis P and the centred one, each Clarabel setting, 2
    # with a centred P
    n_clarabel = 2 + len(DEFAULTS.clarabel.problem1_options["clarabel"]) + 2
    assert [t["outcome"] for t in tries] == ["failed"] * n_clarabel + ["accepted"]
    assert [t["backend"] for t in tries[:2]] == ["barrier", "barrier"]
    assert [t["P"] for t in tries[:2]] == ["analysis", "centred"]
    assert [t["P"] for t in tries].count("centred") == 4
    assert tries[-1]["backend"] == DEFAULTS.clarabel.fallback_backend
    assert r.solver_statuses["problem1"]["numerical_error"] == n_clarabel
    assert np.all(np.diff(r.gamma_history) <= 1e-7 * r.gamma_history[0])


def test_problem1_failing_everywhere_stops_early_with_the_best_gains(spec, monkeypatch):
    monkeypatch.setattr(design, "problem1", failing(
        design.problem1, lambda what, be: what.endswith("iteration 2")))
    r = synthesize(spec, iterations=5)
    assert r.status == "stopped_early" and "iteration 2" in r.stop_reason
    assert r.iterations == 2 and r.ok
    assert all(t["outcome"] == "failed" for t in r.retries if t["iteration"] == 2)
    # the gains kept are those of iterate 2, whose exact norm is the last γ of the history
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    assert lifted_norm(Acl, Bcl, r.E1k, r.E2k) == pytest.approx(r.gamma_history[-1], rel=1e-9)
    assert r.gamma >= r.gamma_history[-1]             # certified: never below the exact norm


def test_analysis_falls_back_to_scs(spec, monkeypatch):
    monkeypatch.setattr(design, "analysis_lmi", failing(
        design.analysis_lmi, lambda what, be: what.endswith("iteration 1") and be == "clarabel"))
    r = synthesize(spec, iterations=2)
    assert r.status == "completed" and r.ok
    # the line search's gains first (not retried: Problem 1's own proposal is), then that
    # proposal, solved by the fallback
    tries = [t for t in r.retries if t.get("step") == "analysis"]
    assert [t["iteration"] for t in tries] == [1] * len(tries)
    assert tries[-1]["outcome"].startswith("solved with cvxpy-scs")
    assert all(t["outcome"].startswith("the line search's gains") for t in tries[:-1])


def test_analysis_failing_everywhere_keeps_the_new_gains(spec, monkeypatch):
    monkeypatch.setattr(design, "analysis_lmi", failing(
        design.analysis_lmi, lambda what, be: what.endswith("iteration 2")))
    r = synthesize(spec, iterations=4)
    assert r.status == "stopped_early" and r.stop_reason.startswith("iteration 2:")
    assert r.iterations == 2 and np.isnan(r.gamma_lmi_history[-1]) and r.ok


def _synth(tmp_path, *extra):
    return CliRunner().invoke(app, ["synth", str(SPEC), "--out",
                                    str(tmp_path / "p"), "--json", "--no-bound", *extra],
                              env={"COLUMNS": "120", "NO_COLOR": "1"})


def test_cli_stopped_early_but_verified_exits_0(tmp_path, monkeypatch):
    monkeypatch.setattr(design, "problem1", failing(
        design.problem1, lambda what, be: what.endswith("iteration 1")))
    r = _synth(tmp_path, "-n", "4")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["status"] == "stopped_early" and doc["verification"]["verified"] is True
    assert "stopped early" in r.stderr and "iteration 1" in r.stderr
    assert json.loads((tmp_path / "p.json").read_text())["stop_reason"] == doc["stop_reason"]


def test_cli_unverified_design_exits_1(tmp_path, monkeypatch):
    """A certificate that cannot be found: γ is not reported as certified, exit 1."""
    import mrdesign.checks.verify as analysis

    def no_certificate(Acl, Bcl, E1k, E2k, gamma, backend="clarabel", rtols=(), **_):
        return analysis.Certificate(gamma=gamma * 1.001, lmi_max_eigenvalue=1e-3,
                                    P_min_eigenvalue=1.0, status="inaccurate")
    monkeypatch.setattr(analysis, "certify", no_certificate)
    r = _synth(tmp_path, "-n", "1")
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    assert doc["verification"]["verified"] is False
    assert doc["verification"]["certificate"]["valid"] is False
    assert "did not verify" in r.stderr


def test_initial_gains_failing_is_exit_1_and_writes_nothing(tmp_path, monkeypatch):
    def broken(*a, **k):
        raise SolverError("initial observer LMI (Theorem 5.2)", "infeasible", "injected")
    monkeypatch.setattr(start_module, "initial_observer", broken)
    r = _synth(tmp_path)
    assert r.exit_code == 1 and "initial observer LMI" in r.stderr and "infeasible" in r.stderr
    assert not list(tmp_path.iterdir())


def test_same_spec_same_gains(spec):
    """Determinism (issue 8.6): two runs of the same spec give the same gains and γ history
    (Clarabel single-threaded, no randomness anywhere in Algorithm 1)."""
    a = synthesize(spec, iterations=3)
    b = synthesize(spec, iterations=3)
    np.testing.assert_allclose(a.F, b.F, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.L, b.L, rtol=1e-9, atol=1e-12)
    assert a.gamma_history == pytest.approx(b.gamma_history, rel=1e-12)


def test_uncertifiable_final_gains_fall_back_to_the_last_verified_iterate(spec, monkeypatch):
    """Keep the best *verified* gains: when the last iterate's certificate fails, Algorithm 1
    steps back to the last iterate that verifies, and says so."""
    import dataclasses

    from mrdesign.checks.verify import Certificate

    real = start_module.verify
    calls = []

    def verify(plant, F, L, *a, **kw):
        v = real(plant, F, L, *a, **kw)
        calls.append(v.lifted_hinf_norm)
        if len(calls) == 1:                        # the final iterate: no certificate
            bad = Certificate(gamma=v.certificate.gamma, lmi_max_eigenvalue=1e-3,
                              P_min_eigenvalue=1.0, status="optimal_inaccurate")
            return dataclasses.replace(v, certificate=bad)
        return v

    monkeypatch.setattr(start_module, "verify", verify)
    r = synthesize(spec, iterations=4)
    assert r.ok and r.status == "stopped_early"
    assert "could not be certified" in r.stop_reason and "reverted to iteration 3" in r.stop_reason
    assert r.iterations == 3 and len(r.gamma_lmi_history) == 4 and len(r.problem1_status) == 3
    assert r.verification.lifted_hinf_norm == pytest.approx(r.gamma_history[-1], rel=1e-9)
    assert calls[1] > calls[0]                      # the earlier iterate has the larger norm


def test_worker_processes_give_the_same_design(paper_spec, tmp_path):
    """Problem 1's blocks solved in 2 worker processes: the same gains and history as in
    one process (the same small SDPs, solved the same way)."""
    a = synthesize(paper_spec, iterations=2, workers=1)
    b = synthesize(paper_spec, iterations=2, workers=2)
    assert a.timings["workers"] == 1 and b.timings["workers"] == 2
    np.testing.assert_array_equal(a.F, b.F)
    np.testing.assert_array_equal(a.L, b.L)
    assert a.gamma_history == b.gamma_history
    r = CliRunner().invoke(app, ["synth", str(SPECS / "paper.yaml"), "--out", str(tmp_path / "p"),
                                 "-n", "1", "--workers", "2", "--no-bound", "-q"])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "p.json").read_text())["timings"]["workers"] == 2
    from mrdesign.design.algorithm import default_workers

    assert default_workers(12, 3) == 1 and default_workers(60, 6) >= 1


def test_a_centred_P_that_takes_too_long_is_not_used(paper_spec):
    """Run.centred_P on the paper's initial gains: a P that certifies them (numpy
    eigenvalues of (A) at its γ) within the default time limit; None when its solve is
    stopped by a limit it cannot meet."""

    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.methods.initial import initial_feedback, initial_observer

    plant, _, E1k, E2k = plant_from_spec(paper_spec)
    L, _, _ = initial_observer(plant, "clarabel")
    F, _, _ = initial_feedback(plant, E1k, E2k, "clarabel")
    run = design.Run(plant, E1k, E2k, "clarabel")
    gamma = run.norm(F, L)
    P = run.centred_P(F, L, gamma)
    assert P is not None and np.linalg.eigvalsh(P)[:, 0].min() > 0
    from mrdesign.lmi.analysis import AnalysisLMI

    Acl, Bcl = closed_loop(plant, F, L)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0)
    g2 = (gamma * (1 + DEFAULTS.algorithm.centred_rtol)) ** 2
    assert np.linalg.eigvalsh(lmi.C + lmi.adj(lmi.pack(P, g2)))[:, 0].min() > 0
    run.settings = DEFAULTS.replace(algorithm={"centred_time_limit_s": 1e-9})
    assert run.centred_P(F, L, gamma) is None


def test_problem1_tries_another_forms_P_when_no_other_P_gives_a_proposal(paper_spec,
                                                                          monkeypatch):
    """Every Problem 1 from the analysis P fails (and there is no centred P): the barrier
    method is tried last from the analysis P of another form of the structured method, once
    per distinct solve, and its proposal is taken, below γ by its exact norm. When Problem 1
    converged at the analysis P, no other form is tried."""

    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.methods.initial import initial_feedback, initial_observer

    plant, _, E1k, E2k = plant_from_spec(paper_spec)
    L, _, _ = initial_observer(plant, "clarabel")
    F, _, _ = initial_feedback(plant, E1k, E2k, "clarabel")
    run = design.Run(plant, E1k, E2k, "clarabel", settings=DEFAULTS.replace(structured={"min_states": 1}))
    gamma = run.norm(F, L)
    _, P = run.analysis(F, L, gamma, 1)
    assert run.last_method.startswith("structured")
    monkeypatch.setattr(run, "centred_P", lambda *a: None)
    real, seen = design.problem1, []

    def failing_at_P(prob, **kw):
        seen.append((prob.P is P, kw["backend"], kw["use_barrier"], repr(kw["options"])))
        if prob.P is P:
            raise SolverError("Problem 1", "numerical_error")
        return real(prob, **kw)
    monkeypatch.setattr(design, "problem1", failing_at_P)
    Fn, Ln, gn, _ = run.propose(P, gamma, 1, F, L)
    assert gn < gamma and gn == pytest.approx(run.norm(Fn, Ln), rel=1e-12)
    assert seen[-1][0] is False and seen[-1][2] is True          # the other form, barrier
    assert all(s[0] for s in seen[:-1]) and len(set(seen[:-1])) == len(seen) - 1
    last = run.retries[-1]
    assert last["P"] == "other form" and last["outcome"] == "accepted"

    # converged at the analysis P: Problem 1 solved there, its proposal 1e-5 above γ
    def no_decrease(prob, **kw):
        seen.append(prob.P is P)
        return F, L, prob.gamma_ref, design.SolveInfo("Problem 1", design.OPTIMAL, 0.0, "barrier")
    monkeypatch.setattr(design, "problem1", no_decrease)
    monkeypatch.setattr(run, "peak", lambda *a: (gamma * (1 + 1e-5), 0.0))
    seen.clear()
    assert run.propose(P, gamma, 2, F, L) is None and run.converged
    assert seen and all(seen)
