"""`mrdesign schema`, the committed schema/spec.schema.json, and `mrdesign new`."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.spec.schema import schema_text, spec_schema
from mrdesign.spec import load_spec, spec_from_dict, spec_from_text
from mrdesign.spec.template import template_text

from tests.support import ROOT, SPECS

COMMITTED = ROOT / "schema" / "spec.schema.json"
SPEC_FILES = sorted(SPECS.glob("*.yaml")) + sorted((ROOT / "bench" / "specs").glob("*.yaml"))
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(COMMITTED.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_committed_schema_is_the_generated_one():
    assert COMMITTED.read_text() == schema_text(), \
        "schema/spec.schema.json is stale: run `mrdesign schema -o schema/spec.schema.json`"


def test_cli_prints_the_schema(tmp_path):
    r = run("schema")
    assert r.exit_code == 0 and json.loads(r.stdout) == spec_schema()
    assert run("schema", "-o", tmp_path / "s.json").exit_code == 0
    assert (tmp_path / "s.json").read_text() == schema_text()


@pytest.mark.parametrize("path", SPEC_FILES, ids=[p.name for p in SPEC_FILES])
def test_every_spec_validates_and_points_at_the_schema(path, validator):
    text = path.read_text()
    first = text.splitlines()[0]
    assert first.startswith("# yaml-language-server: $schema=")
    assert (path.parent / first.split("=", 1)[1]).resolve() == COMMITTED.resolve()
    errors = [e.message for e in validator.iter_errors(yaml.safe_load(text))]
    assert not errors
    load_spec(path)


# bad specs the schema alone must refuse (structure, types, choices, ranges); the others in
# tests/data/bad break cross-field rules only the loader checks (shapes, counts, M)
SCHEMA_CATCHES = ["06-A-entry-string", "09-C-entry-boolean", "11-C-missing",
                  "12-plant-missing", "15-period-zero", "16-period-negative",
                  "17-period-fraction", "18-period-string", "20-period-huge",
                  "23-period-and-pattern", "24-pattern-empty", "25-pattern-not-binary",
                  "26-pattern-never-active", "28-unknown-top-key", "29-unknown-design-key",
                  "30-misspelt-offset", "31-input-model-unknown", "32-evaluation-unknown",
                  "34-iterations-negative", "35-solver-unknown", "36-rtol-out-of-range",
                  "38-gamma-max-negative", "39-stable-not-boolean", "46-not-a-mapping"]


@pytest.mark.parametrize("stem", SCHEMA_CATCHES)
def test_schema_refuses_bad_specs(stem, validator):
    data = yaml.safe_load((ROOT / "tests" / "data" / "bad" / f"{stem}.yaml").read_text())
    assert list(validator.iter_errors(data)), f"{stem} passes the schema"


def test_schema_and_loader_agree_on_choices_and_defaults():
    s = spec_schema()
    props = s["properties"]
    assert props["input_model"]["enum"] == ["zero", "hold"]
    assert props["design"]["properties"]["iterations"]["default"] == 60
    assert props["design"]["properties"]["rtol"]["exclusiveMaximum"] == 1
    assert set(props) == {"name", "sample_time", "plant", "sensors", "actuators", "input_model",
                          "evaluation",
                          "design", "simulation", "expect", "models", "rates"}


# --- mrdesign new ---------------------------------------------------------------------------

@pytest.mark.parametrize("dims", [(3, 2, 2), (1, 1, 1), (6, 3, 4)])
def test_template_validates(dims, validator):
    text = template_text(*dims)
    s = spec_from_text(text)
    assert (s.n, s.m, s.q) == dims and s.M <= 12
    assert not list(validator.iter_errors(yaml.safe_load(text)))


def test_new_writes_a_spec_that_designs_as_written(tmp_path):
    path = tmp_path / "plant.yaml"
    r = run("new", path)
    assert r.exit_code == 0 and path.exists()
    r = run("synth", path, "--out", tmp_path / "plant", "--check", "--no-bound", "-q")
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "plant.json").read_text())
    assert doc["verification"]["verified"] and doc["stability"]["stable"]
    # the template's design block: iterations: auto (until γ stops falling), two starts
    assert doc["iterations_requested"] == "auto" and doc["iterations"] <= 500
    assert doc["status"] in ("converged", "completed") and doc["starts"]["requested"] == 2
    assert len(doc["starts"]["runs"]) == 2


@pytest.mark.parametrize("h", [0.01, 0.003])
def test_template_with_a_sample_time_is_continuous_and_validates(h, validator):
    """`new --sample-time H`: a continuous plant, channels in Hz and seconds that are whole
    steps of H (the i-th sensor every 1, 2, 4 steps, the j-th actuator every 1, 3), inputs
    held; the schema accepts it."""
    text = template_text(3, 2, 3, sample_time=h)
    data = yaml.safe_load(text)
    assert data["plant"]["domain"] == "continuous" and data["sample_time"] == h
    assert all("rate_hz" in c for c in data["sensors"])
    assert all("period_s" in c for c in data["actuators"])
    s = spec_from_text(text)
    assert s.domain == "continuous" and s.input_model == "hold" and s.sample_time == h
    assert [c.period for c in s.sensors] == [1, 2, 4] and [c.period for c in s.actuators] == [1, 3]
    assert not list(validator.iter_errors(data))


def test_new_with_a_sample_time_writes_a_continuous_spec_that_designs(tmp_path):
    path = tmp_path / "c.yaml"
    r = run("new", path, "--sample-time", "0.01")
    assert r.exit_code == 0, r.output
    r = run("synth", path, "--out", tmp_path / "c", "-n", "3", "--check", "--no-bound", "-q")
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["verification"]["verified"] and doc["sample_time"] == 0.01
    assert run("new", tmp_path / "d.yaml", "--sample-time", "0").exit_code == 2
    assert not (tmp_path / "d.yaml").exists()


def test_a_continuous_plant_holds_its_inputs_unless_told_and_a_discrete_one_zeroes_them():
    from tests.support import CART

    assert "input_model" not in CART
    assert spec_from_dict(CART).input_model == "hold"
    assert spec_from_dict({**CART, "input_model": "zero"}).input_model == "zero"
    discrete = yaml.safe_load((SPECS / "paper.yaml").read_text())
    del discrete["input_model"]
    assert spec_from_dict(discrete).input_model == "zero"


def test_new_refuses_to_overwrite_and_bad_sizes(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("mine\n")
    r = run("new", path)
    assert r.exit_code == 2 and "already exists" in r.stderr and path.read_text() == "mine\n"
    assert run("new", path, "--force", "--states", "4", "--inputs", "1", "--outputs", "3").exit_code == 0
    assert load_spec(path).n == 4
    assert run("new", tmp_path / "x.yaml", "--states", "0").exit_code == 2
    assert run("new", tmp_path / "x.yaml", "--states", "51").exit_code == 2
    assert run("new", tmp_path / "x.txt").exit_code == 2
    assert not (tmp_path / "x.yaml").exists() and not (tmp_path / "x.txt").exists()


def test_the_schema_refuses_a_model_named_nominal_or_with_an_unknown_matrix(validator):
    data = yaml.safe_load((SPECS / "two-mass.yaml").read_text())
    assert not list(validator.iter_errors(data))
    data["models"][0]["name"] = "nominal"
    assert list(validator.iter_errors(data))
    data["models"][0] = {"name": "soft", "E": [[1]]}
    assert list(validator.iter_errors(data))
