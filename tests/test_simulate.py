"""The step-by-step simulation against the closed-loop recursion, and the figures."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.plant.periodic import closed_loop
from mrdesign.io.results import write_design
from mrdesign.simulation import Law, simulate

runner = CliRunner()
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def _recursion_error(r, tr):
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    s = np.concatenate([tr.x[0], tr.e[0]])
    worst = 0.0
    for k in range(len(tr.k) - 1):
        kk = k % r.plant.M
        s = Acl[kk] @ s + Bcl[kk] @ np.concatenate([tr.dv[k], tr.dw[k]])
        worst = max(worst, np.abs(s - np.concatenate([tr.x[k + 1], tr.e[k + 1]])).max())
        z = r.E1k[kk] @ np.concatenate([tr.x[k], tr.e[k]]) \
            + r.E2k[kk] @ np.concatenate([tr.dv[k], tr.dw[k]])
        worst = max(worst, np.abs(z - tr.z[k]).max())
    return worst


@pytest.mark.parametrize("which", ["paper_result", "hold_result"])
def test_simulation_equals_closed_loop_recursion(which, request):
    r = request.getfixturevalue(which)
    tr = simulate(r.spec, r, steps=200)
    assert _recursion_error(r, tr) <= 1e-10 * max(1.0, np.abs(tr.x).max())


def test_samples_exist_only_when_scheduled(paper_result):
    r = paper_result
    tr = simulate(r.spec, r, steps=48)
    for k in range(48):
        s = r.plant.S[k % 12] > 0
        assert np.all(np.isnan(tr.y[k][~s])) and np.all(np.isfinite(tr.y[k][s]))
        t = r.plant.T[k % 12] > 0
        assert np.all(tr.u[k][~t] == 0.0)  # zero model: no update, no input


def test_hold_model_input_constant_between_updates(hold_result):
    r = hold_result
    tr = simulate(r.spec, r, steps=60)
    for k in range(1, 60):
        t = r.plant.T[k % r.plant.M] > 0
        np.testing.assert_array_equal(tr.u[k][~t], tr.u[k - 1][~t])
    assert np.any(tr.u[1:] != tr.u[:-1])  # it does change at updates


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_gsim_below_gamma_from_rest(paper_result, seed):
    r = paper_result
    tr = simulate(r.spec, r, seed=seed, x0=np.zeros(3),
                  xhat0=np.zeros(3))
    assert 0 < tr.gsim < r.gamma


def test_same_seed_same_trace(paper_result):
    r = paper_result
    a = simulate(r.spec, r, seed=4)
    b = simulate(r.spec, r, seed=4)
    c = simulate(r.spec, r, seed=5)
    for key, val in a.arrays().items():
        np.testing.assert_array_equal(val, b.arrays()[key])
    assert not np.array_equal(a.dv, c.dv)
    assert np.all(a.dv[500:] == 0) and np.all(a.dw[500:] == 0)
    assert a.dv[:500].std() == pytest.approx(0.1, rel=0.1)


def _as_controller(r):
    """The observer-based law in controller form: (A_k - B_k F_k - L_k C_k, L_k, -F_k, 0)."""
    from mrdesign.lmi.bound import Controller
    p = r.plant
    return Controller(p.Ak - p.Bk @ r.F - r.L @ p.Ck, r.L.copy(), -r.F,
                      np.zeros((p.M, p.m, p.q)))


@pytest.mark.parametrize("which", ["paper_result", "hold_result"])
def test_observer_in_controller_form_simulates_the_same_loop(which, request):
    r = request.getfixturevalue(which)
    obs = simulate(r.spec, r, steps=150, xhat0=np.zeros(3))
    ctl = simulate(r.spec, Law(r.plant, r.E1k, r.E2k, controller=_as_controller(r)),
                   steps=150)
    assert ctl.xhat.shape == (150, 0) and ctl.e.shape == (150, 0)
    scale = max(1.0, np.abs(obs.x).max())
    for key in ("x", "u", "z"):
        np.testing.assert_allclose(getattr(ctl, key), getattr(obs, key), rtol=0,
                                   atol=1e-10 * scale)
    np.testing.assert_allclose(ctl.xc, obs.xhat, rtol=0, atol=1e-10 * scale)


@pytest.fixture(scope="module")
def bound_npz(tmp_path_factory):
    from tests.support import SPECS
    out = tmp_path_factory.mktemp("bound") / "b"
    r = runner.invoke(app, ["bound", str(SPECS / "paper.yaml"), "--out", str(out)],
                      env=ENV)
    assert r.exit_code == 0, r.stderr
    return out.with_suffix(".npz")


def test_a_bound_controller_simulates_its_closed_loop(bound_npz):
    from mrdesign.io.results import load_design
    from mrdesign.lmi.bound import BoundLMI
    from mrdesign.spec import spec_from_text
    d = load_design(bound_npz)
    spec = spec_from_text(d.spec_yaml)
    tr = simulate(spec, d, steps=120)
    Acl, Bcl, Ccl, Dcl = BoundLMI(d.plant, d.E1k, d.E2k).closed_loop(d.controller)
    s = np.concatenate([tr.x[0], tr.xc[0]])
    worst = 0.0
    for k in range(119):
        kk = k % d.plant.M
        w = np.concatenate([tr.dv[k], tr.dw[k]])
        worst = max(worst, np.abs(Ccl[kk] @ s + Dcl[kk] @ w - tr.z[k]).max())
        s = Acl[kk] @ s + Bcl[kk] @ w
        worst = max(worst, np.abs(s - np.concatenate([tr.x[k + 1], tr.xc[k + 1]])).max())
    assert worst <= 1e-9 * max(1.0, np.abs(tr.x).max())


def test_simulate_cli_runs_a_bound_controller(bound_npz, tmp_path):
    r = runner.invoke(app, ["simulate", "--gains", str(bound_npz), "--zero-initial", "--out",
                            str(tmp_path / "t"), "--plot", str(tmp_path / "f"), "--json"],
                      env=ENV)
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert 0 < doc["gsim"] < doc["gamma"]      # from rest, below the controller's norm
    assert doc["x0"] == [0, 0, 0] and doc["xhat0"] is None
    with np.load(tmp_path / "t.npz", allow_pickle=False) as z:
        assert z["xc"].shape == (600, 3) and z["xhat"].shape == (600, 0)
    assert (tmp_path / "f" / "states.png").exists()
    assert not (tmp_path / "f" / "errors.png").exists()     # no estimate, no error figure
    assert not (tmp_path / "f" / "gamma_history.png").exists()  # no iterations to draw
    assert (tmp_path / "f" / "signals.png").exists()


@pytest.fixture(scope="module")
def paper_npz(paper_result, tmp_path_factory):
    npz, _, _ = write_design(paper_result, tmp_path_factory.mktemp("sim") / "paper")
    return npz


def test_simulate_cli_files_and_plots(paper_npz, tmp_path):
    r = runner.invoke(app, ["simulate", "--gains", str(paper_npz), "--out",
                            str(tmp_path / "tr"), "--plot", str(tmp_path / "fig"), "--json"],
                      env=ENV)
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["steps"] == 600 and doc["seed"] == 0 and 0 < doc["gsim"]
    assert doc["x0"] == [3, 3, 3] and doc["xhat0"] == [0, 0, 0]     # the paper's run
    with np.load(tmp_path / "tr.npz", allow_pickle=False) as z:
        assert set(z.files) == {"k", "x", "xhat", "e", "xc", "u", "y", "dv", "dw", "z"}
        assert z["xhat"].shape == (600, 3) and z["xc"].shape == (600, 0)
        assert z["x"].shape == (600, 3) and z["y"].shape == (600, 2)
        assert np.isnan(z["y"][0, 0]) and np.isfinite(z["y"][0, 1])  # k = 0 reads y2 only
    for name in ("gamma_history", "states", "errors", "schedule"):
        png = tmp_path / "fig" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 15_000  # a real figure, not an empty canvas


def test_simulate_csv_and_overrides(paper_npz, tmp_path):
    r = runner.invoke(app, ["simulate", "--gains", str(paper_npz), "--out",
                            str(tmp_path / "c"), "--csv", "--steps", "50", "--seed", "3",
                            "--zero-initial"], env=ENV)
    assert r.exit_code == 0, r.stderr
    lines = (tmp_path / "c.csv").read_text().splitlines()
    assert lines[0].startswith("k,x1,x2,x3,xhat1") and "y_y1" in lines[0]
    assert len(lines) == 51
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["steps"] == 50 and doc["seed"] == 3 and doc["gsim"] < doc["gamma"]
    assert doc["x0"] == [0, 0, 0] and doc["xhat0"] == [0, 0, 0]
    assert "Gsim" in r.stdout


def test_synth_plot(tmp_path):
    from tests.support import SPECS
    r = runner.invoke(app, ["synth", str(SPECS / "paper.yaml"), "-n", "2", "-q", "--out",
                            str(tmp_path / "p"), "--plot", str(tmp_path / "f")], env=ENV)
    assert r.exit_code == 0
    assert (tmp_path / "f" / "gamma_history.png").stat().st_size > 10_000


def test_missing_matplotlib_is_a_clear_error(paper_npz, tmp_path, monkeypatch):
    import builtins
    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(name)
        return real(name, *a, **k)
    monkeypatch.setattr(builtins, "__import__", fake)
    r = runner.invoke(app, ["simulate", "--gains", str(paper_npz), "--out",
                            str(tmp_path / "t"), "--plot", str(tmp_path / "f")], env=ENV)
    assert r.exit_code == 2 and "pip install 'mrdesign[plot]'" in r.stderr
    assert not (tmp_path / "t.npz").exists()


@pytest.mark.parametrize("blocker", ["file", "parent"])
def test_a_plot_path_that_cannot_be_a_folder_is_refused_before_writing(paper_npz, tmp_path,
                                                                       blocker):
    spec_file = tmp_path / "my.yaml"
    spec_file.write_text("not a folder\n")
    plot = spec_file if blocker == "file" else spec_file / "figs"
    r = runner.invoke(app, ["simulate", "--gains", str(paper_npz), "--plot", str(plot),
                            "-o", str(tmp_path / "pf")], env=ENV)
    assert r.exit_code == 2, r.output
    assert "--plot" in r.stderr and "internal error" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my.yaml"]
    assert spec_file.read_text() == "not a folder\n"


def test_synth_refuses_a_plot_file_before_designing(tmp_path):
    from tests.support import SPECS
    (tmp_path / "f").write_text("x")
    r = runner.invoke(app, ["synth", str(SPECS / "paper.yaml"), "-n", "1", "--out",
                            str(tmp_path / "p"), "--plot", str(tmp_path / "f")], env=ENV)
    assert r.exit_code == 2 and "not a folder" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]
