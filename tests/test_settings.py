"""The one settings object: every field documented, frozen, picklable; every numerical
heuristic defined there and nowhere else (an AST scan of the package)."""

import ast
import pickle
from dataclasses import FrozenInstanceError, fields
from pathlib import Path

import pytest

import mrdesign
from mrdesign.settings import DEFAULTS, Options, Settings

PACKAGE = Path(mrdesign.__file__).parent

#: module-level UPPERCASE names that are not tuning: format keys, names, choices, the spec
#: format's limits and the template's sizes
NOT_TUNING = {"EXECUTORS", "FORMATS", "SUFFIX", "NPZ_KEYS", "CONTROLLER_KEYS", "TRACE_KEYS",
              "BACKENDS", "CLARABEL_BACKENDS", "BLAS_MODULES", "CAPSULE_MODULES", "FLAPACK",
              "ENV", "INPUT_MODELS", "EVALUATION_PRESETS", "FORMULATIONS", "SOLVERS",
              "DEFAULT_CYCLIC_LIMIT", "DEFAULT_MAX_PERIOD", "MAX_DIMENSION",
              "MAX_CHANNEL_PERIOD", "MAX_TEMPLATE_DIMENSION", "DEFAULTS", "ABI", "MAX_BLOCK",
              "HSD_OPTIONS", "STATUS_RANK", "SENSOR_PERIODS", "ACTUATOR_PERIODS",
              "DESIGN_OPTIONS", "SIMULATION_OPTIONS", "EXPECT_OPTIONS", "DOMAINS", "PLANT_MATRICES",
              "CONTINUOUS_KEYS", "OPTIONAL_KEYS", "MAX_SPEC_BYTES", "STATE_KEYS",
              "WHOLE_STEPS_RTOL"}          # the spec format: a rate is whole steps to 1e-9


def test_every_field_has_a_doc_line_and_a_default():
    """Every field of every group, by its dotted name; the groups are Settings' own fields."""
    table = Settings.table()
    groups = [g for g, _ in Settings.groups()]
    assert groups == [f.name for f in fields(Settings)] and len(groups) >= 10
    assert len(table) == sum(len(fields(getattr(DEFAULTS, g))) for g in groups) > 50
    for name, default, doc in table:
        group, _, key = name.partition(".")
        assert group in groups and getattr(getattr(DEFAULTS, group), key) == default, name
        assert doc and "\n" not in doc and default is not None, name
        assert Settings.doc(name) == doc


def test_replace_by_group_and_its_errors():
    """replace() changes the named fields of the named groups and nothing else; an unknown
    group or field is refused."""
    s = DEFAULTS.replace(hsd={"reltol": 1e-5}, verify={"budget_s": 3.0})
    assert (s.hsd.reltol, s.verify.budget_s) == (1e-5, 3.0)
    assert s.hsd.ptol == DEFAULTS.hsd.ptol and s.barrier == DEFAULTS.barrier
    assert DEFAULTS.hsd.reltol == 1e-6
    with pytest.raises(TypeError, match="no group 'hdd'"):
        DEFAULTS.replace(hdd={"reltol": 1.0})
    with pytest.raises(TypeError):
        DEFAULTS.replace(hsd={"reltoll": 1.0})


def test_settings_are_frozen_and_picklable():
    with pytest.raises(FrozenInstanceError):
        DEFAULTS.lmi.margin_rel = 1.0
    with pytest.raises(TypeError):
        DEFAULTS.clarabel.analysis_options["tol_gap_rel"] = 1.0
    s = DEFAULTS.replace(barrier={"max_steps": 7})
    back = pickle.loads(pickle.dumps(s))          # worker processes get them
    assert back == s and back.barrier.max_steps == 7
    assert isinstance(back.clarabel.remedies[1], Options)
    assert DEFAULTS.barrier.max_steps == 100      # replace() made a copy


def test_no_tuning_constant_outside_the_settings_module():
    """A module-level numeric constant, or a dict/tuple of them, outside settings.py is a
    tolerance or heuristic that tests could only change by patching."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        if path.name == "settings.py":
            continue
        for node in ast.parse(path.read_text()).body:
            targets = (node.targets if isinstance(node, ast.Assign)
                       else [node.target] if isinstance(node, ast.AnnAssign) else [])
            for t in targets:
                name = getattr(t, "id", "")
                if name.lstrip("_").isupper() and name.lstrip("_") not in NOT_TUNING:
                    value = node.value
                    numbers = [n for n in ast.walk(value) if isinstance(n, ast.Constant)
                               and isinstance(n.value, (int, float))
                               and not isinstance(n.value, bool)]
                    if numbers:
                        found.append(f"{path.relative_to(PACKAGE)}: {name}")
    assert found == []


def test_the_settings_reach_the_design(paper_spec):
    """A Settings passed to synthesize is the one the run uses: with the acceptance
    tolerance at -1 every proposal is refused, so Algorithm 1 stops at iteration 0."""
    from mrdesign.design.algorithm import synthesize

    r = synthesize(paper_spec, iterations=2,
                   settings=DEFAULTS.replace(algorithm={"accept_rtol": -1.0,
                                                        "settled_rtol": -1.0}))
    assert r.status == "stopped_early" and r.iterations == 0
    assert any(x.get("outcome") == "refused" for x in r.retries)
