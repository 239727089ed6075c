"""Helpers shared by the tests (not a test module): paths, random systems and specs, the first
step of Algorithm 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import closed_loop, plant_from_spec
from mrdesign.plant.scaling import plant_scaling, scale_plant
from mrdesign.methods.analysis import analysis_lmi
from mrdesign.methods.initial import initial_feedback, initial_observer
from mrdesign.spec import spec_from_dict
from mrdesign.lmi.loop import Loop
from mrdesign.lmi.analysis import AnalysisLMI

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
DATA = ROOT / "tests" / "data"
#: the folder of specs the batch tests run
BATCH = DATA / "batch"

#: a continuous-time cart (rates in Hz and periods in seconds, 10 ms steps)
CART = {"name": "cart", "sample_time": 0.01,
        "plant": {"domain": "continuous", "A": [[0, 1], [2, -1]], "B": [[0], [1]],
                  "B2": [[0.5], [0.2]], "C": [[1, 0], [0, 1]]},
        "sensors": [{"name": "cam", "rate_hz": 25}, {"name": "imu", "rate_hz": 100}],
        "actuators": [{"name": "motor", "period_s": 0.02}],
        "design": {"iterations": 4}}

#: a scalar plant sensed every second step
SISO_M2 = """
plant: {A: [[1.2]], B: 1, C: 1}
sensors: [{name: slow, period: 2}]
actuators: [{period: 1}]
"""


def random_periodic(rng, M, N, nd, p, rho=0.8):
    """A random stable periodic system (A_k, B_k, C_k, D_k) with ρ(Φ) <= rho**M."""
    Ak = rng.normal(size=(M, N, N))
    for k in range(M):
        Ak[k] *= rho / max(np.abs(np.linalg.eigvals(Ak[k])).max(), np.linalg.norm(Ak[k], 2))
    return (Ak, rng.normal(size=(M, N, nd)), rng.normal(size=(M, p, N)),
            rng.normal(size=(M, p, nd)) * 0.3)


def random_spec(rng, max_size: int, formulation="periodic"):
    """A random unstable plant (ρ(A) ≈ 1.05), random periods 1..4 and offsets, both input
    models, redrawn until the cyclic LMI (size 2 N_d M) is at most max_size."""
    while True:
        n = int(rng.integers(1, 5))
        m, q = int(rng.integers(1, 3)), int(rng.integers(1, 3))
        model = str(rng.choice(["zero", "hold"]))
        chans = []
        for _ in range(m + q):
            P = int(rng.integers(1, 5))
            chans.append({"period": P, "offset": int(rng.integers(0, P))})
        M = int(np.lcm.reduce([c["period"] for c in chans]))
        N_d = n + (m if model == "hold" else 0)
        if 2 * N_d * M <= max_size:
            break
    A = rng.normal(size=(n, n))
    A *= 1.05 / np.abs(np.linalg.eigvals(A)).max()
    data = {"plant": {"A": A.tolist(), "B": rng.normal(size=(n, m)).tolist(),
                      "C": rng.normal(size=(q, n)).tolist()},
            "actuators": chans[:m], "sensors": chans[m:], "input_model": model,
            "design": {"formulation": formulation}}
    return spec_from_dict(data)


def first_step(spec):
    """Balanced plant, initial gains and the analysis P of Algorithm 1's first step."""
    plant, _, E1k, E2k = plant_from_spec(spec)
    plant, E1k = scale_plant(plant, E1k, plant_scaling(plant, E1k))
    L, _, _ = initial_observer(plant)
    F, _, _ = initial_feedback(plant, E1k, E2k)
    Acl, Bcl = closed_loop(plant, F, L)
    gn = lifted_norm(Acl, Bcl, E1k, E2k)
    _, P, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), gn)
    return plant, E1k, E2k, F, L, P, gn


def assert_feasible_at(plant, F, L, P, E1k, E2k, gamma):
    """Every active block of the analysis LMI at (F, L, P, γ) is negative definite by at least
    the margin of γ (numpy eigenvalues): the gains really are feasible at that γ."""
    from mrdesign.lmi.blocks import margin_for

    mu = margin_for(gamma)
    Acl, Bcl = closed_loop(plant, F, L)
    for k in range(plant.M):
        if plant.T[k].any() or plant.S[k].any():
            X = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, gamma)
            assert np.linalg.eigvalsh(X).max() < -mu * (1 - 1e-6)
