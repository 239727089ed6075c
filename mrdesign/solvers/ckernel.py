"""The optional compiled kernels: Problem 1's barrier method (``_native/_barrier.c``) and the
structured analysis (``_native/_hsd.c``, its Schur complement ``_schur.c``), one shared
library (``mrdesign.solvers._native._lib``), built a second time for x86-64 CPUs with AVX2
and FMA (``_lib_avx2``, loaded on those).

pip builds it with the package when a C compiler is there (an optional extension: without one
the install goes on, and the numpy code runs). The barrier kernel runs
:func:`mrdesign.solvers.barrier._newton`'s algorithm block by block, the analysis kernel
:func:`mrdesign.solvers.hsd.solve` with :mod:`mrdesign.methods.structured`'s Schur complement; the numpy
code stays the reference (the tests compare the two). The analysis kernel factors the Schur
complement's large blocks with scipy's BLAS and LAPACK, whose function pointers it is given
from scipy's Cython capsule modules (:func:`_register_blas`; the library links nothing
itself). A batch the barrier kernel reports
trouble on runs again in numpy; a failed analysis goes to Clarabel, as a failed numpy one
does. ``MRDESIGN_KERNEL=numpy`` in the environment turns both kernels off,
``MRDESIGN_KERNEL=baseline`` loads the baseline build on every CPU (the AVX2 one rounds
differently, and Algorithm 1's path follows the rounding).

The interface is described once, in ``_native/abi.h``, which the C sources include and this
module reads: its version (a build with another is not used), the largest block, and the
order of the analysis kernel's options array. Every option's value comes from
:class:`mrdesign.settings.Settings` (or the call), so no tolerance is written in C.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import re
import sys
import threading
import time

import numpy as np

from mrdesign.linalg.blas import chain_threads
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.solution import (NUMERICAL_ERROR, OPTIMAL, OPTIMAL_INACCURATE,
    UNAVAILABLE, Solution)

#: the environment variable that selects the kernels: ``numpy`` turns the C ones off,
#: ``baseline`` loads the build without AVX2
ENV = "MRDESIGN_KERNEL"

_lock = threading.Lock()
_lib = None
_tried = False


def _x_list(text: str, macro: str) -> tuple[str, ...]:
    """The names of an X-macro list ``#define macro(X) X(a) X(b) ...`` of abi.h."""
    body = re.search(rf"#define {macro}\(X\)((?:[^\n]*\\\n)*[^\n]*)", text).group(1)
    return tuple(re.findall(r"X\((\w+)\)", body))


def _interface(path: str = os.path.join(os.path.dirname(__file__), "_native", "abi.h")):
    """(interface version, largest block, the analysis options' names in order, its status
    codes' names in order, the barrier options' names in order) from abi.h; (None, 0, (), (),
    ()) when the header is missing (then no kernel is used)."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        abi = int(re.search(r"#define MRD_ABI (\d+)", text).group(1))
        block = int(re.search(r"#define MRD_MAX_BLOCK (\d+)", text).group(1))
        return (abi, block, _x_list(text, "MRD_HSD_OPTIONS"),
                _x_list(text, "MRD_HSD_STATUS"), _x_list(text, "MRD_BARRIER_OPTIONS"))
    except (OSError, AttributeError, ValueError):
        return None, 0, (), (), ()


#: the interface version this module calls, the largest block Z_k the kernels take, the
#: order of mrd_analysis_hsd's options, the names of its status codes and the order of
#: mrd_newton_blocks' options (all from _native/abi.h)
ABI, MAX_BLOCK, HSD_OPTIONS, HSD_STATUS, BARRIER_OPTIONS = _interface()


def status_name(code: int) -> str:
    """The name of an analysis kernel's status code (abi.h): "ok", "stalled", ..."""
    return HSD_STATUS[code] if 0 <= code < len(HSD_STATUS) else f"status {code}"

_dp = ctypes.POINTER(ctypes.c_double)
_ip = ctypes.POINTER(ctypes.c_int)
_bp = ctypes.POINTER(ctypes.c_ubyte)


def _open(origin: str, abi: int | None):
    """The library at ``origin`` with its functions typed, or None when it cannot be loaded
    or its interface version is not ``abi`` (a stale build from an older checkout)."""
    try:
        lib = ctypes.CDLL(origin)
        fn = lib.mrd_newton_blocks
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int] * 5 + [_dp, _dp, _dp, _bp, _dp, _dp, ctypes.c_int,
                                            _ip, _ip, _ip]
        lib.mrd_abi.restype = ctypes.c_int
        lib.mrd_abi.argtypes = []
        if abi is None or lib.mrd_abi() != abi:
            return None
        fa = lib.mrd_analysis_hsd
        fa.restype = ctypes.c_int
        fa.argtypes = [ctypes.c_int] * 3 + [_dp, _dp, _dp, ctypes.c_int, _dp, _ip]
        lib.mrd_set_blas.restype = None
        lib.mrd_set_blas.argtypes = [ctypes.POINTER(ctypes.c_void_p)]
        lib.mrd_blas_set.restype = ctypes.c_int
        lib.mrd_blas_set.argtypes = []
        return lib
    except (OSError, AttributeError):
        return None


#: the kernels' builds, the first one this CPU runs is loaded: (module, numpy's names of the
#: CPU features it needs)
BUILDS = (("mrdesign.solvers._native._lib_avx2", ("AVX2", "FMA3")),
          ("mrdesign.solvers._native._lib", ()))


def _cpu_has(features) -> bool:
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:                                   # numpy < 2
        try:
            from numpy.core._multiarray_umath import __cpu_features__
        except ImportError:
            return False
    return all(__cpu_features__.get(f, False) for f in features)


def origin() -> str | None:
    """The path of the build to load (:data:`BUILDS`; the baseline one when
    ``MRDESIGN_KERNEL=baseline``), or None when none is built."""
    baseline = os.environ.get(ENV, "").strip().lower() == "baseline"
    for module, features in BUILDS:
        if features and (baseline or not _cpu_has(features)):
            continue
        try:
            spec = importlib.util.find_spec(module)
        except (ImportError, ValueError):
            continue
        if spec is not None and spec.origin and os.path.isfile(spec.origin):
            return spec.origin
    return None


def _load():
    global _lib, _tried
    with _lock:
        if not _tried:
            _tried = True
            path = origin()
            _lib = None if path is None else _open(path, ABI)
    return _lib


#: the routines :func:`_register_blas` takes from scipy's Cython capsule modules, in
#: _native/_chains.c's order: double precision, then single
_BLAS_ROUTINES = tuple((mod, p + fn) for p in "ds" for mod, fn in (
    ("cython_blas", "gemm"), ("cython_blas", "syrk"), ("cython_blas", "trsm"),
    ("cython_lapack", "potrf"), ("cython_blas", "gemv"), ("cython_blas", "trsv")))
_blas_tried = False


def _capsule_pointer(capsule) -> int:
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype = ctypes.c_char_p
    get_name.argtypes = [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype = ctypes.c_void_p
    get_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return get_pointer(capsule, get_name(capsule))


def _set_blas(lib, ptrs=None) -> None:
    """Register ``ptrs`` (_BLAS_ROUTINES' addresses) with the kernel, or clear them."""
    arr = (ctypes.c_void_p * len(_BLAS_ROUTINES))(*(ptrs or ()))
    lib.mrd_set_blas(arr)


def _register_blas(lib) -> bool:
    """Give the analysis kernel scipy's BLAS and LAPACK (dgemm, dsyrk, dtrsm, dgemv, dtrsv,
    dpotrf and their single-precision twins from ``scipy.linalg.cython_blas`` /
    ``cython_lapack``, loaded by :func:`mrdesign.linalg.blas.scipy_lapack` without the
    scipy.linalg package), for the block Cholesky and the block solves of large Schur
    complements (_native/_chains.c: blocks of ``settings.hsd.blas_from`` unknowns or more). Once
    per process; False (the kernel's own loops) if anything is missing."""
    global _blas_tried
    with _lock:
        if not _blas_tried:
            _blas_tried = True
            try:
                from mrdesign.linalg.blas import scipy_lapack

                scipy_lapack()
                capi = {mod: sys.modules["scipy.linalg." + mod].__pyx_capi__
                        for mod, _ in _BLAS_ROUTINES}
                ptrs = [_capsule_pointer(capi[mod][fn]) for mod, fn in _BLAS_ROUTINES]
                _set_blas(lib, ptrs)
            except Exception:  # noqa: BLE001 - any layout surprise: the kernel's own loops
                _set_blas(lib)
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
        _set_blas(lib)
    return False


def available() -> bool:
    """Whether the compiled kernels are built and not turned off by ``MRDESIGN_KERNEL``."""
    if os.environ.get(ENV, "").strip().lower() == "numpy":
        return False
    return _load() is not None


def name() -> str:
    """"c" or "numpy": the kernel Problem 1's barrier runs on in this process."""
    return "c" if available() else "numpy"


def barrier_options(settings: Settings = DEFAULTS) -> dict:
    """The values of mrd_newton_blocks' options by name (their order is abi.h's): the
    ``barrier`` group of ``settings``."""
    b = settings.barrier
    return {"tol": b.tol, "centred": b.centred, "growth": b.t_growth,
            "max_steps": b.max_steps, "line_steps": b.line_steps, "step_cap": b.step_cap,
            "t_floor": b.t_floor, "halvings": b.halvings}


def newton_blocks(S0, a, b, gsl: slice, eff, x, settings: Settings = DEFAULTS) -> Solution:
    """The barrier method on every block (barrier._newton's problem, unpacked; its options
    from ``settings.barrier``): a :class:`Solution` with the blocks' points ``x``, the most
    Newton steps and ``info["finished"]``, which blocks reached the tolerance; status
    ``unavailable`` without the kernel, ``numerical_error`` when it reported trouble on any
    block."""
    lib = _load() if available() else None
    if lib is None:
        return Solution(UNAVAILABLE)
    nb, n, s = a.shape
    S0 = np.ascontiguousarray(S0, dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    e = np.ascontiguousarray(eff, dtype=np.uint8)
    out = np.array(x, dtype=float, order="C", copy=True)
    steps = np.zeros(nb, dtype=np.intc)
    finished = np.zeros(nb, dtype=np.intc)
    status = np.zeros(nb, dtype=np.intc)
    values = barrier_options(settings)
    opt = np.array([float(values[name]) for name in BARRIER_OPTIONS])
    max_steps = settings.barrier.max_steps
    t0 = time.perf_counter()
    bad = lib.mrd_newton_blocks(
        nb, n, s, gsl.start, gsl.stop, S0.ctypes.data_as(_dp), a.ctypes.data_as(_dp),
        b.ctypes.data_as(_dp), e.ctypes.data_as(_bp), out.ctypes.data_as(_dp),
        opt.ctypes.data_as(_dp), len(opt), steps.ctypes.data_as(_ip),
        finished.ctypes.data_as(_ip), status.ctypes.data_as(_ip))
    elapsed = time.perf_counter() - t0
    if bad:
        return Solution(NUMERICAL_ERROR, time=elapsed)
    done = finished.astype(bool)
    return Solution(OPTIMAL if done.all() else OPTIMAL_INACCURATE, out,
                    iterations=int(steps.max()) if done.all() else int(max_steps),
                    time=elapsed, info={"finished": done})


def hsd_options(refine: int, ridge: float, centre: int, settings: Settings = DEFAULTS,
                M: int = 0, npar: int = 0) -> dict:
    """The values of mrd_analysis_hsd's options by name (their order is abi.h's), for a
    Schur complement of M blocks of ``npar`` unknowns."""
    r1, r2, r3 = settings.structured.c_ridges
    return {"reltol": settings.hsd.reltol, "reltol_ok": settings.hsd.reltol_ok,
            "ptol": settings.hsd.ptol, "dtol": settings.hsd.dtol, "refine": refine,
            "ridge": ridge, "centre": centre, "inftol": settings.hsd.inftol,
            "max_iter": settings.hsd.max_iter, "stall": settings.hsd.stall,
            "stall_from": settings.hsd.stall_from, "step": settings.hsd.step,
            "expon": settings.hsd.expon, "blas_from": settings.hsd.blas_from,
            "ridge_1": r1, "ridge_2": r2, "ridge_3": r3, "dtol_ok": settings.hsd.dtol_ok,
            "threads": chain_threads(settings, M, npar), "stall_ok": settings.hsd.stall_ok,
            "single_from": settings.hsd.single_from, "single_steps": settings.hsd.single_steps,
            "single_rtol": settings.hsd.single_rtol, "start_shift": settings.hsd.start_shift}


def analysis_hsd(W: np.ndarray, C: np.ndarray, refine: int, ridge: float = 1e-12,
                 centre: int = 0, settings: Settings = DEFAULTS) -> Solution:
    """The structured analysis' HSD solve (:func:`mrdesign.methods.structured.analysis`) in C,
    for W = [Acl_k Bcl_k] (M, N, s) and the constant blocks C (M, s, s): a
    :class:`Solution` with the point y and its iterations. Stopping as
    :func:`mrdesign.solvers.hsd.solve` (the ``hsd_*`` fields of ``settings``); when the
    method fails or stops before, its last point within ``hsd.reltol_ok`` if there was one.
    ``refine``: steps of iterative refinement of each Schur-complement solve against H
    applied exactly; ``ridge``: the first Tikhonov term on the Jacobi-scaled Schur
    complement's diagonal (``settings.structured.c_ridges`` follow if its factorisation fails);
    ``centre``: pure centring steps after the stopping rule is met, the point returned after
    them (_native/_hsd.c). Status ``unavailable`` without the kernel; otherwise ``optimal``
    or the kernel's own status name (abi.h: ``stalled``, ``max_iterations``, ...), with
    ``info["code"]``."""
    lib = _load() if available() else None
    if lib is None:
        return Solution(UNAVAILABLE)
    M, N, s = W.shape
    if N * (N + 1) // 2 >= settings.hsd.blas_from:
        _register_blas(lib)
    values = hsd_options(refine, ridge, centre, settings, M, N * (N + 1) // 2)
    opt = np.array([float(values[name]) for name in HSD_OPTIONS])
    W = np.ascontiguousarray(W, dtype=float)
    C = np.ascontiguousarray(C, dtype=float)
    y = np.zeros(M * (N * (N + 1) // 2) + 1)
    its = ctypes.c_int(0)
    t0 = time.perf_counter()
    code = lib.mrd_analysis_hsd(M, N, s, W.ctypes.data_as(_dp), C.ctypes.data_as(_dp),
                                opt.ctypes.data_as(_dp), len(opt), y.ctypes.data_as(_dp),
                                ctypes.byref(its))
    elapsed = time.perf_counter() - t0
    if code == 0 and not np.all(np.isfinite(y)):
        return Solution(NUMERICAL_ERROR, iterations=int(its.value), time=elapsed,
                        info={"code": code})
    if code != 0:
        return Solution(status_name(code), time=elapsed,
                        info={"code": code})
    return Solution(OPTIMAL, y, iterations=int(its.value), time=elapsed, info={"code": code})
