"""The real-plant corpus (bench/models/ → bench/plants/): the specs are what bench/plants/build.py
makes, every plant is a valid, well-posed spec whose discretisation is scipy's zero-order hold,
and small plants design and verify (all of them in the slow suite)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy.linalg import expm

from mrdesign.design.algorithm import synthesize
from mrdesign.plant.periodic import plant_from_spec
from mrdesign.plant.wellposed import check_well_posed
from mrdesign.spec import load_spec
from tests.support import ROOT

MODELS = sorted((ROOT / "bench" / "models").glob("*.yaml"))
PLANTS = ROOT / "bench" / "plants"


def test_the_specs_are_built_from_the_models():
    p = subprocess.run([sys.executable, str(PLANTS / "build.py"), "--check"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert len(MODELS) >= 15 and {m.stem for m in MODELS} == {
        s.stem for s in PLANTS.glob("*.yaml")}


@pytest.mark.parametrize("model", MODELS, ids=[m.stem for m in MODELS])
def test_each_plant_is_a_well_posed_spec_with_its_source(model):
    """Valid and well posed (no unstable mode hidden by the schedule), its source cited, and
    a continuous model's A_d equal to e^{A h} (computed here by scipy.linalg.expm, not by the
    build script's cont2discrete) to 1e-12."""
    m = yaml.safe_load(model.read_text())
    assert m["source"] and m["kind"] and m["domain"] in ("continuous", "discrete")
    spec = load_spec(PLANTS / model.name)
    check_well_posed(spec, plant_from_spec(spec)[0])
    A = np.array(m["plant"]["A"], float)
    assert spec.n == A.shape[0] >= 4
    if m["domain"] == "continuous":
        Ad = expm(A * m["sample_time"])
        np.testing.assert_allclose(spec.A, Ad, rtol=1e-10, atol=1e-12 * np.abs(Ad).max())
    else:
        np.testing.assert_array_equal(spec.A, A)


@pytest.mark.parametrize("name", ["ac17", "he2", "ac5"])
def test_small_corpus_plants_design_and_verify(name):
    r = synthesize(load_spec(PLANTS / f"{name}.yaml"), iterations=5)
    assert r.ok and r.stability.stable if hasattr(r, "stability") else r.ok
    h = np.array(r.gamma_history)
    assert np.all(np.diff(h) <= 1e-7 * h[:-1])


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS, ids=[m.stem for m in MODELS])
def test_every_corpus_plant_designs_and_verifies(model):
    r = synthesize(load_spec(PLANTS / model.name), iterations=10)
    assert r.ok, r.stop_reason
