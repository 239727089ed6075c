"""The barrier method for Problem 1 (mrdesign.solvers.barrier) against Clarabel on the same data."""

import dataclasses

import numpy as np
import pytest

from mrdesign.design.algorithm import synthesize
from mrdesign.lmi.blocks import margin_for
from mrdesign.lmi.problem1 import Problem1, Problem1Structure
from mrdesign.plant.periodic import closed_loop
from mrdesign.settings import DEFAULTS
from mrdesign.solvers import barrier
from mrdesign.methods.problem1 import problem1_barrier, _problem1_solve_block, problem1

from tests.support import SPECS, assert_feasible_at
from tests.support import first_step
from mrdesign.lmi.analysis import AnalysisLMI
from mrdesign.lmi.problem1 import Problem1

#: Clarabel settings of the reference solves: tight tolerances, so that its points are feasible
TIGHT = {"static_regularization_constant": 1e-7, "tol_feas": 1e-10, "tol_gap_rel": 1e-10,
         "tol_gap_abs": 1e-10, "max_iter": 500}


def _least_g2(P, k, Acl, Bcl, E1k, E2k, mu, hi):
    """The least γ² at which block k of (A) keeps the margin μ (max eigenvalue ≤ -μ) for these
    gains: bisection on numpy eigenvalues (the block is monotone in γ²), from ``hi`` up."""
    def ok(g2):
        return np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, np.sqrt(g2))).max() <= -mu
    lo = 0.0
    while not ok(hi):
        lo, hi = hi, 2.0 * hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def test_barrier_reaches_clarabels_optimum_block_by_block(step):
    """Each block's optimal γ_k² equals Clarabel's to 1e-6 (measured ≤ 2.2e-7 on patterns,
    ≤ 2e-8 on the other steps: the barrier stops at gap 1e-8, strictly inside), the gains satisfy the block's LMI with its margin
    (numpy eigenvalues of (A)), and structural zeros are exactly zero.

    The reference is Clarabel at tight tolerances (1e-10). Its points may violate the LMI
    by a rounding-level amount (at its default feasibility tolerance by up to 1e-5 on the
    paper, 1e-4 on patterns; which blocks, moves with the BLAS kernel of the machine), so
    the barrier's γ_k² is bracketed: not below Clarabel's γ_k² and not above the least γ_k²
    at which Clarabel's own gains keep the margin (numpy eigenvalues), each to 1e-6. Blocks
    where Clarabel fails are checked for feasibility only."""
    from mrdesign.errors import SolverError

    plant, E1k, E2k, F, L, P, gn = step
    mu = margin_for(gn)
    ks = [k for k in range(plant.M) if plant.T[k].any() or plant.S[k].any()]
    out = problem1_barrier(Problem1(plant, E1k, E2k, P, gn, F, L), ks)
    compared = 0
    for k in ks:
        Fk, Lk, g2, done = out[k]
        assert done
        try:
            F_ref, L_ref, g2_ref, _ = _problem1_solve_block(Problem1(plant, E1k, E2k, P, 0.0), k, mu, "clarabel", TIGHT, "Problem 1")
        except SolverError:
            g2_ref = None
        if g2_ref is not None:
            Fs, Ls = F.copy(), L.copy()
            Fs[k], Ls[k] = F_ref, L_ref
            Acl, Bcl = closed_loop(plant, Fs, Ls)
            g2_hi = _least_g2(P, k, Acl, Bcl, E1k, E2k, mu, g2_ref)
            compared += 1
            assert g2_ref * (1 - 1e-6) <= g2 <= g2_hi * (1 + 1e-6), (k, g2, g2_ref, g2_hi)
        Fs, Ls = F.copy(), L.copy()
        Fs[k], Ls[k] = Fk, Lk
        Acl, Bcl = closed_loop(plant, Fs, Ls)
        X = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, np.sqrt(g2))
        assert np.linalg.eigvalsh(X).max() < -mu * (1 - 1e-6)
        T, S = plant.T[k].astype(bool), plant.S[k].astype(bool)
        assert np.all(Fk[~T] == 0.0) and np.all(Lk[:, ~S] == 0.0)
    assert compared >= len(ks) / 2, compared


def test_structured_block_equals_the_lmi(step):
    """The structured data (X0, a_i, b_i) rebuild block k's slack -(A) - μI exactly."""
    plant, E1k, E2k, F, L, P, gn = step
    mu = margin_for(gn)
    n2 = 2 * plant.N_d
    for k in range(plant.M):
        if not (plant.T[k].any() or plant.S[k].any()):
            continue
        X0, PU, Zv = Problem1(plant, E1k, E2k, P, gn).parts(k, mu)
        ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
        theta = np.concatenate([F[k][ta].ravel(), L[k][:, sa].ravel()])
        o = Zv.shape[1]
        a = np.zeros((len(theta), X0.shape[0]))
        b = np.zeros_like(a)
        a[:, o:], b[:, :o] = PU, Zv
        g2 = 1.3 * gn ** 2
        S = X0 + g2 * np.diag(np.r_[np.zeros(n2), np.ones(plant.n_d), np.zeros(n2)])
        S -= np.einsum("i,ip,iq->pq", theta, a, b) + np.einsum("i,ip,iq->pq", theta, b, a)
        Acl, Bcl = closed_loop(plant, F, L)
        X = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, np.sqrt(g2))
        np.testing.assert_allclose(S, -X - mu * np.eye(len(S)), atol=1e-10 * np.abs(S).max())


def test_batched_structure_equals_the_blocks(step):
    """Problem1Structure and the stacked X0 hold, block by block, what Problem1.parts
    builds for one k (itself checked against the LMI above); θ gathered from F, L and scattered
    back is the same gains, structural zeros included; a problem1 run with a cache gives the
    same gains as one without, and keeps the structure for the next call."""
    plant, E1k, E2k, F, L, P, gn = step
    mu = margin_for(gn)
    ks = [k for k in range(plant.M) if plant.T[k].any() or plant.S[k].any()]
    st = Problem1Structure(plant, ks)
    prob = Problem1(plant, E1k, E2k, P, gn)
    X0s = prob.x0(ks, mu)
    PUs = st.U @ np.swapaxes(P[(st.ks + 1) % plant.M], 1, 2)
    theta = st.gather(F, L)
    o = 2 * plant.N_d + plant.n_d
    for r, k in enumerate(ks):
        X0, PU, Zv = prob.parts(k, mu)
        nv = PU.shape[0]
        np.testing.assert_array_equal(X0s[r], X0)
        np.testing.assert_allclose(PUs[r, :nv], PU, rtol=0, atol=1e-13 * np.abs(PU).max())
        np.testing.assert_array_equal(st.b[r, :nv, :o], Zv)
        assert st.active[r].sum() == nv and not PUs[r, nv:].any() and not st.b[r, nv:].any()
        ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
        np.testing.assert_array_equal(theta[r, :nv],
                                      np.concatenate([F[k][ta].ravel(), L[k][:, sa].ravel()]))
        assert not theta[r, nv:].any()
    F2, L2 = st.scatter(theta, F.shape, L.shape)
    T, S = plant.T.astype(bool), plant.S.astype(bool)
    np.testing.assert_array_equal(F2[ks], np.where(T[ks][:, :, None], F[ks], 0.0))
    np.testing.assert_array_equal(L2[ks], np.where(S[ks][:, None, :], L[ks], 0.0))
    cache = {}
    plain = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True)
    cached = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True, cache=cache)
    assert list(cache) == [("problem1", tuple(ks))]
    again = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True, cache=cache)
    for got in (cached, again):
        np.testing.assert_array_equal(got[0], plain[0])
        np.testing.assert_array_equal(got[1], plain[1])
        assert got[2] == plain[2]


def test_infeasible_start_raises_and_problem1_reports_it(step):
    """Old gains that violate the LMI: the barrier method's SolverError (infeasible_start),
    which problem1 reports as Problem 1's (the design's next attempt is Clarabel)."""
    from mrdesign.errors import SolverError

    plant, E1k, E2k, F, L, P, gn = step
    with pytest.raises(SolverError, match="barrier method") as err:
        problem1(Problem1(plant, E1k, E2k, P, gn, F * 0 + 1e3, L * 0 - 1e3), use_barrier=True)
    assert err.value.status == "infeasible_start" and err.value.what == "Problem 1"


def test_fast_design_records_the_method_and_verifies(paper_spec):
    r = synthesize(paper_spec, iterations=3)
    assert r.methods["problem1"] == {"barrier": 3}
    # N = 6: the compiled structured analysis (structured.c_min_states), Clarabel without the kernel
    from mrdesign.solvers import ckernel
    assert r.methods["analysis"] == ({"structured": 4} if ckernel.available()
                                     else {"clarabel": 4})
    assert r.ok and np.all(np.diff(r.gamma_history) < 0)
    slow = synthesize(dataclasses.replace(paper_spec, design=dataclasses.replace(
        paper_spec.design, fast=False)), iterations=1)
    assert slow.methods["problem1"] == {"clarabel": 1}


def test_barrier_failures_are_solver_errors_with_a_status():
    """One error type for every solver: the barrier method's failures are SolverErrors whose
    status says which (a start outside the set, or numerical trouble)."""
    from mrdesign.errors import SolverError

    S = -np.ones((1, 3, 3))
    with pytest.raises(SolverError) as err:
        barrier.problem1_blocks(S, np.zeros((1, 1, 3)), np.zeros((1, 1, 3)), slice(2, 3),
                                np.zeros((1, 1)), np.ones((1, 1), dtype=bool), 1.0)
    assert err.value.status == "infeasible_start" and err.value.what == "barrier method"


@pytest.mark.slow
def test_fast_paper_gamma_within_1e4_of_the_straightforward_formulation(paper_spec):
    """Issue 5's criterion: 60 iterations of the fast path end no more than 1e-4 above
    cvxpy + Clarabel's. The two take other paths, which depend on the CPU's rounding: the
    fast one has ended 2.5e-5 above and 4.5e-4 below; both within 1e-3 of γ*."""
    from mrdesign.design.bound import bound

    fast = synthesize(paper_spec)
    ref = synthesize(paper_spec, backend="cvxpy-clarabel")
    assert fast.ok and ref.ok
    assert fast.gamma <= ref.gamma * (1 + 1e-4)
    g_star = bound(fast.plant, fast.E1k, fast.E2k).gamma
    assert max(fast.gamma, ref.gamma) <= g_star * (1 + 1e-3)


def test_blocks_out_of_steps_are_feasible_and_reported_inaccurate(step, monkeypatch):
    """With too few Newton steps the blocks not done are returned as they are: strictly
    feasible (numpy eigenvalues of (A)), γ_k² above the optimum, status inaccurate."""
    from mrdesign.solvers.conic import OPTIMAL_INACCURATE

    plant, E1k, E2k, F, L, P, gn = step
    *_, full, _ = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True)
    Fn, Ln, bound, info = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True, settings=DEFAULTS.replace(barrier={"max_steps": 3}))
    assert info.status == OPTIMAL_INACCURATE and info.method == "barrier"
    assert bound >= full * (1 - 1e-9)
    assert_feasible_at(plant, Fn, Ln, P, E1k, E2k, bound)


def test_synthesis_runs_with_one_blas_thread(paper_spec):
    """OpenBLAS's threads make the small dense algebra of the design 5-20x slower: synthesis
    limits BLAS to one thread (checked from inside the run) and restores it afterwards."""
    from threadpoolctl import threadpool_info

    def blas():
        return {p["filepath"]: p["num_threads"] for p in threadpool_info()
                if p["user_api"] == "blas"}

    seen = []
    before = blas()
    synthesize(paper_spec, iterations=1, progress=lambda *a: seen.append(blas()))
    assert seen and all(set(n.values()) == {1} for n in seen)
    after = blas()                    # the libraries loaded before the run are restored
    assert {f: after[f] for f in before} == before


def test_one_blas_thread_covers_slycots_openblas():
    """numpy, scipy.linalg and slycot (AB13DD) each bring their own OpenBLAS, loaded on first
    use; threadpoolctl limits only libraries already loaded, so in a fresh interpreter every
    BLAS library seen inside the run (all three are loaded by then) must be at one thread.
    Before mrdesign.linalg.blas, scipy's and slycot's ran with two."""
    import json
    import subprocess
    import sys

    from tests.support import SPECS

    code = f"""
import json
from threadpoolctl import threadpool_info
from mrdesign.design import synthesize
from mrdesign.spec import load_spec
seen = []
def progress(*a):
    seen.append([(p["filepath"], p["num_threads"]) for p in threadpool_info()
                 if p["user_api"] == "blas"])
synthesize(load_spec({str(SPECS / "paper.yaml")!r}), iterations=1, progress=progress)
import slycot
print(json.dumps([seen, [p["filepath"] for p in threadpool_info() if p["user_api"] == "blas"]]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    seen, libs = json.loads(out.strip().splitlines()[-1])
    assert len(seen) == 2
    for snapshot in seen:
        assert sorted(f for f, _ in snapshot) == sorted(libs)     # slycot's library included
        assert all(n == 1 for _, n in snapshot)


def test_no_worker_pool_with_the_barrier_method():
    from mrdesign.design.algorithm import default_workers

    assert default_workers(60, 6, fast=True) == 1


def test_final_certificate_from_the_design_P_is_checked_in_numpy(paper_spec):
    """The design's own last analysis P certifies the paper's γ without a certificate LMI;
    the certificate is re-checked here with eigenvalues assembled in the test."""
    r = synthesize(paper_spec, iterations=3)
    cert = r.verification.certificate
    assert cert.valid and cert.status == "analysis P"
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    for k in range(r.plant.M):
        X = AnalysisLMI(Acl, Bcl, r.E1k, r.E2k, 0.0).block(cert.P, k, cert.gamma)
        assert np.linalg.eigvalsh(X).max() < 0 and np.linalg.eigvalsh(cert.P[k]).min() > 0
    assert r.verification.lifted_hinf_norm <= cert.gamma <= r.verification.lifted_hinf_norm * (
        1 + 1e-4)


def test_certificate_deadline_stops_before_solving(paper_spec, monkeypatch):
    import time

    import mrdesign.checks.verify as analysis

    def no_solve(*a, **k):
        raise AssertionError("no certificate LMI after the deadline")
    monkeypatch.setattr(analysis, "certificate_lmi", no_solve)
    plant, E1k, E2k, F, L, P, gn = first_step(paper_spec)
    Acl, Bcl = closed_loop(plant, F, L)
    cert = analysis.certify(Acl, Bcl, E1k, E2k, gn, deadline=time.perf_counter() - 1.0)
    assert not cert.valid and cert.status == "time_limit"


def test_barrier_falls_back_to_the_centred_P(monkeypatch):
    """When the barrier method cannot start from the analysis P (it does not certify the old
    gains strictly: Clarabel's feasibility tolerance; seen on specs/paper-output.yaml from
    iteration 3 on with some BLAS kernels, not with others), it is run with the centred P
    (the certificate LMI's, which does) before Clarabel's Problem 1 is tried, and its
    proposal is accepted on its exact norm. The failure to start is forced here (every
    barrier call with a P that is not a centred one fails as the barrier does), so that the
    test does not depend on rounding."""
    import mrdesign.design.run as design
    from mrdesign.errors import SolverError
    from mrdesign.spec import load_spec

    centred, calls = [], []             # the centred P kept alive: their ids stay theirs
    real_centred, real_problem1 = design.Run.centred_P, design.problem1

    def centred_P(self, *a, **k):
        P = real_centred(self, *a, **k)
        if P is not None:
            centred.append(P)
        return P

    def problem1(prob, *a, use_barrier=False, **k):
        is_centred = any(prob.P is C for C in centred)
        calls.append((use_barrier, is_centred))
        if use_barrier and not is_centred:
            raise SolverError(k.get("what", "Problem 1"), "numerical_error",
                              "barrier method: the old gains are not strictly feasible")
        return real_problem1(prob, *a, use_barrier=use_barrier, **k)

    monkeypatch.setattr(design.Run, "centred_P", centred_P)
    monkeypatch.setattr(design, "problem1", problem1)
    # without the line search: its longer steps make an iteration's P not certify the old
    # gains strictly even with the centred P, a different ladder than the one tested here
    r = synthesize(load_spec(SPECS / "paper-output.yaml"), iterations=4,
                   settings=DEFAULTS.replace(algorithm={"extrapolation_steps": 0}))
    tried = [(x["backend"], x["P"], x["outcome"]) for x in r.retries if x["step"] == "problem1"]
    assert tried.count(("barrier", "analysis", "failed")) == 4
    assert tried.count(("barrier", "centred", "accepted")) == 4
    assert calls == [(True, False), (True, True)] * 4      # Clarabel's Problem 1 never needed
    h = np.array(r.gamma_history)
    assert len(h) == 5 and np.all(np.diff(h) < 0) and r.ok


def test_gradient_and_hessian_of_the_barrier_with_fixed_variables():
    """-log det S(x) of a batch with padded (fixed) variables: gradient and Hessian against
    central differences for the free ones; the fixed ones get no gradient, a unit diagonal
    and no coupling, so their Newton step is zero."""
    rng = np.random.default_rng(7)
    nb, n, s = 3, 4, 6
    gsl = slice(2, 4)
    a, b = rng.normal(size=(nb, n, s)), rng.normal(size=(nb, n, s))
    X = rng.normal(size=(nb, s, s))
    S0 = X @ np.swapaxes(X, 1, 2) + s * np.eye(s)
    active = np.array([[True] * 4, [True, True, False, False], [True, False, True, False]])
    prob = barrier._Problem1(S0, a, b, gsl, active)
    x = 0.01 * rng.normal(size=(nb, n + 1))

    def f(x):
        return -np.linalg.slogdet(prob.slack(x))[1]

    g, H = prob.grad_hess(np.linalg.inv(np.linalg.cholesky(prob.slack(x))))
    h = 1e-5
    for r in range(nb):
        free = np.concatenate([[True], active[r]])
        for i in range(n + 1):
            e = np.zeros((nb, n + 1))
            e[r, i] = h
            if not free[i]:
                assert g[r, i] == 0 and H[r, i, i] == 1
                assert not np.delete(H[r, i], i).any() and not np.delete(H[r, :, i], i).any()
                continue
            num = (f(x + e)[r] - f(x - e)[r]) / (2 * h)
            assert abs(g[r, i] - num) <= 1e-6 * max(1.0, abs(num))
            gp, _ = prob.grad_hess(np.linalg.inv(np.linalg.cholesky(prob.slack(x + e))))
            gm, _ = prob.grad_hess(np.linalg.inv(np.linalg.cholesky(prob.slack(x - e))))
            col = (gp[r] - gm[r]) / (2 * h)
            np.testing.assert_allclose(H[r, free, i], col[free], rtol=1e-5, atol=1e-7)
    sub = prob.subset(np.array([False, True, True]))
    g2, H2 = sub.grad_hess(np.linalg.inv(np.linalg.cholesky(sub.slack(x[1:]))))
    np.testing.assert_array_equal(g2, g[1:])
    np.testing.assert_array_equal(H2, H[1:])
