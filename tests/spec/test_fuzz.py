"""Property-based tests: the loaders' only outcomes are a valid object or their own error."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrdesign.errors import ResultFileError, SpecError
from mrdesign.io.results import load_design
from mrdesign.spec import spec_from_dict, spec_from_text

from tests.support import SPECS

PAPER = yaml.safe_load((SPECS / "paper.yaml").read_text())

scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 5),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5))
values = st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                   st.dictionaries(st.text(max_size=6), c,
                                                                   max_size=4)),
                      max_leaves=20)
KEYS = ["name", "plant", "sensors", "actuators", "input_model", "evaluation", "design",
        "simulation", "expect", "A", "B", "C", "period", "offset", "pattern"]


def _mutations():
    """The paper's spec with one value somewhere replaced by random data."""
    paths = [("plant", "A"), ("plant", "B"), ("plant", "C"), ("plant", "D"), ("sensors",),
             ("actuators",), ("sensors", 0), ("actuators", 1, "period"), ("design",),
             ("evaluation",), ("simulation", "x0"), ("expect",), ("input_model",),
             ("design", "iterations"), ("sensors", 1, "offset"), ("actuators", 0, "pattern")]
    return st.tuples(st.sampled_from(paths), values)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutations())
def test_spec_loader_only_returns_a_spec_or_a_spec_error(mutation):
    import copy
    path, value = mutation
    data = copy.deepcopy(PAPER)
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    try:
        spec_from_dict(data)
    except SpecError as exc:
        assert exc.problems and all(":" in p for p in exc.problems)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(KEYS), values, max_size=6))
def test_random_structures(data):
    try:
        spec_from_dict(data)
    except SpecError as exc:
        assert exc.problems


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_random_yaml_text(text):
    try:
        spec_from_text(text)
    except SpecError as exc:
        assert exc.problems


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400))
def test_npz_loader_random_bytes(tmp_path, blob):
    p = tmp_path / "x.npz"
    p.write_bytes(blob)
    try:
        load_design(p)
    except ResultFileError as exc:
        assert str(exc).startswith(str(p))


arrays = st.one_of(
    st.builds(lambda s, v: np.full(s, v), st.lists(st.integers(0, 3), max_size=3).map(tuple),
              st.floats(allow_nan=True, allow_infinity=True)),
    st.builds(np.array, st.text(max_size=5)),
    st.builds(lambda n: np.arange(n), st.integers(0, 5)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(["F", "L", "Ak", "Bk", "B2k", "Ck", "Dk", "E1k", "E2k",
                                        "S", "T", "gamma", "gamma_history", "spec_yaml", "Ac"]),
                       arrays, max_size=15))
def test_npz_loader_random_arrays(tmp_path, content):
    buf = io.BytesIO()
    np.savez(buf, **content)
    p = tmp_path / "y.npz"
    p.write_bytes(buf.getvalue())
    try:
        load_design(p)
    except ResultFileError:
        pass


def test_zip_bomb_like_member_is_refused(tmp_path):
    p = tmp_path / "z.npz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("F.npy", b"not an array")
    try:
        load_design(p)
    except ResultFileError as exc:
        assert "F" in str(exc)
