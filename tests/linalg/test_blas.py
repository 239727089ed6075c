"""mrdesign.linalg.blas: Clarabel's LAPACK without the scipy.linalg package, and its fallbacks."""

import json
import subprocess
import sys

from tests.support import SPECS


def _fresh(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_synthesis_does_not_import_scipy_linalg():
    """A design's Clarabel solves get scipy's capsule modules loaded on their own (0.12-0.16 s
    less per process than through the scipy.linalg package), and the certificate's small
    Lyapunov solve is numpy's. Fails when any module of the synthesis path (the final
    certificate's moved-inside search included) imports scipy.linalg again, or Clarabel stops
    finding the capsules."""
    res = _fresh(f"""
import json, sys
from mrdesign.design import synthesize
from mrdesign.spec import load_spec
from mrdesign.checks.verify import moved_inside, periodic_lyapunov
from mrdesign.plant.periodic import closed_loop
r = synthesize(load_spec({str(SPECS / "paper.yaml")!r}), iterations=1)
Acl, Bcl = closed_loop(r.plant, r.F, r.L)      # the final certificate's "moved inside" path
moved_inside(r.P, periodic_lyapunov(Acl), r.gamma, Acl, Bcl, r.E1k, r.E2k)
print(json.dumps({{"linalg": "scipy.linalg" in sys.modules,
                  "capsules": [m in sys.modules for m in ("scipy.linalg.cython_lapack",
                                                          "scipy.linalg.cython_blas",
                                                          "scipy.linalg._flapack")],
                  "gamma": r.gamma, "analyses": r.methods["analysis"],
                  "kernel": r.barrier_kernel}}))
""")
    # scipy's f2py LAPACK, loaded on its own too, for the exact norm's QZ (mrdesign.plant.hinf)
    assert res["linalg"] is False
    assert res["capsules"] == [True, True, True]
    assert res["gamma"] > 0 and sum(res["analyses"].values()) >= 2


def test_scipy_linalg_after_the_capsules():
    """scipy.linalg imported afterwards works as usual, and its capsule attributes are the
    modules already loaded (one instance of each extension)."""
    res = _fresh("""
import json, sys
import numpy as np
from mrdesign.linalg.blas import flapack, scipy_lapack, scipy_linalg
scipy_lapack()
first = sys.modules["scipy.linalg.cython_lapack"]
fl = flapack()
sla = scipy_linalg()
from scipy.linalg import lapack
from scipy.linalg import cython_blas
X = sla.solve_discrete_lyapunov(np.array([[0.5, 0.1], [0.0, 0.2]]), np.eye(2))
print(json.dumps({"same": sla.cython_lapack is first
                          and cython_blas is sys.modules["scipy.linalg.cython_blas"]
                          and sla._flapack is fl and lapack.dtrtri is fl.dtrtri,
                  "capi": "dpotrf" in first.__pyx_capi__, "x00": X[0, 0]}))
""")
    assert res["same"] and res["capi"]
    assert abs(res["x00"] - 1.0 / (1 - 0.25) * 1.0) < 0.1       # ~1.35: a real solve


def test_capsules_fall_back_to_the_ordinary_import():
    """When the files cannot be found (another scipy layout), the ordinary import loads them,
    and Clarabel's PSD solve still works."""
    res = _fresh("""
import json, sys, importlib.machinery
import numpy as np
importlib.machinery.EXTENSION_SUFFIXES[:] = [".no-such-suffix"]
from mrdesign.solvers.conic import solve_psd_conic
from mrdesign.linalg.sparse import CSC
sol = solve_psd_conic(np.array([1.0]),
                               CSC.from_coo(np.array([0, 2, 5]), np.zeros(3, int),
                                            -np.ones(3), (6, 1)),
                               -np.array([1.0, 0, 2, 0, 0, 3]), [3], {})
print(json.dumps({"linalg": "scipy.linalg" in sys.modules, "status": sol.status,
                  "x": sol.x[0]}))
""")
    assert res["linalg"] is True and res["status"] == "optimal"
    assert abs(res["x"] - 3.0) < 1e-6


def test_triangular_inverse_by_lapack_and_its_fallback(monkeypatch):
    """The barrier's L⁻¹ (dtrtri per matrix) equals numpy's inverse, keeps the strict upper
    triangle exactly zero, and falls back to numpy's when scipy's LAPACK cannot be loaded."""
    import numpy as np

    from mrdesign.solvers import barrier

    rng = np.random.default_rng(3)
    X = rng.normal(size=(5, 16, 16))
    L = np.linalg.cholesky(X @ np.swapaxes(X, 1, 2) + 16 * np.eye(16))
    Li = barrier._tri_inv(L)
    np.testing.assert_allclose(Li, np.linalg.inv(L), rtol=0, atol=1e-13)
    assert not np.triu(Li, 1).any()
    np.testing.assert_allclose(Li @ L, np.broadcast_to(np.eye(16), L.shape), atol=1e-13)
    singular = L.copy()
    singular[2, 4, 4] = 0.0
    with np.testing.assert_raises(np.linalg.LinAlgError):     # dtrtri's info > 0
        barrier._tri_inv(singular)

    def broken():
        raise ImportError("no scipy")
    monkeypatch.setattr(barrier, "flapack", broken)
    np.testing.assert_allclose(barrier._tri_inv(L), Li, atol=1e-13)
