"""Shared fixtures: the paper's example (the canonical problem), its designs, and the first step
of Algorithm 1 on four specs (helpers that are not fixtures are in tests/support.py)."""

from __future__ import annotations

import pytest

from mrdesign.design.algorithm import synthesize
from mrdesign.spec import load_spec, spec_from_text

from tests.support import SISO_M2, SPECS, first_step


@pytest.fixture(scope="session")
def paper_spec():
    return load_spec(SPECS / "paper.yaml")


@pytest.fixture(scope="session")
def paper_result(paper_spec):
    """Algorithm 1 on the paper's example with the paper's 60 iterations (about 20 s)."""
    return synthesize(paper_spec)


@pytest.fixture(scope="session")
def hold_result():
    return synthesize(load_spec(SPECS / "paper-hold.yaml"), iterations=5)


@pytest.fixture(scope="session")
def output_result():
    return synthesize(load_spec(SPECS / "paper-output.yaml"), iterations=5)


@pytest.fixture(params=["paper", "patterns", "single-rate", "siso-M2"])
def step(request):
    name = request.param
    spec = spec_from_text(SISO_M2) if name == "siso-M2" else load_spec(SPECS / f"{name}.yaml")
    return first_step(spec)
