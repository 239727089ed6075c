"""The optional compiled kernels: Problem 1's barrier method (``mrdesign/_barrier.c``) and the
structured analysis (``mrdesign/_hsd.c``), one shared library (``mrdesign._barrier``).

pip builds it with the package when a C compiler is there (an optional extension: without one
the install goes on, and the numpy code runs). The barrier kernel runs
:func:`mrdesign.solvers.barrier._newton`'s algorithm block by block, the analysis kernel
:func:`mrdesign.solvers.hsd.solve` with :mod:`mrdesign.solvers.ipm`'s Schur complement; the numpy
code stays the reference (the tests compare the two). The analysis kernel factors the Schur
complement's large blocks with scipy's BLAS and LAPACK, whose function pointers it is given
from scipy's Cython capsule modules (:func:`_register_blas`; the library links nothing
itself). A batch the barrier kernel reports
trouble on runs again in numpy; a failed analysis goes to Clarabel, as a failed numpy one
does. ``MRDESIGN_KERNEL=numpy`` in the environment turns both kernels off.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import sys
import threading

import numpy as np

#: the environment variable that selects the kernels: ``numpy`` turns the C ones off
ENV = "MRDESIGN_KERNEL"

_lock = threading.Lock()
_lib = None
_tried = False
#: the status code of the last :func:`analysis_hsd` call (mrdesign/_hsd.c's enum: 0 solved,
#: 3 singular Schur complement, 6 stalled, 8 out of iterations, ...), for error messages
last_status = None

#: the interface version this module calls (mrdesign/_hsd.c's mrd_abi); another build is
#: not used (the numpy methods run instead)
ABI = 2

#: blocks of the analysis kernel's Schur complement from this size on are factored with
#: scipy's BLAS when it is registered (mrdesign/_hsd.c's BLAS_FROM)
BLAS_FROM = 28

_dp = ctypes.POINTER(ctypes.c_double)
_ip = ctypes.POINTER(ctypes.c_int)
_bp = ctypes.POINTER(ctypes.c_ubyte)


def _load():
    global _lib, _tried
    with _lock:
        if not _tried:
            _tried = True
            try:
                spec = importlib.util.find_spec("mrdesign.solvers._native._lib")
                if spec is not None and spec.origin and os.path.isfile(spec.origin):
                    lib = ctypes.CDLL(spec.origin)
                    fn = lib.mrd_newton_blocks
                    fn.restype = ctypes.c_int
                    fn.argtypes = [ctypes.c_int] * 5 + [_dp, _dp, _dp, _bp, _dp] + \
                        [ctypes.c_double] * 3 + [ctypes.c_int, _ip, _ip, _ip]
                    lib.mrd_abi.restype = ctypes.c_int
                    lib.mrd_abi.argtypes = []
                    if lib.mrd_abi() != ABI:
                        raise ValueError("a stale build of the kernel")
                    fa = lib.mrd_analysis_hsd
                    fa.restype = ctypes.c_int
                    fa.argtypes = [ctypes.c_int] * 3 + [_dp, _dp] + [ctypes.c_double] * 4 + \
                        [ctypes.c_int, ctypes.c_double, ctypes.c_int, _dp, _ip]
                    lib.mrd_set_blas.restype = None
                    lib.mrd_set_blas.argtypes = [ctypes.c_void_p] * 6
                    lib.mrd_blas_set.restype = ctypes.c_int
                    lib.mrd_blas_set.argtypes = []
                    _lib = lib
            except (OSError, AttributeError, ImportError, ValueError):
                _lib = None
    return _lib


#: the routines :func:`_register_blas` takes from scipy's Cython capsule modules
_BLAS_ROUTINES = (("cython_blas", "dgemm"), ("cython_blas", "dsyrk"), ("cython_blas", "dtrsm"),
                  ("cython_lapack", "dpotrf"), ("cython_blas", "dgemv"),
                  ("cython_blas", "dtrsv"))
_blas_tried = False


def _capsule_pointer(capsule) -> int:
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype = ctypes.c_char_p
    get_name.argtypes = [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype = ctypes.c_void_p
    get_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return get_pointer(capsule, get_name(capsule))


def _register_blas(lib) -> bool:
    """Give the analysis kernel scipy's BLAS and LAPACK (dgemm, dsyrk, dtrsm, dgemv, dtrsv,
    dpotrf from ``scipy.linalg.cython_blas`` / ``cython_lapack``, loaded by
    :func:`mrdesign.solvers.blas.scipy_lapack` without the scipy.linalg package), for the block
    Cholesky and the block solves of large Schur complements (mrdesign/_hsd.c: blocks of
    28 unknowns or more, N >= 7). Once per process; False (the kernel's own loops) if
    anything is missing."""
    global _blas_tried
    with _lock:
        if not _blas_tried:
            _blas_tried = True
            try:
                from mrdesign.solvers.blas import scipy_lapack

                scipy_lapack()
                ptrs = [_capsule_pointer(sys.modules["scipy.linalg." + mod].__pyx_capi__[fn])
                        for mod, fn in _BLAS_ROUTINES]
                if all(ptrs):
                    lib.mrd_set_blas(*ptrs)
            except Exception:  # noqa: BLE001 - any layout surprise: the kernel's own loops
                lib.mrd_set_blas(None, None, None, None, None, None)
        return bool(lib.mrd_blas_set())


def use_blas(on: bool = True) -> bool:
    """Let the analysis kernel use scipy's BLAS for large Schur-complement blocks (the
    default, :func:`_register_blas`) or, with ``on=False``, only its own loops (for tests
    and comparisons). Whether it now uses BLAS."""
    global _blas_tried
    lib = _load()
    if lib is None:
        return False
    if on:
        with _lock:
            _blas_tried = False
        return _register_blas(lib)
    with _lock:
        _blas_tried = True
        lib.mrd_set_blas(None, None, None, None, None, None)
    return False


def available() -> bool:
    """Whether the compiled kernels are built and not turned off by ``MRDESIGN_KERNEL``."""
    if os.environ.get(ENV, "").strip().lower() == "numpy":
        return False
    return _load() is not None


def name() -> str:
    """"c" or "numpy": the kernel Problem 1's barrier runs on in this process."""
    return "c" if available() else "numpy"


def newton_blocks(S0, a, b, gsl: slice, eff, x, tol: float, centred: float, growth: float,
                  max_steps: int):
    """The barrier method on every block (barrier._newton's arguments, unpacked): (x, steps,
    finished), or None when the kernel is not available or reported trouble on any block."""
    lib = _load() if available() else None
    if lib is None:
        return None
    nb, n, s = a.shape
    S0 = np.ascontiguousarray(S0, dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    e = np.ascontiguousarray(eff, dtype=np.uint8)
    out = np.array(x, dtype=float, order="C", copy=True)
    steps = np.zeros(nb, dtype=np.intc)
    finished = np.zeros(nb, dtype=np.intc)
    status = np.zeros(nb, dtype=np.intc)
    bad = lib.mrd_newton_blocks(
        nb, n, s, gsl.start, gsl.stop, S0.ctypes.data_as(_dp), a.ctypes.data_as(_dp),
        b.ctypes.data_as(_dp), e.ctypes.data_as(_bp), out.ctypes.data_as(_dp), tol, centred,
        growth, int(max_steps), steps.ctypes.data_as(_ip), finished.ctypes.data_as(_ip),
        status.ctypes.data_as(_ip))
    if bad:
        return None
    done = finished.astype(bool)
    return out, int(steps.max()) if done.all() else int(max_steps), done


def analysis_hsd(W: np.ndarray, C: np.ndarray, reltol: float, reltol_ok: float, ptol: float,
                 dtol: float, refine: int, ridge: float = 1e-12, centre: int = 0):
    """The structured analysis' HSD solve (:func:`mrdesign.solvers.ipm.analysis`) in C:
    (y, iterations) for W = [Acl_k Bcl_k] (M, N, s) and the constant blocks C (M, s, s).
    Stopping as :func:`mrdesign.solvers.hsd.solve` at the relative gap ``reltol`` with the primal and
    dual residuals ``ptol``, ``dtol``; when the method fails or stops before, its last point
    within ``reltol_ok`` if there was one. ``refine``: steps of iterative refinement of each
    Schur-complement solve against H applied exactly; ``ridge``: the first Tikhonov term on
    the Jacobi-scaled Schur complement's diagonal (larger ones follow if its factorisation
    fails); ``centre``: pure centring steps after the stopping rule is met, the point
    returned after them (mrdesign/_hsd.c). None when the kernel is not available
    or there is no such point (``last_status`` then says why: mrdesign/_hsd.c's codes)."""
    lib = _load() if available() else None
    if lib is None:
        return None
    M, N, s = W.shape
    if N * (N + 1) // 2 >= BLAS_FROM:
        _register_blas(lib)
    W = np.ascontiguousarray(W, dtype=float)
    C = np.ascontiguousarray(C, dtype=float)
    y = np.zeros(M * (N * (N + 1) // 2) + 1)
    its = ctypes.c_int(0)
    status = lib.mrd_analysis_hsd(M, N, s, W.ctypes.data_as(_dp), C.ctypes.data_as(_dp),
                                  reltol, reltol_ok, ptol, dtol, int(refine), float(ridge),
                                  int(centre), y.ctypes.data_as(_dp),
                                  ctypes.byref(its))
    global last_status
    last_status = status
    if status != 0 or not np.all(np.isfinite(y)):
        return None
    return y, int(its.value)
