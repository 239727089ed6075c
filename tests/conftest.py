"""Shared fixtures: the paper's example (the canonical problem) and small helpers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mrdesign.design.algorithm import synthesize
from mrdesign.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
DATA = ROOT / "tests" / "data"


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


def random_periodic(rng, M, N, nd, p, rho=0.8):
    """A random stable periodic system (A_k, B_k, C_k, D_k) with ρ(Φ) <= rho**M."""
    Ak = rng.normal(size=(M, N, N))
    for k in range(M):
        Ak[k] *= rho / max(np.abs(np.linalg.eigvals(Ak[k])).max(), np.linalg.norm(Ak[k], 2))
    return (Ak, rng.normal(size=(M, N, nd)), rng.normal(size=(M, p, N)),
            rng.normal(size=(M, p, nd)) * 0.3)
