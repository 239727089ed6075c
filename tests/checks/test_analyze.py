"""`mrdesign analyze`: a design checked from its NPZ alone; bad files refused with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.plant.periodic import closed_loop, monodromy, spectral_radius
from mrdesign.io.results import NPZ_KEYS, write_design

from tests.support import SPECS

runner = CliRunner()
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def run(*args):
    return runner.invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module")
def paper_npz(paper_result, tmp_path_factory):
    d = tmp_path_factory.mktemp("an")
    npz, _, _ = write_design(paper_result, d / "paper")
    return npz


def _arrays(npz):
    with np.load(npz, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_analyze_paper_design(paper_npz, paper_result):
    r = run("analyze", "--gains", paper_npz, "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["ok"] and doc["problems"] == []
    nu = doc["lifted_hinf_norm"]
    assert abs(doc["gamma"] - nu) <= 1e-4 * nu
    assert abs(doc["gamma_lmi"] - nu) <= 1e-4 * nu
    assert doc["relative_difference"] <= 1e-4
    assert doc["certificate"]["eigenvalue_margin"] > 0
    # its own analysis P (not the design's) certifies γ_c = ν(1 + 1e-6), checked in numpy
    assert doc["certificate"]["solver_status"].startswith("analysis P")
    assert doc["relative_difference"] <= 1.01e-6
    assert doc["stability"]["rho_closed_loop"] == pytest.approx(
        paper_result.verification.stability.rho_closed_loop, rel=1e-9)
    assert doc["schedule"][0] == {"k": 0, "read": ["y2"], "updated": ["u1", "u2"]}
    assert doc["schedule"][1] == {"k": 1, "read": ["y1"], "updated": []}
    table = run("analyze", "--gains", paper_npz)
    assert table.exit_code == 0
    for words in ("lifted H∞ norm", "certificate margin", "sensors read", "verified"):
        assert words in table.stdout


def test_out_file(paper_npz, tmp_path):
    r = run("analyze", "--gains", paper_npz, "--out", tmp_path / "rep.json")
    assert r.exit_code == 0
    assert json.loads((tmp_path / "rep.json").read_text())["ok"] is True


def test_destabilised_gains_exit_1(paper_npz, paper_result, tmp_path):
    a = _arrays(paper_npz)
    pl = paper_result.plant
    for scale in (3.0, 5.0, 10.0, 30.0):
        F = a["F"] * scale
        Acl, _ = closed_loop(pl, F, a["L"])
        if spectral_radius(monodromy(Acl)) > 1:
            break
    else:
        pytest.fail("scaling F did not destabilise the loop")
    a["F"] = F
    np.savez(tmp_path / "bad.npz", **a)
    r = run("analyze", "--gains", tmp_path / "bad.npz", "--json")
    assert r.exit_code == 1
    assert json.loads(r.stdout)["stability"]["stable"] is False
    assert "not stable" in r.stderr


def test_gamma_mismatch_against_rtol(paper_npz):
    r = run("analyze", "--gains", paper_npz, "--rtol", "1e-9")
    assert r.exit_code == 1 and "differ by" in r.stderr


def test_truncated_npz_exit_2(paper_npz, tmp_path):
    raw = paper_npz.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    r = run("analyze", "--gains", tmp_path / "cut.npz")
    assert r.exit_code == 2
    assert "truncated or corrupt" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_object_array_exit_2(paper_npz, tmp_path):
    a = _arrays(paper_npz)
    a["F"] = np.array([{"evil": 1}, 2], dtype=object)
    np.savez(tmp_path / "obj.npz", **a)
    r = run("analyze", "--gains", tmp_path / "obj.npz")
    assert r.exit_code == 2 and "'F' holds Python objects" in r.stderr


def test_missing_key_exit_2(paper_npz, tmp_path):
    a = _arrays(paper_npz)
    del a["L"]
    np.savez(tmp_path / "miss.npz", **a)
    r = run("analyze", "--gains", tmp_path / "miss.npz")
    assert r.exit_code == 2 and "missing key L" in r.stderr


@pytest.mark.parametrize("key, value, words", [
    ("F", np.zeros((12, 2, 4)), "F has shape (12, 2, 4), (12, 2, 3) expected"),
    ("S", np.full((12, 2), 0.5), "S must hold only 0 and 1"),
    ("Ak", np.full((12, 3, 3), np.nan), "Ak contains NaN"),
    ("spec_yaml", np.zeros(3), "spec_yaml must be a string"),
])
def test_inconsistent_npz_exit_2(paper_npz, tmp_path, key, value, words):
    a = _arrays(paper_npz)
    a[key] = value
    np.savez(tmp_path / "x.npz", **a)
    r = run("analyze", "--gains", tmp_path / "x.npz")
    assert r.exit_code == 2 and words in r.stderr


def test_not_an_npz_and_missing_file(tmp_path):
    (tmp_path / "t.npz").write_text("hello")
    assert run("analyze", "--gains", tmp_path / "t.npz").exit_code == 2
    r = run("analyze", "--gains", tmp_path / "none.npz")
    assert r.exit_code == 2 and "file not found" in r.stderr


def test_other_spec(paper_npz, tmp_path):
    data = yaml.safe_load((SPECS / "paper.yaml").read_text())
    data["plant"]["A"][1][1] = 1.12   # a perturbed plant, same schedule
    (tmp_path / "pert.yaml").write_text(yaml.safe_dump(data))
    r = run("analyze", "--gains", paper_npz, "--spec", tmp_path / "pert.yaml", "--json")
    doc = json.loads(r.stdout)
    assert "pert.yaml" in doc["evaluated_on"]
    assert r.exit_code == (0 if doc["ok"] else 1)
    assert doc["lifted_hinf_norm"] != pytest.approx(json.loads(
        run("analyze", "--gains", paper_npz, "--json").stdout)["lifted_hinf_norm"], rel=1e-6)
    data["sensors"][1]["period"] = 8  # M = 24: the gains do not fit
    (tmp_path / "m24.yaml").write_text(yaml.safe_dump(data))
    r = run("analyze", "--gains", paper_npz, "--spec", tmp_path / "m24.yaml")
    assert r.exit_code == 2 and "M = 24 (the gains have 12)" in r.stderr


def test_npz_keys_contract(paper_npz):
    assert set(_arrays(paper_npz)) == set(NPZ_KEYS)
