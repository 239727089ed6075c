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

import numpy as np
import scipy.sparse as sp

OPTIMAL, OPTIMAL_INACCURATE = "optimal", "optimal_inaccurate"

_CLARABEL_STATUS = {
    "Solved": OPTIMAL, "AlmostSolved": OPTIMAL_INACCURATE,
    "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded", "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "max_iterations", "MaxTime": "time_limit",
    "NumericalError": "numerical_error", "InsufficientProgress": "insufficient_progress",
}


class Aff:
    """An affine matrix expression ``const + reshape(lin @ x)`` (row-major vec) of shape (r, c)."""

    __array_ufunc__ = None  # ndarray @ Aff, ndarray * Aff defer to Aff's reflected operators

    def __init__(self, const: np.ndarray, lin: sp.csr_matrix):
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
        return Aff(self.const.T.copy(), self.lin[perm])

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
            return Aff(self.const * other, self.lin * other)
        other = np.asarray(other, dtype=float)
        if self.shape == (1, 1):  # scalar expression times a matrix
            lin = sp.csr_matrix(other.reshape(-1, 1)) @ self.lin
            return Aff(self.const[0, 0] * other, sp.csr_matrix(lin))
        raise TypeError("Aff * matrix is defined for scalar expressions only")

    __rmul__ = __mul__

    def __matmul__(self, B):
        if isinstance(B, (Aff, _Var)):
            raise TypeError("the product of two affine expressions is not affine")
        B = np.asarray(B, dtype=float)
        r, _ = self.shape
        lin = sp.kron(sp.identity(r, format="csr"), sp.csr_matrix(B.T), format="csr") @ self.lin
        return Aff(self.const @ B, lin)

    def __rmatmul__(self, A):
        A = np.asarray(A, dtype=float)
        _, c = self.shape
        lin = sp.kron(sp.csr_matrix(A), sp.identity(c, format="csr"), format="csr") @ self.lin
        return Aff(A @ self.const, lin)


def _as_aff(x, nv: int, shape=None) -> Aff:
    if isinstance(x, Aff):
        return x
    if x is None:
        x = np.zeros(shape)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return Aff(x, sp.csr_matrix((x.size, nv)))


def _bmat(blocks, nv: int) -> Aff:
    rows = [next(b.shape[0] for b in row if b is not None) for row in blocks]
    cols = [next(blocks[i][j].shape[1] for i in range(len(blocks)) if blocks[i][j] is not None)
            for j in range(len(blocks[0]))]
    R, C = sum(rows), sum(cols)
    const = np.zeros((R, C))
    lins, idx = [], []
    r0 = 0
    for i, row in enumerate(blocks):
        c0 = 0
        for j, b in enumerate(row):
            if b is not None:
                a = _as_aff(b, nv)
                const[r0:r0 + rows[i], c0:c0 + cols[j]] = a.const
                if a.lin.nnz:
                    lins.append(a.lin)
                    idx.append(((r0 + np.arange(rows[i]))[:, None] * C
                                + (c0 + np.arange(cols[j]))[None, :]).ravel())
            c0 += cols[j]
        r0 += rows[i]
    if lins:
        stacked = sp.vstack(lins, format="coo")
        target = np.concatenate(idx)[stacked.row]
        lin = sp.csr_matrix((stacked.data, (target, stacked.col)), shape=(R * C, nv))
    else:
        lin = sp.csr_matrix((R * C, nv))
    return Aff(const, lin)


def _svec_map(n: int) -> tuple[sp.csr_matrix, np.ndarray]:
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
    return sp.csr_matrix((vals, (rows, cols)), shape=(len(k), n * n)), np.stack([i, j])


def solve_psd_conic(q: np.ndarray, A: sp.csc_matrix, b: np.ndarray, sizes, settings: dict):
    """Clarabel on min q'x s.t. b - A x ∈ PSD(sizes[0]) × PSD(sizes[1]) × ... (svec form);
    returns (status, x or None, solve time). ``settings`` extend :attr:`ClarabelBackend.DEFAULTS`."""
    import clarabel

    nv = q.size
    # one canonical sparse structure (no explicit zeros, sorted indices): Clarabel's path
    # depends on the pattern, so equal data assembled two ways must give equal matrices
    A = sp.csc_matrix(A)
    A.sum_duplicates()
    A.eliminate_zeros()
    A.sort_indices()
    cones = [clarabel.PSDTriangleConeT(n) for n in sizes]
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    for key, val in {**ClarabelBackend.DEFAULTS, **settings}.items():
        setattr(opts, key, val)
    t0 = time.perf_counter()
    solver = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), q, A, b, cones, opts)
    sol = solver.solve()
    elapsed = time.perf_counter() - t0
    status = _CLARABEL_STATUS.get(str(sol.status).split(".")[-1], str(sol.status))
    x = np.asarray(sol.x) if status in (OPTIMAL, OPTIMAL_INACCURATE) else None
    return status, x, elapsed


class ClarabelBackend:
    """Direct assembly into Clarabel (see the module docstring)."""

    name = "clarabel"

    #: Clarabel settings applied to every solve: one thread is 2.5x faster than Clarabel's
    #: default thread pool on these small problems (measured on the paper's example); no
    #: presolve, which only drops constraints with an infinite bound (these problems have
    #: none; the solutions are bit-identical) and took 0.8 ms of each paper analysis, 110 ms
    #: of each m60-n6 one
    DEFAULTS = {"max_threads": 1, "presolve_enable": False}

    def __init__(self, settings: dict | None = None):
        self.settings = {**self.DEFAULTS, **(settings or {})}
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
        lin = sp.csr_matrix(X.lin[rows].sum(axis=0))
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
        status, self._x, self.solve_time = solve_psd_conic(q, A, b, sizes, self.settings)
        return status

    def conic_data(self):
        """(q, A, b, cone sizes) of min q'x s.t. b - A x ∈ PSD × ... (Clarabel's form)."""
        nv = self.nv
        A_parts, b_parts, sizes = [], [], []
        for X in self._psd:
            n = X.shape[0]
            W, _ = _svec_map(n)
            lin = X.lin if X.lin.shape[1] == nv else sp.csr_matrix(
                (X.lin.data, X.lin.indices, X.lin.indptr), shape=(X.lin.shape[0], nv))
            A_parts.append(-(W @ lin))
            b_parts.append(W @ X.const.ravel())
            sizes.append(n)
        A = sp.vstack(A_parts, format="csc")
        b = np.concatenate(b_parts)
        obj = self._objective
        q = np.asarray(obj.lin.todense()).ravel()
        if q.size < nv:
            q = np.concatenate([q, np.zeros(nv - q.size)])
        return q, A, b, sizes

    def value(self, v) -> np.ndarray:
        if isinstance(v, _Var):
            return v.value(self._x)
        return v.const + (v.lin @ self._x[:v.lin.shape[1]]).reshape(v.shape)


class _Var:
    """A variable of a :class:`ClarabelBackend`: full, symmetric or scalar."""

    __array_ufunc__ = None

    def __init__(self, be: ClarabelBackend, kind: str, shape, idx: np.ndarray):
        self.be, self.kind, self.shape, self.idx = be, kind, shape, idx

    def aff(self, nv: int) -> Aff:
        r, c = self.shape
        if self.kind == "full":
            lin = sp.csr_matrix((np.ones(r * c), (np.arange(r * c), self.idx)), shape=(r * c, nv))
        else:  # symmetric: parameters are the upper triangle, row-major
            iu, ju = np.triu_indices(r)
            rows = np.concatenate([iu * r + ju, (ju * r + iu)[iu != ju]])
            cols = np.concatenate([self.idx, self.idx[iu != ju]])
            lin = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(r * c, nv))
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
