"""The compiled kernel of Problem 1's barrier method (mrdesign/_barrier.c) against the numpy
driver it replaces, which stays the reference and the fallback."""

import importlib.util
import json
import shutil

from pathlib import Path

import numpy as np
import pytest

from mrdesign.solvers import barrier, ckernel
from mrdesign.design.algorithm import synthesize
from mrdesign.lmi.blocks import margin_for
from mrdesign.methods.problem1 import problem1
from tests.support import assert_feasible_at
from mrdesign.settings import DEFAULTS
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import Hints
from mrdesign.lmi.analysis import AnalysisLMI
from mrdesign.lmi.problem1 import Problem1
from mrdesign.errors import SolverError

#: the structured method for every loop size
ANY_SIZE = DEFAULTS.replace(structured={"min_states": 1})


def _point(sol):
    """(y, iterations) of the compiled analysis' Solution, or None when it returned no point."""
    return None if sol.x is None else (sol.x, sol.iterations)



def _numpy(monkeypatch):
    monkeypatch.setenv(ckernel.ENV, "numpy")


def test_the_kernel_is_built_where_there_is_a_compiler(monkeypatch):
    monkeypatch.delenv(ckernel.ENV, raising=False)
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: the numpy path is the only one")
    assert ckernel.available() and ckernel.name() == "c"
    _numpy(monkeypatch)
    assert not ckernel.available() and ckernel.name() == "numpy"


def _random_batch(seed, nb=5, n=6, s=9, gsl=slice(4, 7)):
    """Blocks min γ² s.t. S0 + γ²Jγ - Σθ(a b' + b a') ≻ 0 with a strictly feasible θ0 = 0
    (S0 positive definite off the γ rows), some variables padded, one ineffective."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(nb, n, s)), rng.normal(size=(nb, n, s))
    a[:, :, gsl] = 0.0
    X = rng.normal(size=(nb, s, s))
    S0 = X @ np.swapaxes(X, 1, 2) + 0.5 * np.eye(s)
    S0[:, gsl, gsl] -= 3.0 * np.eye(gsl.stop - gsl.start)
    active = np.ones((nb, n), dtype=bool)
    active[1, -2:] = False
    b[2, 0] = 0.0                                   # an active variable with no effect
    theta0 = 0.05 * rng.normal(size=(nb, n))
    return S0, a, b, gsl, theta0, active


def _blocks(sol):
    """(γ², θ, Newton steps, finished) of barrier.problem1_blocks' Solution."""
    return sol.x[:, 0], sol.x[:, 1:], sol.iterations, sol.info["finished"]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_kernel_equals_numpy_on_random_blocks(seed, monkeypatch):
    """The same optimum (γ² to 1e-9), the same Newton steps within 2, every end point
    strictly feasible by numpy's Cholesky, padded variables untouched."""
    S0, a, b, gsl, theta0, active = _random_batch(seed)
    monkeypatch.delenv(ckernel.ENV, raising=False)
    assert ckernel.available()
    g2c, thc, stc, donec = _blocks(barrier.problem1_blocks(S0, a, b, gsl, theta0, active, 1.0))
    _numpy(monkeypatch)
    g2n, thn, stn, donen = _blocks(barrier.problem1_blocks(S0, a, b, gsl, theta0, active, 1.0))
    assert donec.all() and donen.all()
    np.testing.assert_allclose(g2c, g2n, rtol=1e-9)
    assert abs(stc - stn) <= 2
    assert np.all(thc[~active] == 0.0) and np.all(thn[~active] == 0.0)
    assert thc[2, 0] == theta0[2, 0]                # no effect: no step
    Jg = np.zeros(S0.shape[1:])
    Jg[gsl, gsl] = np.eye(gsl.stop - gsl.start)
    for g2, th in ((g2c, thc), (g2n, thn)):
        T = np.swapaxes(th[:, :, None] * a, 1, 2) @ b
        np.linalg.cholesky(S0 + g2[:, None, None] * Jg - (T + np.swapaxes(T, 1, 2)))


def test_kernel_out_of_steps_matches_numpy(monkeypatch):
    """With too few steps both return the same unfinished blocks, at the same points up to
    rounding (the same algorithm step for step)."""
    S0, a, b, gsl, theta0, active = _random_batch(5)
    few = DEFAULTS.replace(barrier={"max_steps": 4})
    monkeypatch.delenv(ckernel.ENV, raising=False)
    g2c, thc, stc, donec = _blocks(barrier.problem1_blocks(S0, a, b, gsl, theta0, active, 1.0, few))
    _numpy(monkeypatch)
    g2n, thn, stn, donen = _blocks(barrier.problem1_blocks(S0, a, b, gsl, theta0, active, 1.0, few))
    assert stc == stn == 4 and not donec.any() and not donen.any()
    np.testing.assert_allclose(g2c, g2n, rtol=1e-8)
    np.testing.assert_allclose(thc, thn, rtol=1e-6, atol=1e-9)


def test_kernel_trouble_falls_back_to_numpy(monkeypatch):
    """A start that is not strictly feasible: the kernel reports it (numerical_error), and
    the batch raises numpy's SolverError (infeasible_start) exactly as without the kernel."""
    S0, a, b, gsl, theta0, active = _random_batch(1)
    prob = barrier._Problem1(S0, a, b, gsl, active)
    x = np.zeros((S0.shape[0], a.shape[1] + 1))
    x[:, 0] = -1e3                                  # γ² far below the least feasible one
    monkeypatch.delenv(ckernel.ENV, raising=False)
    sol = ckernel.newton_blocks(S0, a, b, gsl, active, x,
                                DEFAULTS.replace(barrier={"tol": 1e-8}))
    assert sol.status == "numerical_error" and sol.x is None
    calls = []
    real = barrier._newton
    monkeypatch.setattr(barrier, "_newton", lambda *a: calls.append(1) or real(*a))
    with pytest.raises(SolverError, match="not strictly feasible") as err:
        barrier._run(prob, x, DEFAULTS)
    assert err.value.status == "infeasible_start"
    assert calls == [1]


def test_kernel_problem1_on_real_blocks(step, monkeypatch):  # noqa: F811
    """Problem 1 on the first step of four specs: the same bound to 1e-8 with either
    kernel, and the kernel's gains keep every block of (A) inside its margin (numpy
    eigenvalues)."""
    plant, E1k, E2k, F, L, P, gn = step
    monkeypatch.delenv(ckernel.ENV, raising=False)
    Fc, Lc, bc, ic = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True)
    _numpy(monkeypatch)
    Fn, Ln, bn, inf = problem1(Problem1(plant, E1k, E2k, P, gn, F, L), use_barrier=True)
    assert ic.method == inf.method == "barrier" and ic.status == inf.status
    assert bc == pytest.approx(bn, rel=1e-8)
    assert_feasible_at(plant, Fc, Lc, P, E1k, E2k, bc)


def test_paper_history_with_either_kernel(paper_spec, monkeypatch):
    """Twelve iterations of the paper with Problem 1's barrier method compiled and in numpy
    (Clarabel's analyses in both: the compiled structured analysis held back to
    structured.min_states): the same initial gains, each history monotone and verified, the
    two within 1e-4 of each other at every iteration, and the JSON's solver section names the
    kernel. The two kernels round differently and Algorithm 1's path follows the rounding
    (measured: 2.4e-7 apart with OpenBLAS's Haswell kernels, 1.3e-6 with Sandybridge's), so
    their agreement on one Problem 1 is tested on fixed data (test_kernel_equals_numpy_...),
    not here."""
    from mrdesign.io.results import result_dict

    monkeypatch.delenv(ckernel.ENV, raising=False)
    held = DEFAULTS.replace(structured={"c_min_states": DEFAULTS.structured.min_states})
    rc = synthesize(paper_spec, iterations=12, settings=held)
    _numpy(monkeypatch)
    rn = synthesize(paper_spec, iterations=12, settings=held)
    assert rc.ok and rn.ok and rc.gamma_history[0] == rn.gamma_history[0]
    for r in (rc, rn):
        h = np.asarray(r.gamma_history)
        assert len(h) == 13 and np.all(np.diff(h) <= DEFAULTS.algorithm.accept_rtol * h[:-1])
    np.testing.assert_allclose(rc.gamma_history, rn.gamma_history, rtol=1e-4)
    assert rc.barrier_kernel == "c" and rn.barrier_kernel == "numpy"
    assert result_dict(rc)["solver"]["barrier_kernel"] == "c"


def _small_loop(seed, M=6, N=3):
    from tests.support import random_periodic
    from mrdesign.plant.lifting import lifted_norm

    Acl, Bcl, E1k, E2k = random_periodic(np.random.default_rng(seed), M, N, 2, 2, rho=0.85)
    return Acl, Bcl, E1k, E2k, lifted_norm(Acl, Bcl, E1k, E2k)


@pytest.mark.parametrize("seed", [10, 11, 12, 30])
def test_c_structured_analysis_takes_the_numpy_methods_steps(seed, monkeypatch):
    """_native/_hsd.c with hsd.py's tolerances and one refinement step is the numpy method
    step for step: the same iterations, γ² to 1e-7 (measured 1e-8)."""
    from mrdesign.methods import structured as AI

    Acl, Bcl, E1k, E2k, nu = _small_loop(seed)
    mu = margin_for(nu)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    monkeypatch.delenv(ckernel.ENV, raising=False)
    y, its = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1))
    _numpy(monkeypatch)                                 # the numpy method for N = 3
    g2, P, its_np, _, _ = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), ANY_SIZE)
    assert its == its_np
    yr = lmi.restore_margin(y)                      # as AI.analysis does with its point
    Pc, g2c = lmi.unpack(yr)
    assert g2c == pytest.approx(g2, rel=1e-7)
    # P itself is not compared: at a relative gap of 1e-6 it is poorly determined along the
    # optimal face, and rounding moves it there by up to 20 % (measured); both points are
    # inside the LMI with its margin (numpy eigenvalues of Z_k = C_k + 𝒜*(y)_k)
    for v in (yr, lmi.pack(P, g2)):
        assert np.linalg.eigvalsh(lmi.C + lmi.adj(v))[:, 0].min() >= 0


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_c_structured_analysis_gives_the_norm_and_a_certified_point(seed, monkeypatch):
    """Through analysis_lmi (the structured path forced for N = 3 by structured.min_states = 1): the
    exact norm to 1e-6, every Z_k ≽ 0 (the margin μ included) and every block of (A)
    negative definite by numpy eigenvalues, P ≻ 0."""

    Acl, Bcl, E1k, E2k, nu = _small_loop(seed)
    monkeypatch.delenv(ckernel.ENV, raising=False)
    calls = []
    real = ckernel.analysis_hsd
    monkeypatch.setattr(ckernel, "analysis_hsd", lambda *a: calls.append(1) or real(*a))
    g, P, info = lmi_analysis(Acl, Bcl, E1k, E2k, nu)
    assert calls == [1]                                 # the compiled method
    assert info.method == "structured" and info.status == "optimal"
    assert nu * (1 - 1e-9) <= g <= nu * (1 + 1e-6)

    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, margin_for(nu))
    assert np.linalg.eigvalsh(lmi.C + lmi.adj(lmi.pack(P, g * g)))[:, 0].min() >= 0
    for k in range(len(P)):
        assert np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(P, k, g))[-1] < 0
    assert np.linalg.eigvalsh(P)[:, 0].min() > 0


def lmi_analysis(Acl, Bcl, E1k, E2k, nu):
    from mrdesign.methods.analysis import analysis_lmi

    return analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=ANY_SIZE, hints=Hints(stable=True))


def test_c_structured_analysis_falls_back_to_its_last_acceptable_point(monkeypatch):
    """A relative gap it cannot reach (1e-30): the last point within the acceptable one
    (1e-6) is returned; when that one is unreachable too, None and the status says why
    (8: out of iterations, 6: stalled); the loop is refused with any status for a bad size."""

    Acl, Bcl, E1k, E2k, nu = _small_loop(11)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, margin_for(nu))
    monkeypatch.delenv(ckernel.ENV, raising=False)
    unreachable = DEFAULTS.replace(hsd={"reltol": 1e-30, "reltol_ok": 1e-6})
    y, its = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 3, settings=unreachable))
    assert np.sqrt(y[-1]) == pytest.approx(nu, rel=1e-5) and 0 < its < DEFAULTS.hsd.max_iter
    never = unreachable.replace(hsd={"reltol_ok": 1e-30})
    sol = ckernel.analysis_hsd(lmi.W, lmi.C, 3, settings=never)
    assert sol.x is None and sol.status in ("stalled", "max_iterations")
    assert sol.info["code"] in (6, 8)                   # abi.h's order
    sol = ckernel.analysis_hsd(lmi.W[:2], lmi.C[:2], 3)
    assert sol.x is None and sol.status == "size" and sol.info["code"] == 1      # M < 3


def test_a_stagnant_solve_near_the_optimum_returns_its_point(monkeypatch):
    """A relative gap it cannot reach (1e-30): once the point is within the acceptable gap
    and neither the gap nor the dual residual halves in hsd.stall_ok iterations, the method
    returns that point, in C and in numpy within one iteration of each other (their gaps
    differ in the last digits there), earlier than without the rule (hsd.stall_ok 0: it runs
    on until its other stall test), γ² the same to 1e-9 and at the lifted norm."""
    from mrdesign.methods import structured as AI

    Acl, Bcl, E1k, E2k, nu = _small_loop(11)
    mu = margin_for(nu)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    monkeypatch.delenv(ckernel.ENV, raising=False)
    rule = ANY_SIZE.replace(hsd={"reltol": 1e-30, "reltol_ok": 1e-6, "stall_ok": 3})
    without = rule.replace(hsd={"stall_ok": 0})
    y3, its3 = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, settings=rule))
    y0, its0 = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, settings=without))
    assert its3 < its0
    assert y3[-1] == pytest.approx(y0[-1], rel=1e-9)
    assert np.sqrt(lmi.restore_margin(y3)[-1]) == pytest.approx(nu, rel=1e-6)
    _numpy(monkeypatch)
    g2, _, its_np, _, _ = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu), rule)
    assert abs(its_np - its3) <= 1 and its_np < its0
    assert g2 == pytest.approx(lmi.restore_margin(y3)[-1], rel=1e-7)


def test_synth_says_when_the_numpy_kernels_ran(tmp_path):
    """The CLI's table notes the slower numpy path, and only then."""
    from typer.testing import CliRunner

    from mrdesign.cli import app

    from tests.support import SPECS

    env = {"COLUMNS": "160", "NO_COLOR": "1"}
    args = ["synth", str(SPECS / "paper.yaml"), "-n", "1", "--no-bound", "--out"]
    slow = CliRunner().invoke(app, args + [str(tmp_path / "a")], env={**env, ckernel.ENV: "numpy"})
    assert slow.exit_code == 0 and "numpy kernels" in slow.output
    assert json.loads((tmp_path / "a.json").read_text())["solver"]["barrier_kernel"] == "numpy"
    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    fast = CliRunner().invoke(app, args + [str(tmp_path / "b")], env={**env, ckernel.ENV: ""})
    assert fast.exit_code == 0 and "numpy kernels" not in fast.output


@pytest.mark.parametrize("seed", [40, 41])
def test_c_structured_analysis_on_blas_blocks(seed, monkeypatch):
    """N = 8 (Schur blocks of 36 unknowns: factored and solved with scipy's BLAS through
    its Cython capsules): the same γ² as the kernel's own loops and as the numpy method, to
    1e-7, within a few iterations of each (rounding differs); each point, moved inside as
    AI.analysis does, keeps Z_k ≽ 0 by numpy eigenvalues and is at the lifted norm."""
    from mrdesign.methods import structured as AI

    Acl, Bcl, E1k, E2k, nu = _small_loop(seed, M=6, N=8)
    mu = margin_for(nu)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    monkeypatch.delenv(ckernel.ENV, raising=False)
    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    args = (lmi.W, lmi.C, 1)
    try:
        assert ckernel.use_blas(False) is False
        y_own, its_own = _point(ckernel.analysis_hsd(*args))
        assert ckernel.use_blas(True) is True
        y_blas, its_blas = _point(ckernel.analysis_hsd(*args))
    finally:
        ckernel.use_blas(True)
    monkeypatch.setenv(ckernel.ENV, "numpy")
    g2_np, _, its_np, _, _ = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu))
    assert abs(its_blas - its_own) <= 3 and abs(its_blas - its_np) <= 3
    g2 = []
    for y in (y_own, y_blas):
        yr = lmi.restore_margin(y)
        assert np.linalg.eigvalsh(lmi.C + lmi.adj(yr))[:, 0].min() >= 0
        g2.append(yr[-1])
    assert g2[1] == pytest.approx(g2[0], rel=1e-7)
    assert g2[1] == pytest.approx(g2_np, rel=1e-7)
    assert nu * (1 - 1e-9) <= np.sqrt(g2[1]) <= nu * (1 + 1e-6)


@pytest.mark.parametrize("M", [3, 4, 5, 7])
def test_the_blas_factorisations_two_chains(M, monkeypatch):
    """The BLAS factorisation cuts the cycle into two chains from M = 4 on (one chain for
    M = 3): the kernel's own single-chain loops and it reach the same γ² to 1e-7, and the
    chains run at once (hsd.threads 2) or in turn (1) give the same point to the last bit."""

    Acl, Bcl, E1k, E2k, nu = _small_loop(50 + M, M=M, N=8)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, margin_for(nu))
    monkeypatch.delenv(ckernel.ENV, raising=False)
    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    try:
        assert ckernel.use_blas(False) is False
        y_own, _ = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1))
        assert ckernel.use_blas(True) is True
        points = [_point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, settings=DEFAULTS.replace(hsd={"threads": t, "threads_from": 0}))) for t in (1, 2)]
    finally:
        ckernel.use_blas(True)
    (y1, its1), (y2, its2) = points
    assert its1 == its2 and np.array_equal(y1, y2)
    g2_own, g2 = (lmi.restore_margin(y)[-1] for y in (y_own, y1))
    assert g2 == pytest.approx(g2_own, rel=1e-7)
    assert np.sqrt(g2) == pytest.approx(nu, rel=1e-6)


def test_c_analysis_without_scipys_blas_uses_its_own_loops(monkeypatch):
    """A capsule that cannot be found leaves the kernel on its own loops (no error), and the
    analysis of a loop with BLAS-sized blocks still solves."""

    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    monkeypatch.setattr(ckernel, "_BLAS_ROUTINES",
                        ckernel._BLAS_ROUTINES + (("cython_blas", "no_such_routine"),))
    try:
        assert ckernel.use_blas(True) is False
        Acl, Bcl, E1k, E2k, nu = _small_loop(40, M=6, N=8)
        lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, margin_for(nu))
        y, _ = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1))
        assert np.sqrt(lmi.restore_margin(y)[-1]) == pytest.approx(nu, rel=1e-6)
    finally:
        monkeypatch.undo()
        assert ckernel.use_blas(True) is True


def test_c_structured_analysis_of_a_loop_whose_endgame_failed(monkeypatch):
    """The loop of bench/run.py's n = 8 sweep case after one Algorithm 1 iteration (N = 16,
    M = 12; tests/data/loop_n8_sweep.npz): the compiled method with the ridge 1e-12 ran out of
    iterations on it (numpy: 14) and Clarabel took over; with the ridge structured.c_ridge it
    solves, at the lifted norm, its point inside the LMI by numpy eigenvalues."""
    from mrdesign.methods import structured as AI
    from mrdesign.plant.lifting import lifted_norm

    from tests.support import DATA

    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    d = np.load(DATA / "loop_n8_sweep.npz", allow_pickle=False)
    Acl, Bcl, E1k, E2k, mu = d["Acl"], d["Bcl"], d["E1k"], d["E2k"], float(d["mu"])
    calls = []
    real = ckernel.analysis_hsd
    monkeypatch.setattr(ckernel, "analysis_hsd", lambda *a: calls.append(a[3:5]) or real(*a))
    g2, P, its, _, zmin = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu))
    assert calls == [(DEFAULTS.structured.c_ridge, 0)] and its < 30     # (ridge, centring steps)
    nu = lifted_norm(Acl, Bcl, E1k, E2k)
    assert nu * (1 - 1e-9) <= np.sqrt(g2) <= nu * (1 + 1e-6)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
    assert zmin >= 0
    assert np.linalg.eigvalsh(lmi.C + lmi.adj(lmi.pack(P, g2)))[:, 0].min() >= 0


def _paper_loops(paper_spec, monkeypatch, iterations=2):
    """The analysis problems (Acl, Bcl, E1k, E2k, μ) of the paper's first iterations."""
    from mrdesign.methods import structured as AI

    loops, real = [], AI.analysis
    monkeypatch.setattr(AI, "analysis", lambda lmi, *a, **k: loops.append(
        (*lmi.loop.arrays(), lmi.mu)) or real(lmi, *a, **k))
    synthesize(paper_spec, iterations=iterations)
    monkeypatch.setattr(AI, "analysis", real)
    return loops


def test_paper_size_loops_take_the_compiled_method_with_centring_steps(paper_spec,
                                                                         monkeypatch):
    """N = 6 (structured.c_min_states <= N < structured.min_states): the compiled method with ipm_c_small's ridge,
    refinement and two centring steps after convergence; its point is at the lifted norm
    (to 1e-6) and inside the LMI by numpy eigenvalues, and the centring steps are taken (two
    more iterations than without, the same γ² to 1e-6). Without the kernel, Clarabel."""
    from mrdesign.methods import structured as AI
    from mrdesign.plant.lifting import lifted_norm

    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    assert AI.min_states() == DEFAULTS.structured.c_min_states == 6 < DEFAULTS.structured.min_states
    loops = _paper_loops(paper_spec, monkeypatch)
    assert len(loops) == 3 and loops[0][0].shape[1] == 6
    calls, real = [], ckernel.analysis_hsd
    monkeypatch.setattr(ckernel, "analysis_hsd", lambda *a: calls.append(a[2:5]) or real(*a))
    for Acl, Bcl, E1k, E2k, mu in loops:
        g2, P, its, _, zmin = AI.analysis(AnalysisLMI(Acl, Bcl, E1k, E2k, mu))
        nu = lifted_norm(Acl, Bcl, E1k, E2k)
        assert nu * (1 - 1e-9) <= np.sqrt(g2) <= nu * (1 + 1e-6)
        lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, mu)
        Z = lmi.C + lmi.adj(lmi.pack(P, g2))
        assert np.linalg.eigvalsh(Z)[:, 0].min() >= 0 and zmin >= 0
        c = DEFAULTS.structured.c_small
        y0, its0 = _point(real(lmi.W, lmi.C, c["refine"], c["ridge"], 0))
        assert its == its0 + c["centre"] == its0 + 2
        y2, _ = _point(real(lmi.W, lmi.C, c["refine"], c["ridge"], 2))
        assert abs(y2[-1] - y0[-1]) <= 1e-6 * y0[-1] and not np.array_equal(y2, y0)
    c = DEFAULTS.structured.c_small
    assert calls == [(c["refine"], c["ridge"], c["centre"])] * len(loops)
    _numpy(monkeypatch)
    assert AI.min_states() == DEFAULTS.structured.min_states


def test_paper_design_with_the_compiled_analysis_keeps_clarabels_gamma(paper_spec,
                                                                       monkeypatch):
    """60 iterations of the paper with its analyses compiled against the same design with
    Clarabel's (structured.c_min_states held back to structured.min_states): the same final γ to 1e-4 relative,
    the criterion for the fast path against the straightforward formulation (measured 1.6e-7 with
    OpenBLAS's Haswell kernels; 30.599271 against 30.599276), each design verified, its γ
    history decreasing."""

    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    rc = synthesize(paper_spec)
    rk = synthesize(paper_spec,
                    settings=DEFAULTS.replace(structured={"c_min_states": DEFAULTS.structured.min_states}))
    assert rc.ok and rk.ok and rc.iterations == rk.iterations == 60
    assert rc.methods["analysis"].get("structured", 0) >= 55
    assert rk.methods["analysis"] == {"clarabel": 61}
    assert rc.gamma == pytest.approx(rk.gamma, rel=1e-4)
    h = np.asarray(rc.gamma_history)        # a proposal may exceed γ by algorithm.accept_rtol
    assert np.all(np.diff(h) <= DEFAULTS.algorithm.accept_rtol * h[:-1]) and h[-1] < h[0] / 1.1


def test_the_build_loaded_follows_the_cpu_and_the_environment(monkeypatch):
    """The AVX2 build where the CPU has AVX2 and FMA and it is built, the baseline build with
    MRDESIGN_KERNEL=baseline or on a CPU without them."""
    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    baseline = Path(ckernel.origin()).name
    monkeypatch.setenv(ckernel.ENV, "baseline")
    assert Path(ckernel.origin()).name.startswith("_lib.")
    monkeypatch.setattr(ckernel, "_cpu_has", lambda features: not features)
    monkeypatch.delenv(ckernel.ENV)
    assert Path(ckernel.origin()).name.startswith("_lib.")
    monkeypatch.undo()
    avx2, features = ckernel.BUILDS[0]
    if ckernel._cpu_has(features) and importlib.util.find_spec(avx2) is not None:
        assert baseline.startswith("_lib_avx2.")
    else:
        assert baseline.startswith("_lib.")


def test_a_build_with_another_interface_version_is_not_used(monkeypatch, tmp_path):
    """The interface is read from _native/abi.h; a build whose mrd_abi() returns another
    version (an older checkout's, whose mrd_analysis_hsd takes other arguments) is refused,
    and without the kernel the numpy methods run and the structured analysis is tried only
    from structured.min_states on (paper-size loops go to Clarabel)."""
    from mrdesign.methods import structured as AI

    path = ckernel.origin()
    if ckernel._load() is None or path is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    assert ckernel._load().mrd_abi() == ckernel.ABI
    header = tmp_path / "abi.h"
    text = (Path(ckernel.__file__).parent / "_native" / "abi.h").read_text()
    header.write_text(text.replace(f"#define MRD_ABI {ckernel.ABI}",
                                   f"#define MRD_ABI {ckernel.ABI + 1}"))
    abi, block, names, statuses, barrier_names = ckernel._interface(str(header))
    assert abi == ckernel.ABI + 1 and block == ckernel.MAX_BLOCK and names == ckernel.HSD_OPTIONS
    assert statuses == ckernel.HSD_STATUS and statuses[0] == "ok"
    assert barrier_names == ckernel.BARRIER_OPTIONS and "line_steps" in barrier_names
    assert ckernel._open(path, abi) is None and ckernel._open(path, ckernel.ABI) is not None
    assert ckernel._interface(str(tmp_path / "missing.h")) == (None, 0, (), (), ())
    # the loader's state after a refused build
    monkeypatch.setattr(ckernel, "_tried", True)
    monkeypatch.setattr(ckernel, "_lib", None)
    assert not ckernel.available() and ckernel.name() == "numpy"
    assert AI.min_states() == DEFAULTS.structured.min_states


def test_every_option_of_the_interface_has_a_value():
    """abi.h's option names are exactly those analysis_hsd fills, each once (a name added on
    one side only would shift every later option), and each value comes from the settings
    passed: a changed tolerance reaches the kernel."""
    names = ckernel.HSD_OPTIONS
    assert len(names) == len(set(names)) and set(ckernel.hsd_options(1, 1e-10, 0)) == set(names)
    bnames = ckernel.BARRIER_OPTIONS
    assert len(bnames) == len(set(bnames)) and set(ckernel.barrier_options()) == set(bnames)
    b = ckernel.barrier_options(DEFAULTS.replace(barrier={"line_steps": 7, "halvings": 9}))
    assert (b["line_steps"], b["halvings"]) == (7, 9)
    custom = DEFAULTS.replace(hsd={"inftol": 3e-9, "max_iter": 17, "blas_from": 40}, structured={"c_ridges": (1e-11, 1e-9, 1e-7)})
    v = ckernel.hsd_options(3, 1e-8, 2, custom)
    assert (v["inftol"], v["max_iter"], v["blas_from"], v["ridge_3"]) == (3e-9, 17, 40, 1e-7)
    assert (v["refine"], v["ridge"], v["centre"]) == (3, 1e-8, 2)


def test_the_kernels_iteration_limit_is_the_settings(monkeypatch):
    """hsd_max_iter reaches the compiled method: with 3 iterations it cannot converge (status
    max_iterations, code 8 in abi.h's list), with the default it does."""

    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    monkeypatch.delenv(ckernel.ENV, raising=False)
    Acl, Bcl, E1k, E2k, nu = _small_loop(11)
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, margin_for(nu))
    assert _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1)) is not None
    few = DEFAULTS.replace(hsd={"max_iter": 3, "reltol_ok": 1e-30})
    sol = ckernel.analysis_hsd(lmi.W, lmi.C, 1, settings=few)
    assert sol.x is None and sol.status == "max_iterations" and sol.info["code"] == 8
