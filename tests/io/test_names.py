"""State names (``plant.states``) carried through a design: result JSON, exports, the trace CSV
and the figures, and read from a python-control system's state labels; the figures' axes."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.io
import yaml
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.io.export import load_control
from mrdesign.spec.frommodel import spec_from_statespace

from tests.support import SPECS

ENV = {"COLUMNS": "120", "NO_COLOR": "1"}
STATES = [{"name": "angle", "unit": "rad"}, {"name": "rate", "unit": "rad/s"}, "pos"]
DESIGN_STATES = ["angle", "rate", "pos", "u1_held", "u2_held"]


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module")
def named(tmp_path_factory):
    d = tmp_path_factory.mktemp("names")
    data = yaml.safe_load((SPECS / "single-rate.yaml").read_text())
    data["plant"]["states"] = STATES
    data["input_model"] = "hold"
    data["sample_time"] = 0.1
    data.pop("expect")
    (d / "named.yaml").write_text(yaml.safe_dump(data))
    r = run("synth", d / "named.yaml", "--out", d / "named", "-n", "2", "--no-bound", "-q")
    assert r.exit_code == 0, r.output
    return d


def test_the_result_json_names_the_states_and_their_units(named):
    doc = json.loads((named / "named.json").read_text())
    assert doc["plant"]["states"] == ["angle", "rate", "pos"]
    assert doc["plant"]["state_units"] == ["rad", "rad/s", ""]
    assert doc["plant"]["design_states"] == DESIGN_STATES
    assert len(doc["plant"]["design_states"]) == doc["dimensions"]["N_d"]


def test_the_exports_carry_the_state_names(named):
    npz = named / "named.npz"
    for fmt in ("json", "mat", "control"):
        r = run("export", npz, "--to", fmt)
        assert r.exit_code == 0, r.output
    g = json.loads((named / "named.gains.json").read_text())
    assert g["states"] == DESIGN_STATES and g["actuators"] == ["u1", "u2"]
    m = scipy.io.loadmat(named / "named.mat")
    assert [str(np.ravel(c)[0]) for c in m["states"].ravel()] == DESIGN_STATES
    systems = load_control(named / "named.control.npz")
    assert systems["plant"].state_labels == [f"{s}[k=0]" for s in DESIGN_STATES]


def test_the_trace_csv_and_the_figures_use_the_state_names(named):
    pytest.importorskip("matplotlib")
    r = run("simulate", named / "named.npz", "--out", named / "trace", "--csv", "--steps",
            "20", "--plot", named / "figs")
    assert r.exit_code == 0, r.output
    header = (named / "trace.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "k", "x_angle"]
    assert "xhat_u2_held" in header and "e_pos" in header and "y_y2" in header
    for png in ("states", "errors", "signals", "schedule", "gamma_history"):
        assert (named / "figs" / f"{png}.png").stat().st_size > 5_000, png
    doc = json.loads((named / "trace.json").read_text())
    assert doc["states"] == DESIGN_STATES


def test_a_statespace_model_gives_its_state_labels_unless_they_are_controls_defaults():
    A = [[0.9, 0.1], [0.0, 0.8]]
    sys = control.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], 0, 0.1, states=["pos", "vel"])
    assert spec_from_statespace(sys).states == ("pos", "vel")
    plain = control.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], 0, 0.1)
    assert spec_from_statespace(plain).states == ("x1", "x2")


def test_a_flat_gamma_history_is_drawn_on_a_range_of_a_tenth_of_a_percent():
    from mrdesign.io.plots import gamma_limits

    lo, hi = gamma_limits([1.4793901, 1.47939, 1.47939])
    assert lo < 1.47939 and hi > 1.4793901 and hi - lo == pytest.approx(1e-3 * 1.4793901)
    assert gamma_limits([40.0, 35.0, 30.6]) is None          # a falling history: its own range
    assert gamma_limits([np.nan]) is None
