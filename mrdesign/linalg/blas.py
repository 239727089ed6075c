"""One BLAS thread for mrdesign's small dense algebra.

OpenBLAS's worker threads make these small matrices 5-20x slower (a 78x78 triangular solve:
175 µs with two threads, 78 µs with one), and between calls they spin, taking the CPU from
the thread that works. threadpoolctl limits only the BLAS libraries already loaded, and this
process may hold three OpenBLAS copies, each loaded on first use: numpy's, scipy's
(scipy.linalg) and slycot's (AB13DD, :mod:`mrdesign.plant.hinf`); so they are loaded here first.

scipy's is loaded by :func:`scipy_lapack`: Clarabel's PSD cones take their LAPACK and BLAS
from scipy's two Cython capsule modules, ``scipy.linalg.cython_lapack`` and ``cython_blas``,
which it imports on its first PSD solve. Importing them the usual way runs the whole
``scipy.linalg`` package first (0.12-0.16 s here: the paper's whole run is ~2.9 s); they
need none of it, so they are loaded from their files and entered in ``sys.modules`` under
their own names, where Clarabel's import finds them.
"""

from __future__ import annotations

import functools
import importlib
import importlib.machinery
import importlib.util
import os
import sys
import threading

from threadpoolctl import threadpool_limits

#: the modules that load an OpenBLAS of their own (scipy's: by :func:`scipy_lapack`)
BLAS_MODULES = ("numpy", "slycot")

#: the capsule modules Clarabel imports for its PSD cones (clarabel/src/python/pyblas)
CAPSULE_MODULES = ("scipy.linalg.cython_blas", "scipy.linalg.cython_lapack")

#: scipy's f2py LAPACK wrappers (:func:`flapack`)
FLAPACK = "scipy.linalg._flapack"

_capsule_lock = threading.Lock()


def _load_linalg_extensions(names) -> None:
    """Load the extension modules ``names`` (of scipy.linalg) from their files into
    ``sys.modules`` under their own names, without running the ``scipy.linalg`` package
    (the module docstring); anything unexpected (another scipy layout, a loader error) falls
    back to the ordinary import. Call with ``_capsule_lock`` held."""
    if all(name in sys.modules for name in names):
        return
    if "scipy.linalg" not in sys.modules:
        try:
            spec = importlib.util.find_spec("scipy")
            folder = os.path.join(os.path.dirname(spec.origin), "linalg")
            for name in names:
                if name in sys.modules:
                    continue
                base = name.rsplit(".", 1)[1]
                path = next(p for p in (os.path.join(folder, base + suffix) for suffix in
                                        importlib.machinery.EXTENSION_SUFFIXES)
                            if os.path.isfile(p))
                found = importlib.util.spec_from_file_location(name, path)
                module = importlib.util.module_from_spec(found)
                found.loader.exec_module(module)
                sys.modules[name] = module
            return
        except Exception:            # noqa: BLE001 - StopIteration too: the import below
            pass
    for name in names:
        importlib.import_module(name)


def scipy_lapack() -> None:
    """Make sure scipy's LAPACK and BLAS capsule modules are loaded (and with them scipy's
    OpenBLAS), without importing the ``scipy.linalg`` package when it is not loaded yet (the
    module docstring). Idempotent and thread-safe. After this, ``import scipy.linalg`` (by
    anyone) works as usual; only the attribute ``scipy.linalg.cython_lapack`` then needs
    :func:`scipy_linalg` (or ``from scipy.linalg import cython_lapack``)."""
    with _capsule_lock:
        _load_linalg_extensions(CAPSULE_MODULES)


def flapack():
    """scipy's f2py LAPACK module (``scipy.linalg._flapack``: what ``scipy.linalg.lapack``
    exposes), loaded as :func:`scipy_lapack` loads the capsule modules: 7 ms instead of the
    package's 0.12-0.33 s. For the LAPACK routines numpy's linalg lacks (a triangular
    inverse, the QZ algorithm)."""
    with _capsule_lock:
        _load_linalg_extensions((FLAPACK,))
    return sys.modules[FLAPACK]


def scipy_linalg():
    """``scipy.linalg``, imported, with the capsule modules of :func:`scipy_lapack` (if it
    loaded them first) also reachable as its attributes."""
    import scipy.linalg

    for name in CAPSULE_MODULES + (FLAPACK,):
        if name in sys.modules:
            setattr(scipy.linalg, name.rsplit(".", 1)[1], sys.modules[name])
    return scipy.linalg


def one_blas_thread() -> threadpool_limits:
    """Limit every BLAS library of the process to one thread: until the returned object's
    ``restore_original_limits()``, or for a ``with`` block."""
    for module in BLAS_MODULES:
        importlib.import_module(module)
    scipy_lapack()
    return threadpool_limits(limits=1, user_api="blas")


def blas_threads(settings, blocks: int):
    """The BLAS threads of the structured analysis' Schur complement with ``blocks``
    unknowns per block: ``settings.structured.threads`` (0: the machine's cores) from
    ``settings.structured.threads_from`` unknowns on, else 1 (small blocks are faster on one).
    One by default: with more, the rounding of the factorisation changes with the count,
    and with it the analysis' point on its optimal face and Algorithm 1's path, so a design
    would depend on the machine's cores and on what runs beside it."""
    if blocks < settings.structured.threads_from:
        return 1
    return max(1, settings.structured.threads or os.cpu_count() or 1)


def shared_threads(settings, processes: int):
    """``settings`` for one of ``processes`` designs running side by side: ``structured.threads``
    0 (the machine's cores) becomes the cores shared among them, and ``hsd.threads`` at most
    that share (the compiled analysis' two chains run in turn when the cores are taken)."""

    if processes <= 1:
        return settings
    share = max(1, (os.cpu_count() or 1) // processes)
    return settings.replace(structured={"threads": settings.structured.threads or share}, hsd={"threads": min(settings.hsd.threads, share)})


def chain_threads(settings, M: int, npar: int) -> int:
    """The threads of the compiled analysis' two-chain factorisation of a Schur complement
    of M blocks of ``npar`` unknowns: ``settings.hsd.threads``, at most the machine's cores
    and 2, when its work M·npar³ is at least ``settings.hsd.threads_from`` (below, a thread
    costs about as much as its chain). The result is the same for every count."""
    if M * float(npar) ** 3 < settings.hsd.threads_from:
        return 1
    return max(1, min(settings.hsd.threads, os.cpu_count() or 1, 2))


def single_blas_thread(fn):
    """Decorator: ``fn`` runs under :func:`one_blas_thread` (the file-level entry points of
    :mod:`mrdesign.api`: the bound, the analysis and the simulation outside synthesis)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return fn(*args, **kwargs)
    return wrapper
