"""Plants as engineers have them: a continuous-time model with a sample time and channel rates
in Hz or periods in seconds, from YAML, from a python-control StateSpace or from a MATLAB file."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io
import yaml
from scipy.linalg import expm
from typer.testing import CliRunner

from mrdesign import spec_from_statespace
from mrdesign.cli import app
from mrdesign.errors import SpecError
from mrdesign.spec import spec_from_dict
from tests.support import CART

def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "120",
                                                                 "NO_COLOR": "1"})


def _zoh(A, B, h):
    """e^{[[A, B], [0, 0]] h}: the zero-order hold, computed here by expm, not by the code's
    scipy.signal.cont2discrete."""
    n, m = A.shape[0], B.shape[1]
    E = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * h)
    return E[:n, :n], E[:n, n:]


def test_rates_become_steps_and_the_plant_its_zero_order_hold():
    s = spec_from_dict(CART)
    assert s.domain == "continuous" and s.sample_time == 0.01
    assert [c.period for c in s.sensors + s.actuators] == [4, 1, 2] and s.M == 4
    A, B = np.array(CART["plant"]["A"], float), np.array(CART["plant"]["B"], float)
    B2 = np.array(CART["plant"]["B2"], float)
    Ad, BB = _zoh(A, np.hstack([B, B2]), 0.01)
    np.testing.assert_allclose(s.A, Ad, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.B, BB[:, :1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.B2, BB[:, 1:], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.continuous[0], A)


def test_a_continuous_spec_designs_end_to_end(tmp_path):
    """synth on the YAML: the NPZ's A_k hold the zero-order hold to 1e-12 (with the held
    inputs as extra states: a continuous spec without input_model holds, as a DAC does), and
    NPZ and JSON carry the sample time and the continuous data; the trace has t in seconds."""
    spec = tmp_path / "cart.yaml"
    spec.write_text(yaml.safe_dump(CART))
    r = run("synth", spec, "--out", tmp_path / "cart", "--no-bound", "--quiet")
    assert r.exit_code == 0, r.output
    A = np.array(CART["plant"]["A"], float)
    Ad, _ = _zoh(A, np.array(CART["plant"]["B"], float), 0.01)
    n, m = A.shape[0], 1
    assert "input_model" not in CART
    with np.load(tmp_path / "cart.npz", allow_pickle=False) as z:
        assert float(z["sample_time"]) == 0.01
        assert z["Ak"].shape[1:] == (n + m, n + m)
        for k in range(z["Ak"].shape[0]):
            np.testing.assert_allclose(z["Ak"][k][:n, :n], Ad, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(z["A_cont"], A)
    doc = json.loads((tmp_path / "cart.json").read_text())
    assert doc["sample_time"] == 0.01 and doc["plant"]["domain"] == "continuous"
    assert doc["plant"]["continuous"]["A"] == A.tolist() and doc["ok"]
    r = run("simulate", "--gains", tmp_path / "cart.npz", "--steps", "50", "--out",
            tmp_path / "tr")
    assert r.exit_code == 0, r.output
    with np.load(tmp_path / "tr.npz", allow_pickle=False) as z:
        np.testing.assert_allclose(z["t"], 0.01 * z["k"])
    assert json.loads((tmp_path / "tr.json").read_text())["sample_time"] == 0.01


def test_a_discrete_spec_records_no_sample_time(tmp_path):
    d = {**CART, "plant": {**CART["plant"], "domain": "discrete"}}
    d.pop("sample_time")
    d["sensors"] = [{"period": 4}, {"period": 1}]
    d["actuators"] = [{"period": 2}]
    spec = tmp_path / "d.yaml"
    spec.write_text(yaml.safe_dump(d))
    assert run("synth", spec, "--out", tmp_path / "d", "--no-bound", "--quiet").exit_code == 0
    with np.load(tmp_path / "d.npz", allow_pickle=False) as z:
        assert np.isnan(z["sample_time"]) and "A_cont" not in z.files
    assert json.loads((tmp_path / "d.json").read_text())["sample_time"] is None


@pytest.mark.parametrize("change, words", [
    ({"sensors": [{"name": "cam", "rate_hz": 30}, {"name": "imu", "rate_hz": 100}]},
     ["sensors[0].rate_hz", "30 Hz is 3.33333 steps", "33.3333 Hz (3 steps)", "25 Hz (4 steps)"]),
    ({"actuators": [{"name": "motor", "period_s": 0.025}]},
     ["actuators[0].period_s", "0.02 s (2 steps)", "0.03 s (3 steps)"]),
    ({"sample_time": None}, ["sample_time: expected a number"]),
    ({"actuators": [{"name": "motor", "period_s": 0.02, "period": 2}]},
     ["actuators[0]", "not both period and period_s"]),
])
def test_a_bad_rate_is_refused_naming_the_channel_and_writes_nothing(tmp_path, change, words):
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump({**CART, **change}))
    r = run("synth", spec, "--out", tmp_path / "bad")
    assert r.exit_code == 2 and "Traceback" not in r.output
    for w in words:
        assert w in r.stderr, (w, r.stderr)
    assert not (tmp_path / "bad.npz").exists() and not (tmp_path / "bad.json").exists()


def test_continuous_without_sample_time_names_it():
    d = {k: v for k, v in CART.items() if k != "sample_time"}
    with pytest.raises(SpecError) as exc:
        spec_from_dict(d)
    text = " ".join(exc.value.problems)
    assert "sample_time: missing: plant.domain: continuous" in text
    assert "sensors[0].rate_hz: needs sample_time" in text


def test_spec_from_statespace():
    import control

    G = control.ss(CART["plant"]["A"], CART["plant"]["B"], CART["plant"]["C"], 0,
                   inputs=["motor"], outputs=["cam", "imu"])
    s = spec_from_statespace(G, sensors=[{"rate_hz": 25}, {"rate_hz": 100}],
                             actuators=[{"period_s": 0.02}], sample_time=0.01,
                             plant={"B2": CART["plant"]["B2"]})
    ref = spec_from_dict(CART)
    np.testing.assert_array_equal(s.A, ref.A)
    assert [c.name for c in s.sensors] == ["cam", "imu"] and s.M == 4
    assert yaml.safe_load(s.source_text)["plant"]["domain"] == "continuous"
    Gd = control.c2d(G, 0.05)                        # a discrete model keeps its dt
    sd = spec_from_statespace(Gd, sensors=[1, 2], actuators=[2])
    assert sd.sample_time == 0.05 and sd.domain == "discrete"
    np.testing.assert_array_equal(sd.A, Gd.A)
    with pytest.raises(SpecError, match="needs sample_time"):
        spec_from_statespace(G)
    with pytest.raises(SpecError, match="D is nonzero"):
        spec_from_statespace(control.ss(G.A, G.B, G.C, [[1], [0]]), sample_time=0.01)


def test_new_from_mat(tmp_path):
    A, B = np.array(CART["plant"]["A"], float), np.array(CART["plant"]["B"], float)
    scipy.io.savemat(tmp_path / "m.mat", {"A": A, "B": B, "C": np.eye(2), "Ts": 0.0})
    r = run("new", tmp_path / "m.yaml", "--from-mat", tmp_path / "m.mat", "--sample-time",
            "0.01")
    assert r.exit_code == 0, r.output
    d = yaml.safe_load((tmp_path / "m.yaml").read_text())
    assert d["plant"]["domain"] == "continuous" and d["sample_time"] == 0.01
    assert run("synth", tmp_path / "m.yaml", "-n", "2", "--quiet", "--no-bound", "--out",
               tmp_path / "m").exit_code == 0
    scipy.io.savemat(tmp_path / "bad.mat", {"A": A, "B": np.ones((3, 1)), "C": np.eye(2)})
    r = run("new", tmp_path / "bad.yaml", "--from-mat", tmp_path / "bad.mat")
    assert r.exit_code == 2 and "B: 2 rows expected (rows of A), got 3x1" in r.stderr
    assert not (tmp_path / "bad.yaml").exists()
    scipy.io.savemat(tmp_path / "c.mat", {"A": A, "B": B, "C": np.eye(2), "Ts": 0.0})
    r = run("new", tmp_path / "c.yaml", "--from-mat", tmp_path / "c.mat")
    assert r.exit_code == 2 and "needs sample_time" in r.stderr


def test_new_from_mat_without_ts_but_a_sample_time_is_a_continuous_model(tmp_path):
    """A MATLAB file of a continuous A, B, C saved without Ts, with --sample-time: the spec is
    that model discretised at the sample time (as with Ts = 0), not the matrices taken as a
    discrete plant; without --sample-time it is a discrete plant in steps."""
    A, B = np.array(CART["plant"]["A"], float), np.array(CART["plant"]["B"], float)
    scipy.io.savemat(tmp_path / "m.mat", {"A": A, "B": B, "C": np.eye(2)})
    r = run("new", tmp_path / "m.yaml", "--from-mat", tmp_path / "m.mat", "--sample-time",
            "0.01")
    assert r.exit_code == 0, r.output
    d = yaml.safe_load((tmp_path / "m.yaml").read_text())
    assert d["plant"]["domain"] == "continuous" and d["sample_time"] == 0.01
    s = spec_from_dict(d)
    np.testing.assert_allclose(s.A, _zoh(A, B, 0.01)[0], rtol=0, atol=1e-12)
    r = run("new", tmp_path / "steps.yaml", "--from-mat", tmp_path / "m.mat")
    assert r.exit_code == 0, r.output
    d = yaml.safe_load((tmp_path / "steps.yaml").read_text())
    assert "domain" not in d["plant"] and "sample_time" not in d


@pytest.mark.parametrize("written, seconds", [("1e-2", 0.01), ("1E-2", 0.01), ("10e-3", 0.01),
                                              ("1/100", 0.01), ("0.5 / 50", 0.01)])
def test_a_sample_time_written_as_engineers_write_it(written, seconds):
    """An exponent without a decimal point (which YAML 1.1 reads as a string) and a fraction
    are numbers; the plant is the same as with 0.01, and so are the matrices' entries in that
    notation."""
    from mrdesign.spec import spec_from_text

    text = yaml.safe_dump({k: v for k, v in CART.items() if k != "sample_time"})
    s = spec_from_text(f"sample_time: {written}\n" + text.replace("2.0", "2e0"))
    ref = spec_from_dict(CART)
    assert s.sample_time == pytest.approx(seconds, rel=1e-15)
    np.testing.assert_allclose(s.A, ref.A, rtol=1e-14)
    assert [c.period for c in s.sensors] == [c.period for c in ref.sensors]


@pytest.mark.parametrize("written", ["'1/0'", "1/x", "-1/100"])
def test_a_sample_time_that_is_no_positive_number_is_refused(written):
    from mrdesign.spec import spec_from_text

    text = yaml.safe_dump({k: v for k, v in CART.items() if k != "sample_time"})
    with pytest.raises(SpecError, match="sample_time"):
        spec_from_text(f"sample_time: {written}\n" + text)


def test_rates_that_are_no_whole_steps_get_the_common_base_period():
    """100 Hz beside 30 Hz at 0.01 s: refused with, beside the nearest valid rates, the
    largest base period of every channel (1/300 s), which written as a fraction makes the
    spec valid: 10 and 3 steps."""
    from mrdesign.spec import spec_from_text

    text = yaml.safe_dump({**{k: v for k, v in CART.items() if k != "sample_time"},
                           "sensors": [{"name": "cam", "rate_hz": 30},
                                       {"name": "imu", "rate_hz": 100}],
                           "actuators": [{"name": "motor", "rate_hz": 100}]})
    with pytest.raises(SpecError) as err:
        spec_from_text("sample_time: 0.01\n" + text)
    assert any("largest one is 1/300 s" in p and "sample_time: 1/300" in p
               for p in err.value.problems)
    s = spec_from_text("sample_time: 1/300\n" + text)
    assert [c.period for c in s.sensors + s.actuators] == [10, 3, 3] and s.M == 30


def _with_offsets(sensor: dict, actuator: dict) -> dict:
    return {**CART, "sensors": [{**CART["sensors"][0], **sensor}, CART["sensors"][1]],
            "actuators": [{**CART["actuators"][0], **actuator}]}


def test_offsets_in_seconds_are_whole_steps_of_the_sample_time():
    """offset_s (seconds) is the offset in steps of sample_time: 0.02 s at 0.01 s is 2 steps,
    the same schedule as offset: 2; not a whole step, out of [0, period), with offset too or
    without sample_time: one line naming the field."""
    s = spec_from_dict(_with_offsets({"offset_s": 0.02}, {"offset_s": 0.01}))
    t = spec_from_dict(_with_offsets({"offset": 2}, {"offset": 1}))
    assert [c.offset for c in s.sensors + s.actuators] == [2, 0, 1]
    assert [c.describe() for c in s.sensors + s.actuators] == [
        c.describe() for c in t.sensors + t.actuators]
    cases = [({"offset_s": 0.015}, "sensors[0].offset_s: 0.015 s is 1.5 steps"),
             ({"offset_s": 0.04}, "sensors[0].offset_s: expected a value in [0, 0.04 s)"),
             ({"offset_s": 0.01, "offset": 1}, "sensors[0]: give offset (steps) or offset_s"),
             ({"offset_s": -0.01}, "sensors[0].offset_s: expected a value in [0,")]
    for sensor, words in cases:
        with pytest.raises(SpecError) as e:
            spec_from_dict(_with_offsets(sensor, {}))
        assert any(words in line for line in e.value.lines()), (sensor, e.value.lines())
    from tests.support import SPECS

    steps = yaml.safe_load((SPECS / "paper.yaml").read_text())      # time in steps
    steps["sensors"][0] = {"name": "y1", "period": 2, "offset_s": 0.01}
    with pytest.raises(SpecError) as e:
        spec_from_dict(steps)
    assert any("sensors[0].offset_s: needs sample_time" in line for line in e.value.lines())


def test_a_continuous_model_given_as_discrete_gets_a_hint_when_its_design_fails(tmp_path):
    """A DC motor's continuous A written without plant.domain: the design fails (its A as a
    discrete model has ρ = 298), and the error says what to set; a discrete plant near the
    unit circle gets no such hint."""
    from mrdesign.spec.continuous import continuous_hint
    from tests.support import SPECS

    motor = {"name": "motor",
             "plant": {"A": [[0, 1, 0], [0, -0.5, 12], [0, -40, -300]], "B": [[0], [0], [50]],
                       "C": [[1, 0, 0], [0, 1, 0]]},
             "sensors": [{"period": 2}, {"period": 1}], "actuators": [{"period": 2}]}
    path = tmp_path / "motor.yaml"
    path.write_text(yaml.safe_dump(motor))
    r = run("synth", path, "--out", tmp_path / "m", "--no-bound")
    assert r.exit_code == 1, r.output
    lines = r.stderr.strip().splitlines()
    assert lines[0].startswith("error: ") and lines[-1].startswith("hint: plant.A has spectral")
    assert "plant.domain: continuous" in lines[-1] and not list(tmp_path.glob("m.*"))
    from mrdesign.spec import load_spec
    assert continuous_hint(load_spec(SPECS / "paper.yaml"), 2.0) == ""
    assert continuous_hint(spec_from_dict(CART), 2.0) == ""
