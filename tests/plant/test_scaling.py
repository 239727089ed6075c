"""State units do not change results (issue 8.3): internal balancing (mrdesign.plant.scaling)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from mrdesign.checks.verify import analyze_design
from mrdesign.design.bound import bound
from mrdesign.design.algorithm import synthesize
from mrdesign.plant.periodic import closed_loop, plant_from_spec
from mrdesign.plant.scaling import (balance, loop_scaling, plant_scaling, scale_loop,
    scale_plant, unscale_gains)
from mrdesign.spec import spec_from_dict

from tests.support import SPECS

T = np.array([1e-3, 1.0, 1e3])   # x' = T x: states in milli-, base and kilo-units


def rescaled(name: str, t=T) -> dict:
    """The spec `name` in the state units x' = diag(t) x, with z the same physical signal."""
    data = yaml.safe_load((SPECS / f"{name}.yaml").read_text())
    p = data["plant"]
    A, B, C = (np.array(p[k], dtype=float) for k in ("A", "B", "C"))
    B2 = np.array(p.get("B2", p["B"]), dtype=float)
    d = copy.deepcopy(data)
    d["plant"].update(A=(t[:, None] * A / t[None, :]).tolist(), B=(t[:, None] * B).tolist(),
                      B2=(t[:, None] * B2).tolist(), C=(C / t[None, :]).tolist())
    assert data.get("evaluation", "state") == "state" and data.get("input_model") == "zero"
    n = len(t)
    d["evaluation"] = {"E1": np.hstack([np.diag(1 / t), np.zeros((n, n))]).tolist()}
    d.pop("expect", None)
    d.pop("simulation", None)
    return d


def test_balance_equalises_row_and_column_sums():
    rng = np.random.default_rng(1)
    G = np.abs(rng.normal(size=(6, 6)))
    d = balance(G)
    B = G / d[:, None] * d[None, :]
    np.fill_diagonal(B, 0)
    np.testing.assert_allclose(B.sum(axis=0), B.sum(axis=1), rtol=1e-12)
    assert d[-1] == 1.0


def test_balance_is_unit_free():
    """balance(T G T⁻¹) = T balance(G): the balanced coordinates do not depend on units."""
    rng = np.random.default_rng(2)
    G = np.abs(rng.normal(size=(5, 5)))
    t = np.array([1e-3, 1.0, 1e3, 7.0, 1.0])
    np.testing.assert_allclose(balance(t[:, None] * G / t[None, :]), t * balance(G),
                               rtol=1e-12)


def test_balance_of_a_reducible_pattern_stays_moderate():
    G = np.ones((4, 4))
    G[0, 1:] = 0                 # x0 is driven by nothing: no balanced form exists
    d = balance(G)
    assert np.all(np.isfinite(d)) and d.min() > 1e-4 and d.max() < 1e4


def test_rescaled_plant_is_solved_in_the_same_coordinates():
    orig = plant_from_spec(spec_from_dict(yaml.safe_load((SPECS / "paper.yaml").read_text())))
    resc = plant_from_spec(spec_from_dict(rescaled("paper")))
    (p0, _, E0, _), (p1, _, E1, _) = orig, resc
    b0, Eb0 = scale_plant(p0, E0, plant_scaling(p0, E0))
    b1, Eb1 = scale_plant(p1, E1, plant_scaling(p1, E1))
    for X0, X1 in ((b0.Ak, b1.Ak), (b0.Bk, b1.Bk), (b0.B2k, b1.B2k), (b0.Ck, b1.Ck),
                   (Eb0, Eb1)):
        # rounding-level differences only (1.5e-12 relative with OpenBLAS's Haswell kernels)
        np.testing.assert_allclose(X1, X0, rtol=1e-10, atol=1e-13)


def test_gains_map_back_to_a_similar_loop(paper_spec):
    plant, _, E1k, _ = plant_from_spec(paper_spec)
    rng = np.random.default_rng(3)
    d = np.array([0.25, 3.0, 1e3])
    pb, _ = scale_plant(plant, E1k, d)
    Fb = rng.normal(size=(plant.M, plant.m, plant.N_d))
    Lb = rng.normal(size=(plant.M, plant.N_d, plant.q))
    F, L = unscale_gains(Fb, Lb, d)
    A0, B0 = closed_loop(plant, F, L)
    Ab, Bb = closed_loop(pb, Fb, Lb)
    dl = np.concatenate([d, d])
    np.testing.assert_allclose(A0, dl[:, None] * Ab / dl[None, :], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(B0, dl[:, None] * Bb, rtol=1e-13, atol=1e-13)


def test_loop_scaling_is_an_exact_power_of_two_similarity(paper_result):
    r = paper_result
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    assert np.all(loop_scaling(Acl, Bcl, r.E1k) == 1)      # well scaled: left alone
    dl = np.concatenate([1 / T, 1 / T])
    As, Bs, Cs = scale_loop(Acl, Bcl, r.E1k, dl)             # the loop in x' = T x units
    d = loop_scaling(As, Bs, Cs)
    assert np.all(np.log2(d) == np.round(np.log2(d))) and d.max() / d.min() > 1e5


def test_design_in_other_units_single_rate():
    """Algorithm 1 in full on the single-rate spec, given in units 1e-3 .. 1e3: same γ."""
    base = synthesize(spec_from_dict(yaml.safe_load((SPECS / "single-rate.yaml").read_text())))
    resc = synthesize(spec_from_dict(rescaled("single-rate")))
    assert base.ok and resc.ok
    assert resc.gamma == pytest.approx(base.gamma, rel=1e-4)
    assert resc.gamma_history[0] == pytest.approx(base.gamma_history[0], rel=1e-6)


def test_paper_in_other_units_short(paper_spec):
    """Before balancing, this spec's analysis LMI ended in numerical_error and no certificate
    verified. Now: nearly the same initial γ, verified gains, and the original gains analysed
    in the other units by `analyze` (loop balancing) give the same norm and certificate.

    The initial observer LMI (Theorem 5.2) ends optimal_inaccurate on the paper, and where
    Clarabel stops on its face of optima moves with rounding: the balanced plants differ by
    1e-12 relative, the initial L by up to 1e-4 (OpenBLAS's Haswell kernels) or 2e-2
    (Sandybridge kernels), γ_0 by 4e-7 or 1.6e-4, γ after two iterations by 3e-6 or
    1.7e-3. Hence the tolerances 1e-3 and 1e-2 of the first two checks."""
    spec = spec_from_dict(rescaled("paper"))
    base = synthesize(paper_spec, iterations=2)
    resc = synthesize(spec, iterations=2)
    assert resc.ok and resc.verification.certificate.valid
    assert resc.gamma_history[0] == pytest.approx(base.gamma_history[0], rel=1e-3)
    assert resc.gamma == pytest.approx(base.gamma, rel=1e-2)
    # the original gains expressed in the other units: F' = F T⁻¹, L' = T L
    F1, L1 = base.F / T[None, None, :], T[None, :, None] * base.L
    rep = analyze_design(resc.plant, F1, L1, resc.E1k, resc.E2k)
    assert rep.ok, rep.problems
    assert rep.lifted_hinf_norm == pytest.approx(base.verification.lifted_hinf_norm, rel=1e-9)
    assert rep.certificate.gamma == pytest.approx(base.gamma, rel=1e-5)


def test_bound_in_other_units(paper_spec):
    p0, _, E10, E20 = plant_from_spec(paper_spec)
    p1, _, E11, E21 = plant_from_spec(spec_from_dict(rescaled("paper")))
    b0, b1 = bound(p0, E10, E20), bound(p1, E11, E21)
    assert b1.gamma == pytest.approx(b0.gamma, rel=1e-6)
    assert b1.lifted_hinf_norm == pytest.approx(b0.lifted_hinf_norm, rel=1e-4)


@pytest.mark.slow
def test_paper_in_other_units_full(paper_result):
    """The paper's 60 iterations in units 1e-3 .. 1e3: the same γ to 1e-4 (measured 1.7e-5;
    Problem 1's optimum is not unique, so the two runs' iterates drift apart by ~1e-5)."""
    resc = synthesize(spec_from_dict(rescaled("paper")))
    assert resc.ok
    assert resc.gamma == pytest.approx(paper_result.gamma, rel=1e-4)


def test_strongly_connected_matches_scipy():
    """The small transitive-closure test against scipy.sparse.csgraph on random digraphs
    (sparse ones are often not strongly connected, dense ones are), and the edge cases."""
    from scipy.sparse.csgraph import connected_components

    from mrdesign.plant.scaling import strongly_connected

    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(300):
        n = int(rng.integers(1, 25))
        adj = rng.random((n, n)) < rng.uniform(0.02, 0.4)
        want = connected_components(adj, directed=True, connection="strong")[0] == 1
        assert strongly_connected(adj) == want
        seen.add(want)
    assert seen == {True, False}
    ring = np.roll(np.eye(17, dtype=bool), 1, axis=1)            # one long cycle
    assert strongly_connected(ring) and not strongly_connected(np.triu(ring))
