"""The Python API (mrdesign.api): the README example verbatim, and each function."""

from __future__ import annotations

import re

import numpy as np
import pytest

import mrdesign
from mrdesign import analyze, load_spec, simulate, synthesize

from tests.support import ROOT, SPECS


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- api-example -->\n```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its <!-- api-example --> block"
    return m.group(1)


def test_readme_example_runs_verbatim(tmp_path, monkeypatch, capsys):
    (tmp_path / "specs").symlink_to(SPECS)
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(readme_example(), "README.md:api-example", "exec"), ns)  # noqa: S102
    assert (tmp_path / "out" / "paper-10.npz").exists()
    assert ns["result"].ok and ns["report"].ok and ns["result"].iterations == 10
    assert "γ = " in capsys.readouterr().out


def test_the_api_is_documented():
    for fn in (load_spec, synthesize, analyze, simulate):
        doc = fn.__doc__ or ""
        assert "Returns" in doc or fn is load_spec, fn
    for fn in (synthesize, analyze, simulate):
        assert "Parameters\n    ----------" in fn.__doc__
    assert set(mrdesign.__all__) >= {"load_spec", "synthesize", "analyze", "simulate"}


def test_paths_and_objects_give_the_same_answers(tmp_path):
    r1 = synthesize(SPECS / "single-rate.yaml", iterations=2, save=tmp_path / "s")
    r2 = synthesize(load_spec(SPECS / "single-rate.yaml"), iterations=2)
    assert r1.gamma == pytest.approx(r2.gamma, rel=1e-12)
    a1, a2 = analyze(r1), analyze(tmp_path / "s.npz")
    assert a1.ok and a2.ok
    assert a1.lifted_hinf_norm == pytest.approx(a2.lifted_hinf_norm, rel=1e-12)
    t1, t2 = simulate(r1, steps=50, seed=3), simulate(tmp_path / "s.npz", steps=50, seed=3)
    np.testing.assert_allclose(t1.z, t2.z, rtol=1e-12, atol=1e-14)
    assert t1.z.shape[0] == 50


def test_analyze_on_another_spec_and_errors(tmp_path):
    r = synthesize(SPECS / "single-rate.yaml", iterations=1)
    assert analyze(r, spec=SPECS / "single-rate.yaml").ok
    with pytest.raises(mrdesign.SpecError):
        analyze(r, spec=SPECS / "paper.yaml")          # M = 12, not 1
    with pytest.raises(mrdesign.ResultFileError):
        analyze(tmp_path / "missing.npz")
    with pytest.raises(mrdesign.SpecError):
        synthesize(tmp_path / "missing.yaml")


def test_import_is_light():
    import subprocess
    import sys
    code = "import sys, mrdesign; print('cvxpy' in sys.modules or 'clarabel' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_api_names_are_functions_after_every_submodule_is_imported():
    """A submodule named like an API function would shadow it once imported (it did:
    mrdesign/simulate.py, now simulation.py)."""
    import importlib
    import pkgutil

    from mrdesign import api as public
    for info in pkgutil.iter_modules(mrdesign.__path__):
        if info.name not in ("cli",):
            importlib.import_module(f"mrdesign.{info.name}")
    for name in ("synthesize", "analyze", "simulate", "load_spec"):
        assert callable(getattr(mrdesign, name)), name
    assert mrdesign.simulate is public.simulate and mrdesign.analyze is public.analyze
