"""One controller for a family of plants (``models:``): Algorithm 1 on the worst model, each
model checked by its own routes, the stacked Problem 1 against Clarabel, the lower bound."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.design.algorithm import synthesize
from mrdesign.design.bound import family_bound_summary
from mrdesign.lmi.problem1 import Problem1
from mrdesign.methods.family import family_barrier, family_problem1
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import closed_loop, monodromy, plant_from_spec
from mrdesign.settings import DEFAULTS
from mrdesign.spec import load_spec

from tests.support import SPECS

ITERATIONS = 15
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


@pytest.fixture(scope="module")
def spec():
    return load_spec(SPECS / "two-mass.yaml")


@pytest.fixture(scope="module")
def family(spec):
    return synthesize(spec, iterations=ITERATIONS)


def norms_on(spec, F, L) -> dict[str, float]:
    """Each model's exact norm of the gains' loop, by the numpy lifted route."""
    out = {}
    for name in spec.model_names:
        plant, _, E1k, E2k = plant_from_spec(spec.model(name))
        out[name] = lifted_norm(*closed_loop(plant, F, L), E1k, E2k)
    return out


def test_every_model_is_verified_and_gamma_is_the_worst(spec, family):
    assert family.ok and [m.name for m in family.models] == spec.model_names
    exact = norms_on(spec, family.F, family.L)
    for m in family.models:
        ver = m.verification
        assert ver.ok, m.name
        # AB13DD on the lifted loop (verification) against the numpy pencil (here)
        assert ver.lifted_hinf_norm == pytest.approx(exact[m.name], rel=ver.rtol)
        assert m.gamma >= exact[m.name] * (1 - 1e-9)
        plant, *_ = plant_from_spec(spec.model(m.name))
        Acl, _ = closed_loop(plant, family.F, family.L)
        assert np.abs(np.linalg.eigvals(monodromy(Acl))).max() < 1
    worst = max(exact, key=exact.get)
    assert family.worst_model == worst
    assert family.gamma == pytest.approx(max(m.gamma for m in family.models))
    assert family.gamma_history[-1] == pytest.approx(exact[worst], rel=1e-6)


def test_the_worst_gamma_never_rises(family):
    h = np.array(family.gamma_history)
    assert len(h) == ITERATIONS + 1
    assert np.all(np.diff(h) <= DEFAULTS.algorithm.accept_rtol * h[:-1])
    assert h[-1] < 0.7 * h[0]


def test_the_family_design_beats_the_nominal_design_on_its_worst_model(spec, family):
    nominal = synthesize(spec.model("nominal"), iterations=ITERATIONS)
    on_family = norms_on(spec, nominal.F, nominal.L)
    assert on_family["nominal"] == pytest.approx(nominal.gamma_history[-1], rel=1e-6)
    assert family.gamma < max(on_family.values())
    assert family.gamma > nominal.gamma_history[-1]        # robustness has a price


def test_the_family_bound_is_below_every_design_of_the_family(spec, family):
    doc = family_bound_summary(spec)
    assert [m["name"] for m in doc["models"]] == spec.model_names
    assert doc["gamma_bound"] == max(m["gamma_bound"] for m in doc["models"])
    assert doc["gamma_bound"] <= family.gamma
    for m, check in zip(doc["models"], family.models):
        assert m["gamma_bound"] <= check.gamma * (1 + 1e-6)


def test_the_stacked_problem1_agrees_with_clarabel_and_with_one_model(spec, family):
    problems = []
    for name in spec.model_names:
        plant, _, E1k, E2k = plant_from_spec(spec.model(name))
        g = lifted_norm(*closed_loop(plant, family.F, family.L), E1k, E2k)
        from mrdesign.methods.analysis import analysis_lmi
        from mrdesign.lmi.loop import Loop

        _, P, _ = analysis_lmi(Loop(*closed_loop(plant, family.F, family.L), E1k, E2k), g)
        problems.append(Problem1(plant, E1k, E2k, P, g, family.F, family.L))
    F_b, L_b, g_barrier, _ = family_barrier(problems, "test")
    # the blocks split into batches side by side: each block's steps are its own
    from concurrent.futures import ThreadPoolExecutor

    from mrdesign.solvers.barrier import Split

    with ThreadPoolExecutor(2) as pool:
        for parts in (2, 3):
            F_p, L_p, g_p, _ = family_barrier(problems, "test", split=Split(pool, parts))
            np.testing.assert_array_equal(F_p, F_b)
            np.testing.assert_array_equal(L_p, L_b)
            assert g_p == g_barrier
    opts = DEFAULTS.clarabel.problem1_options["clarabel"][0]
    _, _, g_clarabel, _ = family_problem1(problems, "test", opts)
    assert g_barrier == pytest.approx(g_clarabel, rel=1e-4)
    # a family of one is the one-plant barrier method's problem
    from mrdesign.methods.problem1 import problem1

    _, _, g_one, _ = problem1(problems[0], use_barrier=True, what="test")
    assert family_barrier(problems[:1], "test")[2] == pytest.approx(g_one, rel=1e-6)


def test_synth_and_analyze_report_every_model(tmp_path, spec):
    r = CliRunner().invoke(app, ["synth", str(SPECS / "two-mass.yaml"), "--out",
                                 str(tmp_path / "f"), "-n", "5", "--json"], env=ENV)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [m["name"] for m in doc["models"]] == spec.model_names
    assert doc["ok"] and all(m["verified"] for m in doc["models"])
    assert doc["gamma"] == pytest.approx(max(m["gamma"] for m in doc["models"]))
    assert doc["bound"]["model"] in spec.model_names and doc["bound"]["gap"] >= 1
    r = CliRunner().invoke(app, ["analyze", str(tmp_path / "f.npz"), "--json"], env=ENV)
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["worst_model"] == doc["worst_model"]
    assert [m["ok"] for m in rep["models"]] == [True] * 3
    assert rep["gamma"] == pytest.approx(doc["gamma"], rel=1e-3)


def test_simulate_runs_the_one_controller_on_the_model_asked_for(tmp_path, spec, family):
    from mrdesign.io.results import write_design

    write_design(family, tmp_path / "f")
    r = CliRunner().invoke(app, ["simulate", str(tmp_path / "f.npz"), "--model", "stiff",
                                 "--steps", "50", "--out", str(tmp_path / "t"), "--json"],
                           env=ENV)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["model"] == "stiff" and sorted(doc["models"]) == sorted(spec.model_names)
    assert doc["models"]["stiff"] == pytest.approx(doc["gsim"])
    stiff = spec.model("stiff")
    with np.load(tmp_path / "t.npz", allow_pickle=False) as z:
        x, u, dv = z["x"][:, :spec.n], z["u"], z["dv"]
    step = x[1:] - (x[:-1] @ stiff.A.T + u[:-1] @ stiff.B.T + dv[:-1] @ stiff.B2.T)
    assert np.abs(step).max() <= 1e-12 * max(1.0, np.abs(x).max())
    r = CliRunner().invoke(app, ["simulate", str(tmp_path / "f.npz"), "--model", "rigid"],
                           env=ENV)
    assert r.exit_code == 2 and "nominal, soft, stiff" in r.output


def test_expectations_hold_for_the_worst_model(family):
    from mrdesign.checks.expect import check_expectations
    from mrdesign.io.results import result_dict

    doc = result_dict(family)
    best = min(m["gamma"] for m in doc["models"])
    failures, _ = check_expectations({"gamma_max": best, "stable": True}, doc)
    assert len(failures) == 1 and failures[0].startswith("expect.gamma_max")
    doc["models"][1]["stability"] = {**doc["models"][1]["stability"], "stable": False}
    failures, _ = check_expectations({"stable": True}, doc)
    assert failures == [f"expect.stable: closed loop of model {doc['models'][1]['name']} is "
                        f"unstable (ρ = {doc['models'][1]['stability']['rho_closed_loop']:.4g}), "
                        "expected stable"]
