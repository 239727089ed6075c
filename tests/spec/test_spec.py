"""Spec loading and validation: every bad input is refused with its path, all at once."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from mrdesign.errors import SpecError
from mrdesign.spec import load_spec, spec_from_dict, spec_from_text

from tests.support import SPECS

PAPER = yaml.safe_load((SPECS / "paper.yaml").read_text())


def bad(mutate) -> SpecError:
    data = copy.deepcopy(PAPER)
    mutate(data)
    with pytest.raises(SpecError) as exc:
        spec_from_dict(data)
    return exc.value


def test_paper_spec_loads(paper_spec):
    s = paper_spec
    assert (s.n, s.m, s.q, s.M, s.N_d) == (3, 2, 2, 12, 3)
    assert s.name == "paper-example"
    np.testing.assert_array_equal(s.B2, s.B)
    assert s.design.iterations == 60 and s.input_model == "zero"
    assert s.evaluation.preset == "state"
    assert s.expect == {"gamma_max": 31.8283, "gap_max": 1.001, "stable": True}
    assert len(s.sha256) == 64
    with pytest.raises(ValueError):
        s.A[0, 0] = 1.0  # arrays are read-only


def test_defaults_for_optional_blocks():
    text = """
plant: {A: [[1.1]], B: 1, C: [[1]]}
sensors: [{period: 2}]
actuators: [{pattern: [1, 0, 0]}]
"""
    s = spec_from_text(text, name="tiny")
    assert s.name == "tiny" and s.M == 6
    np.testing.assert_array_equal(s.D, [[1.0]])
    np.testing.assert_array_equal(s.B2, [[1.0]])
    assert s.sensors[0].name == "y1" and s.actuators[0].name == "u1"
    assert s.design.iterations == 60 and s.design.max_period == 1000


@pytest.mark.parametrize("mutate, path, words", [
    (lambda d: d["plant"].update(B=[[1, 2], [3, 4]]), "plant.B", "3x2 expected"),
    (lambda d: d["plant"].update(A=[[1, 2], [3, 4], [5, 6]]), "plant.A", "square"),
    (lambda d: d["plant"].update(C=[[1, 0.5], [1, 1]]), "plant.C", "2x3 expected"),
    (lambda d: d["plant"].update(B2=[[1], [2]]), "plant.B2", "3 rows expected"),
    (lambda d: d["plant"].update(D=[[1, 0, 0]]), "plant.D", "2 rows expected"),
    (lambda d: d["plant"]["A"][1].__setitem__(2, "x"), "plant.A[1][2]", "expected a number"),
    (lambda d: d["plant"]["A"][0].__setitem__(0, float("nan")), "plant.A[0][0]", "finite"),
    (lambda d: d["plant"]["B"][2].__setitem__(1, float("inf")), "plant.B[2][1]", "finite"),
    (lambda d: d["plant"]["C"][0].__setitem__(0, True), "plant.C[0][0]", "boolean"),
    (lambda d: d["plant"].update(A=[[1, 2], [3]]), "plant.A", "unequal"),
    (lambda d: d["plant"].pop("C"), "plant.C", "missing"),
    (lambda d: d.pop("plant"), "plant", "missing"),
    (lambda d: d["sensors"].pop(), "sensors", "2 entries expected"),
    (lambda d: d["actuators"].append({"period": 1}), "actuators", "2 entries expected"),
    (lambda d: d["sensors"][0].update(period=0), "sensors[0].period", "positive integer"),
    (lambda d: d["sensors"][0].update(period=-2), "sensors[0].period", "positive integer"),
    (lambda d: d["sensors"][0].update(period=1.5), "sensors[0].period", "positive integer"),
    (lambda d: d["sensors"][0].update(period="2"), "sensors[0].period", "positive integer"),
    (lambda d: d["actuators"][1].update(period=True), "actuators[1].period", "boolean"),
    (lambda d: d["sensors"][0].update(offset=2), "sensors[0].offset", "[0, 2)"),
    (lambda d: d["sensors"][1].update(offset=-1), "sensors[1].offset", "[0, 4)"),
    (lambda d: d["actuators"][0].update(pattern=[1, 0]), "actuators[0]", "not both"),
    (lambda d: d["actuators"].__setitem__(1, {"pattern": []}), "actuators[1].pattern",
     "non-empty"),
    (lambda d: d["actuators"].__setitem__(1, {"pattern": [1, 2]}), "actuators[1].pattern[1]",
     "0 or 1"),
    (lambda d: d["actuators"].__setitem__(1, {"pattern": [0, 0, 0]}), "actuators[1].pattern",
     "never active"),
    (lambda d: d["actuators"].__setitem__(1, {"name": "u2"}), "actuators[1]", "missing period"),
    (lambda d: d.update(sensor=[]), "sensor", "unknown key"),
    (lambda d: d["design"].update(iteration=5), "design.iteration", "unknown key"),
    (lambda d: d["sensors"][0].update(ofset=1), "sensors[0].ofset", "unknown key"),
    (lambda d: d["plant"].update(E=1), "plant.E", "unknown key"),
    (lambda d: d.update(input_model="held"), "input_model", "zero, hold"),
    (lambda d: d.update(evaluation="states"), "evaluation", "state, output"),
    (lambda d: d.update(evaluation={"E1": [[1, 0, 0]]}), "evaluation.E1", "6 columns"),
    (lambda d: d["design"].update(iterations=-1), "design.iterations", "non-negative"),
    (lambda d: d["design"].update(solver="MOSEK"), "design.solver", "CLARABEL"),
    (lambda d: d["design"].update(rtol=2), "design.rtol", "[0, 1)"),
    (lambda d: d["simulation"].update(x0=[1, 2]), "simulation.x0", "3 entries expected"),
    (lambda d: d["expect"].update(gamma_max=-1), "expect.gamma_max", "positive"),
    (lambda d: d["expect"].update(stable="yes"), "expect.stable", "true or false"),
    (lambda d: d["sensors"][1].update(name="y1"), "sensors[1].name", "duplicate"),
    (lambda d: d["plant"].update(states="angle"), "plant.states", "list of 3 state names"),
    (lambda d: d["plant"].update(states=["a", "b"]), "plant.states", "3 entries expected"),
    (lambda d: d["plant"].update(states=["a", "b", "a"]), "plant.states", "a repeated"),
    (lambda d: d["plant"].update(states=["a", 3, "c"]), "plant.states[1]", "non-empty string"),
    (lambda d: d["plant"].update(states=["a", "b", {"unit": "m"}]), "plant.states[2].name",
     "missing"),
    (lambda d: d["plant"].update(states=["a", "b", {"name": "c", "unit": 1}]),
     "plant.states[2].unit", "expected a string"),
    (lambda d: d["plant"].update(states=["a", "b", {"name": "c", "units": "m"}]),
     "plant.states[2].units", "unknown key"),
])
def test_bad_spec_names_the_path(mutate, path, words):
    err = bad(mutate)
    hits = [p for p in err.problems if p.startswith(path + ":")]
    assert hits, err.problems
    assert any(words in h for h in hits), hits


def test_all_problems_reported_at_once():
    def mutate(d):
        d["plant"]["B"] = [[1, 2]]
        d["sensors"][0]["period"] = 0
        d["actuators"][1] = {"pattern": [0, 0]}
        d["desing"] = {}
    err = bad(mutate)
    paths = {p.split(":")[0] for p in err.problems}
    assert {"plant.B", "sensors[0].period", "actuators[1].pattern", "desing"} <= paths


def test_schedule_period_limit():
    def mutate(d):
        d["sensors"][0] = {"name": "cam", "period": 997}
        d["sensors"][1] = {"name": "imu", "period": 991}
    err = bad(mutate)
    msg = " ".join(err.problems)
    assert "M = lcm(" in msg and "cam: 997" in msg and str(997 * 991 * 6) in msg
    assert "design.max_period" in msg
    data = copy.deepcopy(PAPER)
    data["sensors"][0]["period"] = 5
    data["sensors"][1]["period"] = 7
    data["design"]["max_period"] = 1000
    assert spec_from_dict(data).M == 2 * 3 * 5 * 7
    data["design"]["max_period"] = 100
    with pytest.raises(SpecError, match="exceeds the limit 100"):
        spec_from_dict(data)


def test_periodic_evaluation_matrices():
    data = copy.deepcopy(PAPER)
    E1 = [[[1, 0, 0, 0, 0, 0]] for _ in range(12)]
    data["evaluation"] = {"E1": E1, "E2": [[0, 0, 0, 0]]}
    s = spec_from_dict(data)
    assert s.evaluation.E1.shape == (12, 1, 6) and s.evaluation.E2.shape == (1, 4)
    data["evaluation"] = {"E1": E1[:5]}
    with pytest.raises(SpecError, match="M = 12 matrices expected"):
        spec_from_dict(data)


def test_yaml_problems(tmp_path):
    with pytest.raises(SpecError, match="not valid YAML"):
        spec_from_text("plant: [1, 2\n")
    with pytest.raises(SpecError, match="duplicate key 'A'"):
        spec_from_text("plant:\n  A: 1\n  A: 2\n")
    with pytest.raises(SpecError, match="not valid YAML"):
        spec_from_text("plant: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(SpecError, match="expected a mapping"):
        spec_from_text("- 1\n- 2\n")
    with pytest.raises(SpecError, match="file not found"):
        load_spec(tmp_path / "missing.yaml")
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(SpecError, match="not UTF-8"):
        load_spec(tmp_path / "bin.yaml")


def test_large_matrix_refused_quickly():
    big = [[0.0] * 600 for _ in range(600)]
    with pytest.raises(SpecError, match="too large"):
        spec_from_dict({"plant": {"A": big, "B": 1, "C": 1}, "sensors": [{"period": 1}],
                        "actuators": [{"period": 1}]})


def test_a_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path):
    from mrdesign.spec.model import MAX_SPEC_BYTES
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:             # sparse: the size is there, the bytes are not
        f.truncate(MAX_SPEC_BYTES + 1)
    with pytest.raises(SpecError, match="too large: 16.0 MiB, at most 16 MiB") as err:
        load_spec(big)
    assert err.value.source == str(big)
    with pytest.raises(SpecError, match="too large"):
        spec_from_text(" " * (MAX_SPEC_BYTES + 1))
    ok = tmp_path / "ok.yaml"             # at the limit the file is parsed (and refused for content)
    ok.write_text("plant: 1\n" + " " * 16)
    with pytest.raises(SpecError) as err:
        load_spec(ok)
    assert not any("too large" in p for p in err.value.problems)


def test_cyclic_formulation_limit():
    data = copy.deepcopy(PAPER)
    data["design"]["formulation"] = "cyclic"
    s = spec_from_dict(data)          # 2·N_d·M = 72 <= 120
    assert s.design.formulation == "cyclic" and s.design.cyclic_limit == 120
    data["input_model"] = "hold"      # 2·5·12 = 120: still allowed
    assert spec_from_dict(data).N_d == 5
    data["design"]["cyclic_limit"] = 100
    with pytest.raises(SpecError) as exc:
        spec_from_dict(data)
    msg = " ".join(exc.value.problems)
    assert "design.formulation: cyclic" in msg and "= 120 > design.cyclic_limit = 100" in msg
    assert "use formulation: periodic" in msg


def test_huge_period_refused_quickly():
    """A period of 1e12 must not build a pattern of 1e12 entries (found by hypothesis)."""
    import time
    t0 = time.perf_counter()
    err = bad(lambda d: d["sensors"][0].update(period=1e12))
    assert any(p.startswith("sensors[0].period: too large") for p in err.problems)
    assert time.perf_counter() - t0 < 5


def test_state_names_and_units_label_the_states_and_the_held_inputs():
    data = copy.deepcopy(PAPER)
    data["plant"]["states"] = [{"name": "angle", "unit": "rad"}, "rate", {"name": "pos"}]
    data["input_model"] = "hold"
    s = spec_from_dict(data)
    assert s.states == ("angle", "rate", "pos") and s.state_units == ("rad", "", "")
    assert s.state_labels == ["angle [rad]", "rate", "pos"]
    names = [c.name for c in s.actuators]
    assert s.design_states == ["angle", "rate", "pos"] + [f"{u}_held" for u in names]
    assert len(s.design_states) == s.N_d
    plain = spec_from_dict(copy.deepcopy(PAPER))
    assert plain.states == ("x1", "x2", "x3") and plain.state_labels == ["x1", "x2", "x3"]


def test_the_schema_accepts_state_names_and_refuses_a_wrong_entry():
    import json

    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((SPECS.parent / "schema" / "spec.schema.json").read_text())
    data = copy.deepcopy(PAPER)
    data["plant"]["states"] = [{"name": "angle", "unit": "rad"}, "rate", "pos"]
    jsonschema.validate(data, schema)
    data["plant"]["states"][0] = {"name": "angle", "units": "rad"}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(data, schema)
