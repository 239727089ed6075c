"""The direct Clarabel assembly against numpy and against cvxpy."""

import numpy as np
import pytest

from mrdesign.solvers.conic import ClarabelBackend, CvxpyBackend, _svec_map


def test_affine_algebra_matches_numpy():
    rng = np.random.default_rng(5)
    be = ClarabelBackend()
    X, S, g = be.var((2, 3)), be.sym_var(3), be.scalar_var()
    x = rng.normal(size=be.nv)
    be._x = x
    Xv, Sv, gv = X.value(x), S.value(x), g.value(x)
    A, B = rng.normal(size=(4, 2)), rng.normal(size=(3, 3))
    expr = be.bmat([[A @ X @ B - 1.0, None], [None, S.T + g * np.eye(3)]])
    ref = np.block([[A @ Xv @ B - 1.0, np.zeros((4, 3))],
                    [np.zeros((3, 3)), Sv.T + gv * np.eye(3)]])
    np.testing.assert_allclose(be.value(expr), ref, atol=1e-12)
    np.testing.assert_allclose(be.value(be.trace(S)), [[np.trace(Sv)]], atol=1e-12)
    np.testing.assert_allclose(Sv, Sv.T)
    with pytest.raises(TypeError):
        X @ X.T


def test_svec_order_and_scaling():
    W, ij = _svec_map(3)
    S = np.arange(9.0).reshape(3, 3)
    S = S + S.T
    v = W @ S.ravel()
    assert [tuple(p) for p in ij.T] == [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]
    np.testing.assert_allclose(v, [S[0, 0], np.sqrt(2) * S[0, 1], S[1, 1],
                                   np.sqrt(2) * S[0, 2], np.sqrt(2) * S[1, 2], S[2, 2]])


@pytest.mark.parametrize("make", [ClarabelBackend, lambda: CvxpyBackend("CLARABEL")])
def test_max_eigenvalue_sdp(make):
    rng = np.random.default_rng(6)
    G = rng.normal(size=(4, 4))
    G = G + G.T
    be = make()
    t = be.scalar_var()
    be.psd(t * np.eye(4) - G)
    be.minimize(t)
    assert be.solve() == "optimal"
    assert abs(float(np.asarray(be.value(t)).ravel()[0]) - np.linalg.eigvalsh(G)[-1]) < 1e-6


def test_infeasible_is_reported():
    be = ClarabelBackend()
    X = be.sym_var(2)
    be.psd(X)
    be.psd(-X - np.eye(2))
    be.minimize(be.trace(X))
    assert be.solve() == "infeasible"
