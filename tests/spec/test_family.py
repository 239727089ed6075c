"""``models:``: a family of plants in a spec, read and refused field by field."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from mrdesign.errors import SpecError
from mrdesign.spec import spec_from_dict
from mrdesign.spec.continuous import zero_order_hold

from tests.support import SPECS

PAPER = yaml.safe_load((SPECS / "paper.yaml").read_text())
TWO_MASS = yaml.safe_load((SPECS / "two-mass.yaml").read_text())


def with_models(models, base=PAPER):
    data = copy.deepcopy(base)
    data["models"] = models
    return data


def test_a_model_takes_the_plants_matrices_it_does_not_give():
    A = (np.array(PAPER["plant"]["A"]) * 0.9).tolist()
    s = spec_from_dict(with_models([{"name": "slow", "A": A}]))
    assert s.model_names == ["nominal", "slow"]
    slow = s.model("slow")
    np.testing.assert_array_equal(slow.A, A)
    for key in ("B", "B2", "C", "D"):
        np.testing.assert_array_equal(getattr(slow, key), getattr(s, key))
    assert slow.models == () and s.model("nominal").models == ()
    with pytest.raises(KeyError):
        s.model("fast")


def test_b2_follows_the_models_b_when_the_plant_gives_none():
    data = with_models([{"name": "weak", "B": [[0], [0], [0.5], [0]]}], TWO_MASS)
    del data["plant"]["B2"]
    weak = spec_from_dict(data).model("weak")
    np.testing.assert_array_equal(weak.B2, weak.B)


def test_a_continuous_family_is_discretised_like_its_plant():
    s = spec_from_dict(TWO_MASS)
    stiff = s.model("stiff")
    Ac = np.array(TWO_MASS["models"][1]["A"])
    A, B, B2 = zero_order_hold(Ac, np.array(TWO_MASS["plant"]["B"], float),
                               np.array(TWO_MASS["plant"]["B2"], float), s.sample_time)
    np.testing.assert_allclose(stiff.A, A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(stiff.B2, B2, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(stiff.continuous[0], Ac)


@pytest.mark.parametrize("models, path, words", [
    ("soft", "models", "non-empty list"),
    ([], "models", "non-empty list"),
    ([3], "models[0]", "mapping"),
    ([{"A": [[1]]}], "models[0].name", "non-empty string"),
    ([{"name": "nominal"}], "models[0].name", "nominal is the plant itself"),
    ([{"name": "a"}, {"name": "a"}], "models[1].name", "duplicate"),
    ([{"name": "a", "A": [[1, 0], [0, 1]]}], "models[0].A", "3x3 expected"),
    ([{"name": "a", "C": [[1, 0, 0]]}], "models[0].C", "2x3 expected"),
    ([{"name": "a", "B": [[1, "x"], [0, 0], [0, 0]]}], "models[0].B[0][1]", "number"),
    ([{"name": "a", "E": 1}], "models[0].E", "unknown key"),
])
def test_a_bad_model_is_refused_naming_the_entry_and_field(models, path, words):
    with pytest.raises(SpecError) as exc:
        spec_from_dict(with_models(models))
    hits = [p for p in exc.value.problems if p.startswith(path + ":")]
    assert hits and any(words in h for h in hits), exc.value.problems


def test_a_family_is_designed_in_the_periodic_formulation_only():
    data = copy.deepcopy(TWO_MASS)
    data["design"]["formulation"] = "cyclic"
    with pytest.raises(SpecError) as exc:
        spec_from_dict(data)
    assert any(p.startswith("design.formulation:") and "periodic" in p
               for p in exc.value.problems)
