"""One BLAS thread for mrdesign's small dense algebra.

OpenBLAS's worker threads make these small matrices 5-20x slower (a 78x78 triangular solve:
175 µs with two threads, 78 µs with one), and between calls they spin, taking the CPU from
the thread that works. threadpoolctl limits only the BLAS libraries already loaded, and this
process may hold three OpenBLAS copies, each loaded on first use: numpy's, scipy's
(scipy.linalg) and slycot's (AB13DD, :mod:`mrdesign.lifting`); so they are loaded here first.
"""

from __future__ import annotations

import functools
import importlib

from threadpoolctl import threadpool_limits

#: the modules that load an OpenBLAS of their own
BLAS_MODULES = ("numpy", "scipy.linalg", "slycot")


def one_blas_thread() -> threadpool_limits:
    """Limit every BLAS library of the process to one thread: until the returned object's
    ``restore_original_limits()``, or for a ``with`` block."""
    for module in BLAS_MODULES:
        importlib.import_module(module)
    return threadpool_limits(limits=1, user_api="blas")


def single_blas_thread(fn):
    """Decorator: ``fn`` runs under :func:`one_blas_thread` (the file-level entry points of
    :mod:`mrdesign.api`: the bound, the analysis and the simulation outside synthesis)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return fn(*args, **kwargs)
    return wrapper
