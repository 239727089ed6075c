"""`mrdesign export`: MATLAB, python-control and JSON copies of a design, checked against it."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.io
from typer.testing import CliRunner

from mrdesign.lmi.bound import BoundLMI
from mrdesign.cli import app
from mrdesign.io.export import load_control
from mrdesign.io.results import controller_of
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import closed_loop
from mrdesign.io.results import load_design

from tests.support import SPECS

ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    r = run("synth", SPECS / "paper.yaml", "--out", d / "paper", "-n", "3", "--no-bound", "-q")
    assert r.exit_code == 0, r.output
    return d / "paper.npz"


def test_mat_file_equals_the_npz(design):
    r = run("export", design, "--to", "mat")
    assert r.exit_code == 0, r.output
    m = scipy.io.loadmat(design.with_suffix(".mat"))
    d = load_design(design)
    with np.load(design, allow_pickle=False) as z:
        assert m["F"].shape == (2, 3, 12) and m["L"].shape == (3, 2, 12)
        for k in range(12):                       # MATLAB F(:,:,k+1) is F_k
            np.testing.assert_array_equal(m["F"][:, :, k], z["F"][k])
            np.testing.assert_array_equal(m["L"][:, :, k], z["L"][k])
            np.testing.assert_array_equal(m["Ak"][:, :, k], z["Ak"][k])
            np.testing.assert_array_equal(m["E1k"][:, :, k], z["E1k"][k])
        np.testing.assert_array_equal(m["S"], z["S"])
        np.testing.assert_array_equal(m["T"], z["T"])
        assert m["gamma"].item() == float(z["gamma"])
        np.testing.assert_array_equal(m["gamma_history"].ravel(), z["gamma_history"])
    assert str(m["spec_yaml"][0]) == d.spec_yaml
    # the README's MATLAB lines, in numpy: the closed loop at k = 3 from the pages
    k = 3
    Ak, Bk, Ck = m["Ak"][:, :, k], m["Bk"][:, :, k], m["Ck"][:, :, k]
    F, L = m["F"][:, :, k], m["L"][:, :, k]
    N = int(m["N_d"].item())
    Acl = np.block([[Ak - Bk @ F, Bk @ F], [np.zeros((N, N)), Ak - L @ Ck]])
    np.testing.assert_array_equal(Acl, closed_loop(d.plant, d.F, d.L)[0][k])


def test_control_export_has_the_norm_gamma(design, tmp_path):
    out = tmp_path / "loop.control.npz"
    assert run("export", design, "--to", "control", "--out", out).exit_code == 0
    systems = load_control(out)
    G, K = systems["closed_loop"], systems["controller"]
    assert G.dt is True and K.dt is True
    d = load_design(design)
    Acl, Bcl = closed_loop(d.plant, d.F, d.L)
    nu = lifted_norm(Acl, Bcl, d.E1k, d.E2k)
    norm = control.linfnorm(G)[0]           # python-control's own H∞ norm
    assert norm == pytest.approx(nu, rel=1e-8)
    assert norm == pytest.approx(d.gamma, rel=1e-4) and norm <= d.gamma
    assert (K.ninputs, K.noutputs, K.nstates) == (12 * 2, 12 * 2, 12 * 3)


def test_exported_controller_reproduces_the_loop(design):
    """Ac = A - BF - LC, Bc = L, Cc = -F closed with the plant by the bound's (independent)
    interconnection gives the observer-based loop's norm."""
    d = load_design(design)
    loop = BoundLMI(d.plant, d.E1k, d.E2k).closed_loop(controller_of(d))
    Acl, Bcl = closed_loop(d.plant, d.F, d.L)
    assert lifted_norm(*loop) == pytest.approx(lifted_norm(Acl, Bcl, d.E1k, d.E2k), rel=1e-9)


def test_json_export(design):
    assert run("export", design, "--to", "json").exit_code == 0
    doc = json.loads(design.with_name("paper.gains.json").read_text())
    with np.load(design, allow_pickle=False) as z:
        np.testing.assert_array_equal(np.array(doc["F"]), z["F"])
        np.testing.assert_array_equal(np.array(doc["L"]), z["L"])
        assert doc["gamma"] == float(z["gamma"]) and doc["M"] == 12
        np.testing.assert_array_equal(np.array(doc["S"]), z["S"])


def test_export_json_reports_the_file_it_wrote(design, tmp_path):
    import hashlib
    target = tmp_path / "g.mat"
    r = run("export", design, "--to", "mat", "-o", target, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    data = target.read_bytes()
    one = {"file": str(target), "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert doc == {"ok": True, "design": str(design), "format": "mat", "files": [one], **one}
    r = run("export", design, "--to", "json", "-o", "-", "--json")
    assert r.exit_code == 2 and "both write to stdout" in r.stderr and not r.stdout
    r = run("export", tmp_path / "missing.npz", "--to", "mat", "--json")
    assert r.exit_code == 2 and json.loads(r.stdout)["ok"] is False


def test_controller_npz_exports(tmp_path):
    assert run("bound", SPECS / "single-rate.yaml", "--out", tmp_path / "b").exit_code == 0
    assert run("export", tmp_path / "b.npz", "--to", "mat").exit_code == 0
    m = scipy.io.loadmat(tmp_path / "b.mat")
    assert "Ac" in m and "F" not in m
    assert run("export", tmp_path / "b.npz", "--to", "control").exit_code == 0
    G = load_control(tmp_path / "b.control.npz")["closed_loop"]
    doc = json.loads((tmp_path / "b.json").read_text())
    assert control.linfnorm(G)[0] == pytest.approx(doc["controller_lifted_hinf_norm"], rel=1e-6)


def test_bad_export_inputs(design, tmp_path):
    r = run("export", design, "--to", "xls")
    assert r.exit_code == 2 and "--to: expected one of mat, json, control" in r.stderr
    r = run("export", tmp_path / "missing.npz", "--to", "mat")
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert not list(tmp_path.glob("*.mat"))
