"""A continuous plant between the samples (``simulate``, ``simulation.substeps``): exact at the
sample instants, checked against the discrete step and against an ODE solver in between."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from mrdesign.api import simulate_file
from mrdesign.cli import app
from mrdesign.simulation import between_samples
from mrdesign.spec.continuous import zero_order_hold

from tests.support import SPECS

ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


@pytest.fixture(scope="module")
def lateral(tmp_path_factory):
    d = tmp_path_factory.mktemp("lateral")
    r = CliRunner().invoke(app, ["synth", str(SPECS / "lateral.yaml"), "--out", str(d / "g"),
                                 "-n", "3", "--no-bound", "-q"], env=ENV)
    assert r.exit_code == 0, r.output
    return d


def test_the_fine_grid_meets_the_samples_and_an_ode_solver(lateral):
    d, spec, trace = simulate_file(lateral / "g.npz", steps=60, seed=2)
    sub = 8
    fine = between_samples(spec, d, trace, sub)
    n, h = spec.n, spec.sample_time
    X = fine.x.reshape(60, sub, n)
    np.testing.assert_array_equal(X[:, 0], trace.x[:, :n])         # the sample instants
    # the last point of each step carried h/sub further is the next sample (e^{A h} composed)
    Ac, Bc, B2c = (np.asarray(M) for M in spec.continuous)
    A1, B1, B21 = zero_order_hold(Ac, Bc, B2c, h / sub)
    nxt = X[:-1, -1] @ A1.T + trace.u[:-1] @ B1.T + trace.dv[:-1] @ B21.T
    scale = np.abs(trace.x[:, :n]).max()
    assert np.abs(nxt - trace.x[1:, :n]).max() <= 1e-10 * scale
    # between the samples: the ODE with the step's input and noise held
    k = 17
    ode = solve_ivp(lambda t, x: Ac @ x + Bc @ trace.u[k] + B2c @ trace.dv[k], (0.0, h),
                    trace.x[k, :n], t_eval=h * np.arange(sub) / sub, rtol=1e-11, atol=1e-14)
    assert np.abs(ode.y.T - X[k]).max() <= 1e-8 * scale


def test_simulate_reports_the_peak_between_the_samples(lateral, tmp_path):
    r = CliRunner().invoke(app, ["simulate", str(lateral / "g.npz"), "--steps", "80", "--out",
                                 str(tmp_path / "t"), "--json"], env=ENV)
    assert r.exit_code == 0, r.output
    its = json.loads(r.stdout)["intersample"]
    assert its["substeps"] == 10 and its["z_peak"] >= its["z_peak_at_samples"] > 0
    with np.load(tmp_path / "t.npz", allow_pickle=False) as z:
        assert z["t_fine"].shape == (800,) and z["z_fine"].shape[0] == 800
        assert np.linalg.norm(z["z_fine"], axis=1).max() == pytest.approx(its["z_peak"])
    r = CliRunner().invoke(app, ["simulate", str(lateral / "g.npz"), "--steps", "80", "--out",
                                 str(tmp_path / "t2")], env=ENV)
    assert "between the samples" in r.output


def test_a_discrete_plant_has_no_intersample(tmp_path):
    r = CliRunner().invoke(app, ["synth", str(SPECS / "paper.yaml"), "--out", str(tmp_path / "p"),
                                 "-n", "1", "--no-bound", "-q"], env=ENV)
    assert r.exit_code == 0
    r = CliRunner().invoke(app, ["simulate", str(tmp_path / "p.npz"), "--steps", "20", "--out",
                                 str(tmp_path / "t"), "--json"], env=ENV)
    assert json.loads(r.stdout)["intersample"] is None
