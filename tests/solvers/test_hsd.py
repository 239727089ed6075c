"""The homogeneous self-dual method of mrdesign.solvers.hsd on small dense cone programs: its optimum
against cvxpy, its certificates of infeasibility, and (when CVXOPT is installed) its
iterations against CVXOPT's conelp, whose algorithm it ports."""


import numpy as np
import pytest

from mrdesign.solvers import hsd
from mrdesign.settings import DEFAULTS
from mrdesign.errors import SolverError


def _program(seed: int, M: int = 3, s: int = 4, n: int = 5):
    """min c'x s.t. Σ x_i A_i + S = B, S ≽ 0 in M blocks; B ≻ 0 (x = 0 is strictly feasible)
    and c = -G'Z0 with Z0 ≻ 0 (strictly dual feasible), so it has an optimum."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, M, s, s))
    A = A + np.swapaxes(A, -1, -2)
    R = rng.standard_normal((M, s, s))
    B = R @ np.swapaxes(R, 1, 2) + np.eye(s)
    R0 = rng.standard_normal((M, s, s))
    Z0 = R0 @ np.swapaxes(R0, 1, 2) + 0.1 * np.eye(s)
    c = -np.einsum("ikab,kab->i", A, Z0)
    return A, B, c


def _dense(A):
    n = A.shape[0]
    G = lambda x: np.einsum("i,ikab->kab", x, A)        # noqa: E731
    Gt = lambda Z: np.einsum("ikab,kab->i", A, Z)       # noqa: E731

    def kkt(r, rti):
        U = rti @ np.swapaxes(rti, 1, 2)
        H = np.stack([Gt(U @ A[i] @ U) for i in range(n)], axis=1)

        def f(bx, bz):
            ux = np.linalg.solve(H, bx + Gt(U @ bz @ U))
            v = G(ux) - bz
            return ux, np.swapaxes(rti, 1, 2) @ v @ rti
        return f
    return G, Gt, kkt


@pytest.mark.parametrize("seed", range(4))
def test_optimum_matches_cvxpy(seed):
    import cvxpy as cp

    A, B, c = _program(seed)
    G, Gt, kkt = _dense(A)
    sol = hsd.solve(c, G, Gt, B, kkt)
    assert sol.status == "optimal"
    x, its = sol.x, sol.iterations
    S = B - G(x)
    assert np.linalg.eigvalsh(S)[:, 0].min() >= -1e-7 * np.abs(B).max()
    xv = cp.Variable(len(c))
    cons = [sum(xv[i] * A[i, k] for i in range(len(c))) << B[k] for k in range(B.shape[0])]
    ref = cp.Problem(cp.Minimize(c @ xv), cons).solve(solver="CLARABEL")
    assert abs(c @ x - ref) <= 1e-6 * max(1.0, abs(ref))
    assert 0 < its <= DEFAULTS.hsd.max_iter


def test_primal_infeasibility_is_reported():
    # x I ≼ -I and -x I ≼ -I: no x
    s = 2
    A = np.stack([np.stack([np.eye(s), -np.eye(s)])])     # one variable, two blocks
    B = -np.stack([np.eye(s), np.eye(s)])
    G, Gt, kkt = _dense(A)
    with pytest.raises(SolverError, match="infeasible"):
        hsd.solve(np.array([1.0]), G, Gt, B, kkt)


def test_unboundedness_is_reported():
    # min -x s.t. -x I ≼ I: x → ∞
    A = -np.eye(2)[None, None]
    B = np.eye(2)[None]
    G, Gt, kkt = _dense(A)
    with pytest.raises(SolverError, match="dual infeasible"):
        hsd.solve(np.array([-1.0]), G, Gt, B, kkt)


@pytest.mark.parametrize("seed", range(3))
def test_iterates_follow_cvxopt_conelp(seed, monkeypatch):
    """The port takes CVXOPT's steps: the same number of iterations to the same tolerances
    and the same point (refinement on, as in conelp; residuals asked alike)."""
    cvxopt = pytest.importorskip("cvxopt")
    from cvxopt import matrix, solvers

    A, B, c = _program(10 + seed)
    M, s = B.shape[0], B.shape[1]
    G, Gt, kkt = _dense(A)
    conelp_like = DEFAULTS.replace(hsd={"refinement": 1, "dtol": 1e-7, "ptol": 1e-7})
    res = hsd.solve(c, G, Gt, B, kkt, conelp_like)
    x, its = res.x, res.iterations
    Gd = np.stack([np.swapaxes(A[i], 1, 2).reshape(-1) for i in range(len(c))], axis=1)
    sol = solvers.conelp(matrix(c), matrix(Gd), matrix(np.swapaxes(B, 1, 2).reshape(-1)),
                         {"l": 0, "q": [], "s": [s] * M},
                         options={"show_progress": False, "reltol": DEFAULTS.hsd.reltol,
                                  "feastol": 1e-7, "abstol": 1e-30})
    assert sol["status"] == "optimal"
    assert abs(its - sol["iterations"]) <= 1
    assert np.allclose(x, np.array(sol["x"]).ravel(), rtol=1e-5, atol=1e-7)
    assert cvxopt is not None


def test_a_stalled_solve_is_abandoned_early(monkeypatch):
    """A KKT solver too inaccurate to converge (10 % noise on ux): the method gives up once
    the gap stops shrinking far above the tolerance, before hsd.max_iter."""
    A, B, c = _program(3)
    G, Gt, kkt = _dense(A)
    rng = np.random.default_rng(0)

    def noisy(r, rti):
        f = kkt(r, rti)

        def g(bx, bz):
            ux, uz = f(bx, bz)
            return ux * (1 + 0.1 * rng.standard_normal(ux.shape)), uz
        return g
    calls = []
    real = hsd._scaling
    monkeypatch.setattr(hsd, "_scaling", lambda s, z: calls.append(1) or real(s, z))
    with pytest.raises(SolverError, match="stalled"):
        hsd.solve(c, G, Gt, B, noisy)
    # without the stall test it runs to hsd.max_iter
    with pytest.raises(SolverError, match="no convergence"):
        hsd.solve(c, G, Gt, B, noisy, DEFAULTS.replace(hsd={"stall": 10**6}))
    assert calls            # the scaling was computed (the solve did iterate)
