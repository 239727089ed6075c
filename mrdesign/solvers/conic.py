"""Small SDPs assembled straight into Clarabel's sparse conic form, and the same in cvxpy.

The LMIs of :mod:`mrdesign.lmi` are written once against a *backend* with a handful of
operations (variables, ``bmat``, ``psd``, ``minimize``, ``solve``, ``value``):

* :class:`ClarabelBackend` (the default) represents a matrix expression as a constant plus a
  sparse map from the decision vector (:class:`Aff`), turns each ``X ≽ μI`` into rows of
  ``A x + s = b, s ∈ PSD`` (upper triangle, column-major, off-diagonals scaled by √2, as
  Clarabel's ``PSDTriangleConeT`` expects) and calls ``clarabel.DefaultSolver`` directly. No
  modelling layer, so a solve costs little more than the interior-point iterations.
* :class:`CvxpyBackend` builds the same problem in cvxpy: the straightforward reference the
  fast path is tested against, and a way to use cvxpy's other solvers (SCS).

Statuses use cvxpy's names (``optimal``, ``optimal_inaccurate``, ``infeasible``, ...).
"""

from __future__ import annotations

import numbers
import time
from typing import Mapping

import numpy as np

from mrdesign.settings import DEFAULTS
from mrdesign.linalg.blas import scipy_lapack
from mrdesign.linalg.sparse import CSC, Coo
from mrdesign.solvers.solution import OPTIMAL, OPTIMAL_INACCURATE, Solution

_CLARABEL_STATUS = {
    "Solved": OPTIMAL, "AlmostSolved": OPTIMAL_INACCURATE,
    "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded", "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "max_iterations", "MaxTime": "time_limit",
    "NumericalError": "numerical_error", "InsufficientProgress": "insufficient_progress",
}


class Aff:
    """An affine matrix expression ``const + reshape(lin @ x)`` (row-major vec) of shape
    (r, c); ``lin`` is a :class:`mrdesign.linalg.sparse.Coo` with r·c rows."""

    __array_ufunc__ = None  # ndarray @ Aff, ndarray * Aff defer to Aff's reflected operators

    def __init__(self, const: np.ndarray, lin: Coo):
        self.const = const
        self.lin = lin

    @property
    def shape(self):
        return self.const.shape

    @property
    def T(self) -> "Aff":
        r, c = self.shape
        # entry (i, j) of X' is X(j, i): new row i*r + j takes old row j*c + i
        perm = (np.arange(r)[None, :] * c + np.arange(c)[:, None]).ravel()
        return Aff(self.const.T.copy(), self.lin.permute_rows(perm))

    def __add__(self, other):
        if isinstance(other, _Var):
            other = other._e()
        if isinstance(other, Aff):
            return Aff(self.const + other.const, self.lin + other.lin)
        return Aff(self.const + np.asarray(other, dtype=float), self.lin)

    __radd__ = __add__

    def __neg__(self):
        return Aff(-self.const, -self.lin)

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if isinstance(other, numbers.Real):
            return Aff(self.const * other, self.lin.scale(float(other)))
        other = np.asarray(other, dtype=float)
        if self.shape == (1, 1):  # scalar expression times a matrix
            v = other.ravel()
            nz = np.flatnonzero(v)
            lin = self.lin.mix_rows(nz, np.zeros(nz.size, dtype=np.int64), v[nz], v.size)
            return Aff(self.const[0, 0] * other, lin)
        raise TypeError("Aff * matrix is defined for scalar expressions only")

    __rmul__ = __mul__

    def __matmul__(self, B):
        if isinstance(B, (Aff, _Var)):
            raise TypeError("the product of two affine expressions is not affine")
        B = np.atleast_2d(np.asarray(B, dtype=float))
        r, c = self.shape
        c2 = B.shape[1]
        # (X B)(i, b) = Σ_j X(i, j) B(j, b): M = I_r ⊗ B'
        j, b = np.nonzero(B)
        i = np.arange(r)[:, None]
        lin = self.lin.mix_rows((i * c2 + b).ravel(), (i * c + j).ravel(),
                                np.broadcast_to(B[j, b], (r, j.size)), r * c2)
        return Aff(self.const @ B, lin)

    def __rmatmul__(self, A):
        A = np.atleast_2d(np.asarray(A, dtype=float))
        r, c = self.shape
        # (A X)(a, j) = Σ_i A(a, i) X(i, j): M = A ⊗ I_c
        a, i = np.nonzero(A)
        j = np.arange(c)[None, :]
        lin = self.lin.mix_rows((a[:, None] * c + j).ravel(), (i[:, None] * c + j).ravel(),
                                np.broadcast_to(A[a, i][:, None], (a.size, c)), A.shape[0] * c)
        return Aff(A @ self.const, lin)


def _as_aff(x, nv: int, shape=None) -> Aff:
    if isinstance(x, Aff):
        return x
    if x is None:
        x = np.zeros(shape)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return Aff(x, Coo.empty(x.size))


def _bmat(blocks, nv: int) -> Aff:
    rows = [next(b.shape[0] for b in row if b is not None) for row in blocks]
    cols = [next(blocks[i][j].shape[1] for i in range(len(blocks)) if blocks[i][j] is not None)
            for j in range(len(blocks[0]))]
    R, C = sum(rows), sum(cols)
    const = np.zeros((R, C))
    parts = []
    r0 = 0
    for i, row in enumerate(blocks):
        c0 = 0
        for j, b in enumerate(row):
            if b is not None:
                a = _as_aff(b, nv)
                const[r0:r0 + rows[i], c0:c0 + cols[j]] = a.const
                if a.lin.nnz:
                    target = ((r0 + np.arange(rows[i]))[:, None] * C
                              + (c0 + np.arange(cols[j]))[None, :]).ravel()
                    parts.append(a.lin.map_rows(target, R * C))
            c0 += cols[j]
        r0 += rows[i]
    if not parts:
        return Aff(const, Coo.empty(R * C))
    return Aff(const, Coo(np.concatenate([p.rows for p in parts]),
                          np.concatenate([p.cols for p in parts]),
                          np.concatenate([p.vals for p in parts]), R * C))


def _svec_map(n: int) -> tuple[CSC, np.ndarray]:
    """W with svec(X) = W vec(X) for symmetric X (upper triangle, column-major, √2 off-diag)."""
    jj, ii = np.meshgrid(np.arange(n), np.arange(n))
    mask = ii <= jj
    # column-major order of the upper triangle: sort by column j, then row i
    order = np.lexsort((ii[mask], jj[mask]))
    i, j = ii[mask][order], jj[mask][order]
    k = np.arange(len(i))
    diag = i == j
    s = np.sqrt(2.0) / 2.0
    rows = np.concatenate([k[diag], k[~diag], k[~diag]])
    cols = np.concatenate([(i * n + j)[diag], (i * n + j)[~diag], (j * n + i)[~diag]])
    vals = np.concatenate([np.ones(diag.sum()), np.full((~diag).sum(), s),
                           np.full((~diag).sum(), s)])
    return CSC.from_coo(rows, cols, vals, (len(k), n * n)), np.stack([i, j])


def _floats(v) -> list:
    """A vector as a list of floats for Clarabel (see :meth:`mrdesign.linalg.sparse.CSC.as_lists`)."""
    return np.asarray(v, dtype=float).ravel().tolist()


def solve_psd_conic(q: np.ndarray, A: CSC, b: np.ndarray, sizes, settings: dict,
                    reuse: "SolverCache | None" = None,
                    defaults: Mapping = DEFAULTS.clarabel.defaults):
    """Clarabel on min q'x s.t. b - A x ∈ PSD(sizes[0]) × PSD(sizes[1]) × ... (svec form):
    a :class:`mrdesign.solvers.solution.Solution` (x None unless a point was found, y the
    dual, Clarabel's iterations). ``settings`` (Clarabel's) extend ``defaults``
    (:attr:`mrdesign.settings.Settings.clarabel.defaults`).

    ``A`` is a canonical :class:`mrdesign.linalg.sparse.CSC` (no stored zeros, sorted indices, as
    every builder here makes it): Clarabel's path depends on the pattern, so equal data
    assembled two ways give equal matrices. Anything else with a ``tocoo()`` (a scipy matrix)
    is converted to one.

    With ``reuse`` (:class:`SolverCache`), the solver of the previous call is given the new
    data by Clarabel's ``update`` when the cones, the settings and A's pattern are the same
    (which Clarabel allows only without chordal decomposition and presolve), saving its setup;
    the result is the same as a new solver's."""
    import clarabel

    scipy_lapack()
    nv = q.size
    if not isinstance(A, CSC):
        c = A.tocoo()
        A = CSC.from_coo(c.row, c.col, c.data, c.shape)
    merged = {**defaults, **settings}
    t0 = time.perf_counter()
    solver = reuse.updated(q, A, b, sizes, merged) if reuse is not None else None
    if solver is None:
        cones = [clarabel.PSDTriangleConeT(n) for n in sizes]
        opts = clarabel.DefaultSettings()
        opts.verbose = False
        for key, val in merged.items():
            setattr(opts, key, val)
        t0 = time.perf_counter()
        solver = clarabel.DefaultSolver(CSC.zeros((nv, nv)), _floats(q), A.as_lists(),
                                        _floats(b), cones, opts)
        if reuse is not None:
            reuse.keep(solver, A, sizes, merged)
    sol = solver.solve()
    elapsed = time.perf_counter() - t0
    status = _CLARABEL_STATUS.get(str(sol.status).split(".")[-1], str(sol.status))
    found = status in (OPTIMAL, OPTIMAL_INACCURATE)
    return Solution(status, np.asarray(sol.x) if found else None,
                    np.asarray(sol.z) if found else None, int(sol.iterations), elapsed,
                    {"solver": "clarabel"})


class SolverCache:
    """One Clarabel solver kept across a sequence of problems with the same cones, settings
    and constraint pattern (the analyses of one design run), for :func:`solve_psd_conic`.
    Clarabel's ``update`` replaces q, A's values and b and keeps the rest of its setup (the
    KKT system's pattern, its ordering and symbolic factorisation): 1.4 ms of the paper's
    ~22 ms analysis. Only for settings with chordal decomposition, presolve and
    equilibration off: with equilibration on, ``update`` would keep the first problem's
    scaling; the caller equilibrates (:func:`ruiz_scaling`)."""

    def __init__(self):
        self._solver, self._key, self._pattern = None, None, None
        #: how many solves reused the solver
        self.reused = 0

    @staticmethod
    def _settings_key(sizes, settings: dict):
        return (tuple(int(n) for n in sizes), tuple(sorted(settings.items())))

    def updated(self, q, A: CSC, b, sizes, settings: dict):
        """The kept solver with this data, or None (nothing kept, or another pattern)."""
        if (self._solver is None or self._key != self._settings_key(sizes, settings)
                or not (np.array_equal(self._pattern[0], A.indptr)
                        and np.array_equal(self._pattern[1], A.indices))):
            return None
        self._solver.update(q=_floats(q), A=A.as_lists(), b=_floats(b))
        self.reused += 1
        return self._solver

    def keep(self, solver, A: CSC, sizes, settings: dict) -> None:
        if settings.get("chordal_decomposition_enable", True) or \
                settings.get("presolve_enable", True) or settings.get("equilibrate_enable", True):
            return                          # Clarabel refuses or mis-scales updates then
        self._solver, self._key = solver, self._settings_key(sizes, settings)
        self._pattern = (A.indptr.copy(), A.indices.copy())


def ruiz_scaling(A: CSC, sizes, iterations: int = 10, bounds=(1e-4, 1e4)):
    """Ruiz equilibration of min q'x s.t. b - A x ∈ PSD(sizes...): (d per column, e per row)
    with every row of a cone sharing one factor (a positive multiple keeps a matrix in the
    PSD cone), so that D A E has columns and cones of largest entry near 1. The problem in
    the scaled variables x = d ∘ x̃ is min (d ∘ q)'x̃ s.t. e ∘ b - (E A D) x̃ ∈ the same cones.
    As Clarabel's own equilibration, with the same iteration count and bounds; done here so
    that a solver can be reused (:class:`SolverCache`).

    The entries of a column within one cone share both factors, so the iterations run on
    the largest |entry| of each (column, cone) pair (contiguous runs in CSC order: rows
    sorted, cones are row ranges): the paper's 7 356 entries are 3-4 hundred pairs."""
    n = A.shape[1]
    lengths = np.array([k * (k + 1) // 2 for k in sizes])
    cone_of_row = np.repeat(np.arange(len(sizes)), lengths)
    d, e = np.ones(n), np.ones(len(sizes))
    if A.data.size == 0:
        return d, e[cone_of_row]
    _, cols, _ = A.coo()
    cone = cone_of_row[A.indices]
    new = np.ones(A.data.size, dtype=bool)              # starts of (column, cone) runs
    new[1:] = (cols[1:] != cols[:-1]) | (cone[1:] != cone[:-1])
    starts = np.flatnonzero(new)
    top = np.maximum.reduceat(np.abs(A.data), starts)   # the largest |entry| of each pair
    gcol, gcone = cols[starts], cone[starts]
    col_runs = np.flatnonzero(np.r_[True, gcol[1:] != gcol[:-1]])
    used_cols = gcol[col_runs]
    by_cone = np.argsort(gcone, kind="stable")
    cone_runs = np.flatnonzero(np.r_[True, gcone[by_cone][1:] != gcone[by_cone][:-1]])
    used_cones = gcone[by_cone][cone_runs]
    top_by_cone, gcol_by_cone, gcone_by_cone = top[by_cone], gcol[by_cone], gcone[by_cone]
    lo, hi = bounds
    cmax, rmax = np.ones(n), np.ones(len(sizes))
    for _ in range(iterations):
        cmax[used_cols] = np.maximum.reduceat(top * d[gcol] * e[gcone], col_runs)
        rmax[used_cones] = np.maximum.reduceat(
            top_by_cone * d[gcol_by_cone] * e[gcone_by_cone], cone_runs)
        d = np.minimum(np.maximum(d / np.sqrt(np.maximum(cmax, 1e-300)), lo), hi)
        e = np.minimum(np.maximum(e / np.sqrt(np.maximum(rmax, 1e-300)), lo), hi)
    return d, e[cone_of_row]


class ClarabelBackend:
    """Direct assembly into Clarabel (see the module docstring)."""

    name = "clarabel"

    def __init__(self, settings: dict | None = None,
                 defaults: Mapping = DEFAULTS.clarabel.defaults):
        self.settings = {**defaults, **(settings or {})}
        self._vars: list[tuple[str, object]] = []
        self.nv = 0
        self._psd: list[Aff] = []
        self._objective: Aff | None = None
        self._x: np.ndarray | None = None
        self.solve_time: float | None = None

    # variables: each a (kind, data) record so that value() can read x back ------------------
    def _alloc(self, k: int) -> np.ndarray:
        idx = np.arange(self.nv, self.nv + k)
        self.nv += k
        return idx

    def var(self, shape: tuple[int, int]) -> "_Var":
        r, c = shape
        idx = self._alloc(r * c)
        return _Var(self, "full", (r, c), idx)

    def sym_var(self, n: int) -> "_Var":
        idx = self._alloc(n * (n + 1) // 2)
        return _Var(self, "sym", (n, n), idx)

    def scalar_var(self) -> "_Var":
        return _Var(self, "full", (1, 1), self._alloc(1))

    def expr(self, v: "_Var") -> Aff:
        return v.aff(self.nv)

    def bmat(self, blocks) -> Aff:
        return _bmat([[None if b is None else (self.expr(b) if isinstance(b, _Var) else b)
                       for b in row] for row in blocks], self.nv)

    def trace(self, X) -> Aff:
        X = self.expr(X) if isinstance(X, _Var) else X
        n = X.shape[0]
        rows = np.arange(n) * (n + 1)
        lin = X.lin.mix_rows(np.zeros(n, dtype=np.int64), rows, np.ones(n), 1)
        return Aff(np.array([[np.trace(X.const)]]), lin)

    def psd(self, X, margin: float = 0.0) -> None:
        """X ≽ margin·I (X is symmetrised)."""
        X = self.expr(X) if isinstance(X, _Var) else _as_aff(X, self.nv)
        if margin:
            X = X - margin * np.eye(X.shape[0])
        self._psd.append(X)

    def minimize(self, objective) -> None:
        self._objective = self.expr(objective) if isinstance(objective, _Var) else objective

    def solve(self) -> str:
        q, A, b, sizes = self.conic_data()
        sol = solve_psd_conic(q, A, b, sizes, self.settings, defaults={})
        self._x, self.solve_time = sol.x, sol.time
        return sol.status

    def conic_data(self):
        """(q, A, b, cone sizes) of min q'x s.t. b - A x ∈ PSD × ... (Clarabel's form)."""
        nv = self.nv
        rows, cols, vals, b_parts, sizes = [], [], [], [], []
        off = 0
        for X in self._psd:
            n = X.shape[0]
            W, _ = _svec_map(n)
            Wr, Wc, Wv = W.coo()
            part = X.lin.mix_rows(Wr, Wc, Wv, W.shape[0])
            rows.append(part.rows + off)
            cols.append(part.cols)
            vals.append(-part.vals)
            b_parts.append(W @ X.const.ravel())
            sizes.append(n)
            off += W.shape[0]
        A = CSC.from_coo(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                         (off, nv))
        b = np.concatenate(b_parts)
        q = self._objective.lin.dense_row(nv)
        return q, A, b, sizes

    def value(self, v) -> np.ndarray:
        if isinstance(v, _Var):
            return v.value(self._x)
        return v.const + v.lin.matvec(self._x).reshape(v.shape)


class _Var:
    """A variable of a :class:`ClarabelBackend`: full, symmetric or scalar."""

    __array_ufunc__ = None

    def __init__(self, be: ClarabelBackend, kind: str, shape, idx: np.ndarray):
        self.be, self.kind, self.shape, self.idx = be, kind, shape, idx

    def aff(self, nv: int) -> Aff:
        r, c = self.shape
        if self.kind == "full":
            lin = Coo(np.arange(r * c), self.idx, np.ones(r * c), r * c)
        else:  # symmetric: parameters are the upper triangle, row-major
            iu, ju = np.triu_indices(r)
            rows = np.concatenate([iu * r + ju, (ju * r + iu)[iu != ju]])
            cols = np.concatenate([self.idx, self.idx[iu != ju]])
            lin = Coo(rows, cols, np.ones(len(rows)), r * c)
        return Aff(np.zeros((r, c)), lin)

    def value(self, x: np.ndarray) -> np.ndarray:
        r, c = self.shape
        if self.kind == "full":
            return x[self.idx].reshape(r, c)
        out = np.zeros((r, r))
        iu = np.triu_indices(r)
        out[iu] = x[self.idx]
        return out + np.triu(out, 1).T

    # arithmetic delegates to the affine expression
    def _e(self) -> Aff:
        return self.aff(self.be.nv)

    @property
    def T(self):
        return self._e().T

    def __add__(self, o):
        return self._e() + (o._e() if isinstance(o, _Var) else o)

    __radd__ = __add__

    def __sub__(self, o):
        return self._e() - (o._e() if isinstance(o, _Var) else o)

    def __rsub__(self, o):
        return o - self._e()

    def __neg__(self):
        return -self._e()

    def __mul__(self, o):
        return self._e() * o

    __rmul__ = __mul__

    def __matmul__(self, B):
        return self._e() @ B

    def __rmatmul__(self, A):
        return A @ self._e()


class CvxpyBackend:
    """The same problems in cvxpy (reference formulation; also gives access to SCS)."""

    def __init__(self, solver: str = "CLARABEL", settings: dict | None = None):
        import cvxpy as cp

        self.cp = cp
        self.solver = solver
        self.name = f"cvxpy-{solver.lower()}"
        self.settings = dict(settings or {})
        self._cons: list = []
        self._objective = None
        self.solve_time: float | None = None

    def var(self, shape):
        return self.cp.Variable(shape)

    def sym_var(self, n: int):
        return self.cp.Variable((n, n), symmetric=True)

    def scalar_var(self):
        return self.cp.Variable()

    def bmat(self, blocks):
        cp = self.cp
        rows = [next(b.shape[0] for b in row if b is not None) for row in blocks]
        cols = [next(blocks[i][j].shape[1] for i in range(len(blocks))
                     if blocks[i][j] is not None) for j in range(len(blocks[0]))]
        return cp.bmat([[np.zeros((rows[i], cols[j])) if b is None else b
                         for j, b in enumerate(row)] for i, row in enumerate(blocks)])

    def trace(self, X):
        return self.cp.trace(X)

    def psd(self, X, margin: float = 0.0) -> None:
        X = (X + X.T) / 2
        self._cons.append(X >> margin * np.eye(X.shape[0]))

    def minimize(self, objective) -> None:
        self._objective = objective

    def solve(self) -> str:
        import warnings

        cp = self.cp
        prob = cp.Problem(cp.Minimize(cp.sum(self._objective)), self._cons)
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=self.solver, **self.settings)
        except cp.error.SolverError:
            return "solver_error"
        self.solve_time = time.perf_counter() - t0
        return prob.status

    def value(self, v) -> np.ndarray:
        return np.asarray(v.value, dtype=float)
