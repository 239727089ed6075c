"""``design.max_rho``: a decay-rate requirement ρ(Φ) < r kept by Algorithm 1, checked by numpy
eigenvalues of the monodromy matrix; its LMI against its certificate and against Clarabel."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.design.algorithm import synthesize
from mrdesign.errors import SolverError, SpecError
from mrdesign.lmi.decay import DecayLMI
from mrdesign.plant.periodic import closed_loop, monodromy, plant_from_spec
from mrdesign.settings import DEFAULTS
from mrdesign.spec import spec_from_dict

from tests.support import SPECS

PAPER = yaml.safe_load((SPECS / "paper.yaml").read_text())
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def with_rho(r, base=PAPER):
    data = copy.deepcopy(base)
    data["design"]["max_rho"] = r
    data.pop("expect", None)
    return spec_from_dict(data)


@pytest.fixture(scope="module")
def free():
    return synthesize(spec_from_dict(copy.deepcopy(PAPER)), iterations=20)


@pytest.fixture(scope="module")
def required(free):
    # below what the free design reaches: the requirement is active
    return synthesize(with_rho(0.5 * free.rho), iterations=20), 0.5 * free.rho


def rho_by_numpy(spec, result) -> float:
    plant, *_ = plant_from_spec(spec)
    Acl, _ = closed_loop(plant, result.F, result.L)
    return float(np.abs(np.linalg.eigvals(monodromy(Acl))).max())


def test_the_requirement_holds_by_numpy_eigenvalues(free, required):
    r_result, r = required
    assert rho_by_numpy(r_result.spec, r_result) < r < free.rho
    assert r_result.rho_met and r_result.ok and r_result.verification.ok
    assert r_result.rho == pytest.approx(rho_by_numpy(r_result.spec, r_result), rel=1e-9)
    h = np.array(r_result.gamma_history)
    assert np.all(np.diff(h) <= DEFAULTS.algorithm.accept_rtol * h[:-1])
    assert r_result.gamma >= 0.99 * free.gamma        # a requirement costs γ, never gains much


def test_the_decay_certificate_is_a_lyapunov_proof():
    spec = spec_from_dict(copy.deepcopy(PAPER))
    plant, *_ = plant_from_spec(spec)
    r = synthesize(spec, iterations=2)
    Acl, _ = closed_loop(plant, r.F, r.L)
    rho = float(np.abs(np.linalg.eigvals(monodromy(Acl))).max())
    lmi = DecayLMI(plant, (2 * rho) ** (1 / plant.M))
    Q = lmi.certificate(Acl)
    for k in range(plant.M):
        gap = lmi.rho0 ** 2 * Q[k] - Acl[k].T @ Q[(k + 1) % plant.M] @ Acl[k]
        np.testing.assert_allclose(gap, lmi.rho0 ** 2 * np.eye(Q.shape[1]), atol=1e-8)
    assert DecayLMI(plant, (0.5 * rho) ** (1 / plant.M)).certificate(Acl) is None


def test_the_decay_lmi_in_problem1_agrees_between_the_barrier_and_clarabel(free):
    from mrdesign.lmi.loop import Loop
    from mrdesign.lmi.problem1 import Problem1
    from mrdesign.methods.analysis import analysis_lmi
    from mrdesign.methods.family import family_barrier, family_problem1
    from mrdesign.plant.lifting import lifted_norm

    plant, _, E1k, E2k = plant_from_spec(free.spec)
    Acl, Bcl = closed_loop(plant, free.F, free.L)
    g = lifted_norm(Acl, Bcl, E1k, E2k)
    _, P, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), g)
    prob = Problem1(plant, E1k, E2k, P, g, free.F, free.L)
    lmi = DecayLMI(plant, (1.01 * free.rho) ** (1 / plant.M))   # nearly active
    decay = [(lmi, lmi.certificate(Acl))]
    Fb, Lb, gb, _ = family_barrier([prob], "test", decay=decay)
    opts = DEFAULTS.clarabel.problem1_options["clarabel"][0]
    Fc, Lc, gc, _ = family_problem1([prob], "test", opts, decay=decay)
    assert gb == pytest.approx(gc, rel=1e-4)
    for F, L in ((Fb, Lb), (Fc, Lc)):
        assert lmi.met(closed_loop(plant, F, L)[0])
    _, _, g_free, _ = family_barrier([prob], "test")
    assert g_free <= gb * (1 + 1e-6)                 # the constraint can only cost


SLOW_MODE = {"name": "slow-mode", "plant": {"A": [[0.5, 0], [0, 1.2]], "B": [[0], [1]],
                                            "C": [[1, 1]]},
             "sensors": [{"name": "y", "period": 1}], "actuators": [{"name": "u", "period": 2}]}


@pytest.mark.parametrize("r, reachable", [(0.1, False), (0.4, True)])
def test_a_requirement_out_of_reach_is_refused_with_what_it_means(r, reachable):
    """The mode at 0.5 is unreachable (B's first row is 0): every loop's monodromy over M = 2
    steps keeps the eigenvalue 0.25, so ρ(Φ) < 0.1 is out of reach, and 0.4 is not."""
    spec = spec_from_dict({**SLOW_MODE, "design": {"max_rho": r}})
    if reachable:
        res = synthesize(spec, iterations=2)
        assert res.rho_met and 0.25 * (1 - 1e-9) <= rho_by_numpy(spec, res) < r
        return
    with pytest.raises(SolverError) as exc:
        synthesize(spec, iterations=2)
    assert "design.max_rho = 0.1" in " ".join(exc.value.lines())


@pytest.mark.parametrize("value, words", [(0, "(0, 1]"), (1.5, "(0, 1]"), ("fast", "number")])
def test_a_bad_max_rho_is_refused(value, words):
    with pytest.raises(SpecError) as exc:
        with_rho(value)
    assert any(p.startswith("design.max_rho:") and words in p for p in exc.value.problems)


def test_synth_reports_the_requirement(tmp_path, required):
    _, r = required
    data = copy.deepcopy(PAPER)
    data["design"]["max_rho"] = float(r)
    data.pop("expect")
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(data))
    out = CliRunner().invoke(app, ["synth", str(tmp_path / "r.yaml"), "-n", "5", "--no-bound",
                                   "--out", str(tmp_path / "r")], env=ENV)
    assert out.exit_code == 0, out.output
    assert "design.max_rho" in out.output and "met" in out.output
