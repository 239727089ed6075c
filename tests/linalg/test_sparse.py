"""mrdesign.linalg.sparse against dense numpy: the conversions and products the LMI builders use."""

import numpy as np
import pytest

from mrdesign.linalg.sparse import CSC, Coo


def _random_triplets(rng, m, n, nnz, zeros=True):
    rows = rng.integers(0, m, size=nnz)
    cols = rng.integers(0, n, size=nnz)
    vals = rng.normal(size=nnz)
    if zeros:
        vals[rng.random(nnz) < 0.2] = 0.0
    return rows, cols, vals


def _dense(rows, cols, vals, shape):
    out = np.zeros(shape)
    np.add.at(out, (rows, cols), vals)
    return out


@pytest.mark.parametrize("seed", range(5))
def test_csc_from_triplets_is_canonical_and_exact(seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 30)), int(rng.integers(1, 30))
    rows, cols, vals = _random_triplets(rng, m, n, int(rng.integers(0, 200)))
    # entries that cancel exactly must disappear, not stay as stored zeros
    rows = np.concatenate([rows, [0, 0]])
    cols = np.concatenate([cols, [n - 1, n - 1]])
    vals = np.concatenate([vals, [2.5, -2.5]])
    ref = _dense(rows, cols, vals, (m, n))
    A = CSC.from_coo(rows, cols, vals, (m, n))
    np.testing.assert_allclose(A.toarray(), ref, rtol=1e-15, atol=1e-15)
    if np.sum((rows == 0) & (cols == n - 1)) == 2:     # only the cancelling pair there
        assert not np.any((A.indices == 0) & (np.arange(A.nnz) >= A.indptr[n - 1]))
    assert A.indptr[0] == 0 and A.indptr[-1] == A.nnz and np.all(np.diff(A.indptr) >= 0)
    assert np.all(A.data != 0)
    for j in range(n):                       # sorted, distinct row indices in each column
        idx = A.indices[A.indptr[j]:A.indptr[j + 1]]
        assert np.all(np.diff(idx) > 0)
    untouched = _dense(rows, cols, np.ones(rows.size), (m, n)) == 0
    assert not np.any(A.toarray()[untouched])
    x = rng.normal(size=n)
    np.testing.assert_allclose(A @ x, ref @ x, atol=1e-12)
    keep = rng.permutation(m)[:max(1, m // 2)]
    np.testing.assert_array_equal(A.select_rows(keep).toarray(), A.toarray()[keep])
    inc = np.sort(keep)                      # increasing rows: filtered in place, canonical
    S = A.select_rows(inc)
    r, c, v = A.coo()
    on = np.isin(r, inc)
    F = CSC.from_coo(np.searchsorted(inc, r[on]), c[on], v[on], (inc.size, n))
    for a, b in ((S.indptr, F.indptr), (S.indices, F.indices), (S.data, F.data)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(CSC.from_coo(*A.coo(), A.shape).toarray(), A.toarray())


def test_csc_zeros():
    Z = CSC.zeros((3, 4))
    assert Z.nnz == 0 and Z.indptr.shape == (5,)
    np.testing.assert_array_equal(Z.toarray(), np.zeros((3, 4)))


def test_lists_for_clarabel_are_the_same_matrix_and_solve():
    """CSC.as_lists (what Clarabel is given) holds the same numbers, and Clarabel's solution
    is bit for bit the one it computes from the numpy arrays."""
    import clarabel

    from mrdesign.solvers.conic import _floats

    rng = np.random.default_rng(11)
    A = CSC.from_coo(*_random_triplets(rng, 6, 3, 12, zeros=False), (6, 3))
    B = A.as_lists()
    assert B.shape == A.shape and isinstance(B.data, list)
    assert B.indptr == A.indptr.tolist() and B.indices == A.indices.tolist()
    assert B.data == A.data.tolist()
    # min q'x s.t. b - Ax >= 0, bounded: q = -A'y with y > 0 is dual feasible
    q, b = -(A.toarray().T @ (rng.random(6) + 0.1)), np.abs(rng.normal(size=6)) + 1.0
    xs = []
    for args in ((q, A, b), (_floats(q), B, _floats(b))):
        opts = clarabel.DefaultSettings()
        opts.verbose = False
        sol = clarabel.DefaultSolver(CSC.zeros((3, 3)), args[0], args[1], args[2],
                                     [clarabel.NonnegativeConeT(6)], opts).solve()
        xs.append(np.asarray(sol.x))
        assert str(sol.status).endswith("Solved")
    np.testing.assert_array_equal(xs[0], xs[1])


@pytest.mark.parametrize("seed", range(5))
def test_coo_products_match_dense(seed):
    rng = np.random.default_rng(10 + seed)
    r, n = int(rng.integers(1, 12)), int(rng.integers(1, 15))
    L = Coo(*_random_triplets(rng, r, n, int(rng.integers(1, 60))), r)
    Ld = _dense(L.rows, L.cols, L.vals, (r, n))
    # a sparse M, partly empty columns
    nout = int(rng.integers(1, 10))
    Mr, Mc, Mv = _random_triplets(rng, nout, r, int(rng.integers(0, 40)))
    Md = _dense(Mr, Mc, Mv, (nout, r))
    P = L.mix_rows(Mr, Mc, Mv, nout)
    assert P.nrows == nout
    np.testing.assert_allclose(_dense(P.rows, P.cols, P.vals, (nout, n)), Md @ Ld, atol=1e-12)
    # canonical: no duplicate (row, col), no zeros
    keys = P.rows * n + P.cols
    assert len(set(keys.tolist())) == keys.size and np.all(P.vals != 0)
    # sum, negation, scaling, a row permutation, a row map
    L2 = Coo(*_random_triplets(rng, r, n, 20), r)
    L2d = _dense(L2.rows, L2.cols, L2.vals, (r, n))
    S = L + (-L2).scale(3.0)
    np.testing.assert_allclose(_dense(S.rows, S.cols, S.vals, (r, n)), Ld - 3 * L2d, atol=1e-12)
    perm = rng.permutation(r)
    Q = L.permute_rows(perm)
    np.testing.assert_allclose(_dense(Q.rows, Q.cols, Q.vals, (r, n)), Ld[perm], atol=1e-15)
    target = rng.permutation(2 * r)[:r]
    R = L.map_rows(target, 2 * r)
    expect = np.zeros((2 * r, n))
    expect[target] = Ld
    np.testing.assert_allclose(_dense(R.rows, R.cols, R.vals, (2 * r, n)), expect, atol=1e-15)
    x = rng.normal(size=n)
    np.testing.assert_allclose(L.matvec(x), Ld @ x, atol=1e-12)
    row = Coo(np.zeros(3, dtype=int), [1, 1, 4], [1.0, 2.0, -1.0], 1)
    np.testing.assert_array_equal(row.dense_row(6), [0, 3, 0, 0, -1, 0])


def test_empty_products():
    E = Coo.empty(4)
    assert E.mix_rows([0], [1], [2.0], 3).nnz == 0
    np.testing.assert_array_equal(E.matvec(np.ones(5)), np.zeros(4))


def test_plan_builds_what_from_coo_builds():
    """CooPlan sorts the (row, col) pattern once; each build equals CSC.from_coo bit for bit,
    duplicates and values that happen to be zero included."""
    from mrdesign.linalg.sparse import CooPlan

    rng = np.random.default_rng(21)
    m, n = 17, 13
    rows, cols, _ = _random_triplets(rng, m, n, 150)
    plan = CooPlan(rows, cols, (m, n))
    assert plan.duplicates
    for _ in range(4):
        vals = rng.normal(size=rows.size)
        vals[rng.random(rows.size) < 0.3] = 0.0
        a, b = plan.build(vals), CSC.from_coo(rows, cols, vals, (m, n))
        for x, y in ((a.indptr, b.indptr), (a.indices, b.indices), (a.data, b.data)):
            np.testing.assert_array_equal(x, y)
