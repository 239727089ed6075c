"""The few sparse-matrix operations the LMI builders need, in numpy.

scipy.sparse would do them, but each of its operations costs tens of microseconds of checks
and conversions, and the expression layer makes thousands: with these, building the paper's
initial-gain LMIs takes 0.045 s instead of 0.106 s and its optimality bound 0.02 s instead of
0.065 s (m60-n6's initial gains: 0.12 s instead of 0.4 s), and ``mrdesign synth`` no longer
imports scipy.sparse (nor, since :func:`mrdesign.linalg.blas.scipy_lapack`, scipy.linalg). Two types:

* :class:`CSC`, a canonical compressed-column matrix (row indices sorted within each column,
  no duplicates, no stored zeros): the constraint matrix handed to Clarabel, which accepts any
  object with ``shape``, ``indptr``, ``indices``, ``data`` and ``has_canonical_format``;
* :class:`Coo`, triplets (row, column, value) with duplicates allowed: the linear part of an
  affine matrix expression (:class:`mrdesign.solvers.conic.Aff`), where matrices are combined by
  :meth:`Coo.mix_rows` (a product ``M @ lin`` with a sparse M given by its triplets).
"""

from __future__ import annotations

import numpy as np

_INT = np.int64


def _sum_duplicates(keys: np.ndarray, vals: np.ndarray):
    """(sorted unique keys, summed values), entries summing to exactly 0 dropped."""
    if keys.size == 0:
        return keys, vals
    order = np.argsort(keys, kind="stable")
    keys, vals = keys[order], vals[order]
    first = np.ones(keys.size, dtype=bool)
    first[1:] = keys[1:] != keys[:-1]
    starts = np.flatnonzero(first)
    keys = keys[starts]
    vals = np.add.reduceat(vals, starts)
    nz = vals != 0
    return keys[nz], vals[nz]


class CSC:
    """A canonical sparse matrix in compressed-column form (see the module docstring)."""

    has_canonical_format = True
    format = "csc"

    def __init__(self, shape, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray):
        self.shape = (int(shape[0]), int(shape[1]))
        self.indptr, self.indices, self.data = indptr, indices, data

    @property
    def nnz(self) -> int:
        return int(self.data.size)

    @classmethod
    def from_coo(cls, rows, cols, vals, shape) -> "CSC":
        """From triplets; duplicates are summed, zeros dropped."""
        m, n = int(shape[0]), int(shape[1])
        rows = np.asarray(rows, dtype=_INT).ravel()
        cols = np.asarray(cols, dtype=_INT).ravel()
        vals = np.asarray(vals, dtype=float).ravel()
        keys, vals = _sum_duplicates(cols * m + rows, vals)
        c = keys // m
        indptr = np.zeros(n + 1, dtype=_INT)
        np.cumsum(np.bincount(c, minlength=n), out=indptr[1:])
        return cls((m, n), indptr, keys - c * m, vals)

    def as_lists(self) -> "CSC":
        """The same matrix with Python lists for arrays, for Clarabel's constructor and
        ``update``: its bindings read each array element by element through the sequence
        protocol, which for a numpy array makes a numpy scalar per entry (slower than
        converting to lists first, the conversion included)."""
        return CSC(self.shape, self.indptr.tolist(), self.indices.tolist(), self.data.tolist())

    @classmethod
    def zeros(cls, shape) -> "CSC":
        return cls(shape, np.zeros(int(shape[1]) + 1, dtype=_INT), np.zeros(0, dtype=_INT),
                   np.zeros(0))

    def coo(self):
        """(rows, cols, vals)."""
        cols = np.repeat(np.arange(self.shape[1], dtype=_INT), np.diff(self.indptr))
        return self.indices, cols, self.data

    def select_rows(self, keep: np.ndarray) -> "CSC":
        """Rows ``keep`` (distinct indices), in that order. Increasing ``keep`` keeps the
        entries' order, so they are filtered in place (no sort)."""
        keep = np.asarray(keep, dtype=_INT)
        new = np.full(self.shape[0], -1, dtype=_INT)
        new[keep] = np.arange(keep.size, dtype=_INT)
        r, c, v = self.coo()
        r = new[r]
        on = r >= 0
        if np.all(keep[1:] > keep[:-1]):
            indptr = np.zeros(self.shape[1] + 1, dtype=_INT)
            np.cumsum(np.bincount(c[on], minlength=self.shape[1]), out=indptr[1:])
            return CSC((keep.size, self.shape[1]), indptr, r[on], v[on])
        return CSC.from_coo(r[on], c[on], v[on], (keep.size, self.shape[1]))

    def toarray(self) -> np.ndarray:
        out = np.zeros(self.shape)
        r, c, v = self.coo()
        out[r, c] = v
        return out

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        r, c, v = self.coo()
        return np.bincount(r, weights=v * np.asarray(x, dtype=float)[c],
                           minlength=self.shape[0])


class CooPlan:
    """:meth:`CSC.from_coo` for many value vectors on the same (rows, cols): the sort is done
    once (the analysis LMI of every iteration has the same entries; on `m60-n6` sorting its
    641 400 of them took most of its assembly). ``build(vals)`` gives what ``from_coo`` would,
    bit for bit."""

    def __init__(self, rows, cols, shape):
        m, n = int(shape[0]), int(shape[1])
        keys = (np.asarray(cols, dtype=_INT).ravel() * m
                + np.asarray(rows, dtype=_INT).ravel())
        self.order = np.argsort(keys, kind="stable")
        keys = keys[self.order]
        first = np.ones(keys.size, dtype=bool)
        first[1:] = keys[1:] != keys[:-1]
        self.starts = np.flatnonzero(first)
        self.duplicates = self.starts.size != keys.size
        unique = keys[self.starts]
        self.cols = unique // m
        self.rows = unique - self.cols * m
        self.shape = (m, n)

    def build(self, vals) -> CSC:
        v = np.asarray(vals, dtype=float).ravel()[self.order]
        if self.duplicates:
            v = np.add.reduceat(v, self.starts)
        nz = v != 0
        indptr = np.zeros(self.shape[1] + 1, dtype=_INT)
        np.cumsum(np.bincount(self.cols[nz], minlength=self.shape[1]), out=indptr[1:])
        return CSC(self.shape, indptr, self.rows[nz], v[nz])


class Coo:
    """Triplets of a sparse matrix with ``nrows`` rows (columns: decision variables, as many
    as there are; duplicates allowed until :meth:`canonical`)."""

    __slots__ = ("rows", "cols", "vals", "nrows")

    def __init__(self, rows, cols, vals, nrows: int):
        self.rows = np.asarray(rows, dtype=_INT)
        self.cols = np.asarray(cols, dtype=_INT)
        self.vals = np.asarray(vals, dtype=float)
        self.nrows = int(nrows)

    @classmethod
    def empty(cls, nrows: int) -> "Coo":
        return cls(np.zeros(0, dtype=_INT), np.zeros(0, dtype=_INT), np.zeros(0), nrows)

    @property
    def nnz(self) -> int:
        return int(self.vals.size)

    @property
    def ncols(self) -> int:
        return int(self.cols.max()) + 1 if self.cols.size else 0

    def canonical(self) -> "Coo":
        """Duplicates summed, zeros dropped (keeps products from growing)."""
        n = max(self.ncols, 1)
        keys, vals = _sum_duplicates(self.rows * n + self.cols, self.vals)
        return Coo(keys // n, keys % n, vals, self.nrows)

    def __add__(self, other: "Coo") -> "Coo":
        return Coo(np.concatenate([self.rows, other.rows]),
                   np.concatenate([self.cols, other.cols]),
                   np.concatenate([self.vals, other.vals]), self.nrows).canonical()

    def __neg__(self) -> "Coo":
        return Coo(self.rows, self.cols, -self.vals, self.nrows)

    def scale(self, s: float) -> "Coo":
        return Coo(self.rows, self.cols, self.vals * s, self.nrows)

    def permute_rows(self, perm: np.ndarray) -> "Coo":
        """Row i of the result is row perm[i] of this (perm a permutation)."""
        inv = np.empty(self.nrows, dtype=_INT)
        inv[np.asarray(perm, dtype=_INT)] = np.arange(self.nrows, dtype=_INT)
        return Coo(inv[self.rows], self.cols, self.vals, self.nrows)

    def map_rows(self, new_rows: np.ndarray, nrows: int) -> "Coo":
        """Row r moved to new_rows[r], in a matrix of ``nrows`` rows."""
        return Coo(np.asarray(new_rows, dtype=_INT)[self.rows], self.cols, self.vals, nrows)

    def mix_rows(self, m_rows, m_cols, m_vals, nout: int) -> "Coo":
        """M @ self for the sparse M (nout x nrows) with triplets (m_rows, m_cols, m_vals)."""
        m_rows = np.asarray(m_rows, dtype=_INT).ravel()
        m_cols = np.asarray(m_cols, dtype=_INT).ravel()
        m_vals = np.asarray(m_vals, dtype=float).ravel()
        order = np.argsort(m_cols, kind="stable")
        m_rows, m_cols, m_vals = m_rows[order], m_cols[order], m_vals[order]
        count = np.bincount(m_cols, minlength=self.nrows)
        start = np.zeros(self.nrows, dtype=_INT)
        np.cumsum(count[:-1], out=start[1:])
        rep = count[self.rows]
        total = int(rep.sum())
        if total == 0:
            return Coo.empty(nout)
        src = np.repeat(np.arange(self.nnz, dtype=_INT), rep)
        within = np.arange(total, dtype=_INT) - np.repeat(np.cumsum(rep) - rep, rep)
        k = start[self.rows][src] + within
        return Coo(m_rows[k], self.cols[src], self.vals[src] * m_vals[k], nout).canonical()

    def matvec(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.nnz == 0:
            return np.zeros(self.nrows)
        return np.bincount(self.rows, weights=self.vals * x[self.cols], minlength=self.nrows)

    def dense_row(self, n: int) -> np.ndarray:
        """A 1-row matrix as a vector of length n."""
        out = np.zeros(n)
        np.add.at(out, self.cols, self.vals)
        return out
