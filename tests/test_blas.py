"""mrdesign.blas: Clarabel's LAPACK without the scipy.linalg package, and its fallbacks."""

import json
import subprocess
import sys

from .conftest import SPECS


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
from mrdesign.analysis import moved_inside, periodic_lyapunov
from mrdesign.periodic import closed_loop
r = synthesize(load_spec({str(SPECS / "paper.yaml")!r}), iterations=1)
Acl, Bcl = closed_loop(r.plant, r.F, r.L)      # the final certificate's "moved inside" path
moved_inside(r.P, periodic_lyapunov(Acl), r.gamma, Acl, Bcl, r.E1k, r.E2k)
print(json.dumps({{"linalg": "scipy.linalg" in sys.modules,
                  "capsules": [m in sys.modules for m in ("scipy.linalg.cython_lapack",
                                                          "scipy.linalg.cython_blas")],
                  "gamma": r.gamma, "analyses": r.methods["analysis"]}}))
""")
    assert res["linalg"] is False and res["capsules"] == [True, True]
    assert res["gamma"] > 0 and sum(res["analyses"].values()) >= 2


def test_scipy_linalg_after_the_capsules():
    """scipy.linalg imported afterwards works as usual, and its capsule attributes are the
    modules already loaded (one instance of each extension)."""
    res = _fresh("""
import json, sys
import numpy as np
from mrdesign.blas import scipy_lapack, scipy_linalg
scipy_lapack()
first = sys.modules["scipy.linalg.cython_lapack"]
sla = scipy_linalg()
from scipy.linalg import cython_blas
X = sla.solve_discrete_lyapunov(np.array([[0.5, 0.1], [0.0, 0.2]]), np.eye(2))
print(json.dumps({"same": sla.cython_lapack is first
                          and cython_blas is sys.modules["scipy.linalg.cython_blas"],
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
from mrdesign.conic import solve_psd_conic
from mrdesign.sparse import CSC
status, x, _ = solve_psd_conic(np.array([1.0]),
                               CSC.from_coo(np.array([0, 2, 5]), np.zeros(3, int),
                                            -np.ones(3), (6, 1)),
                               -np.array([1.0, 0, 2, 0, 0, 3]), [3], {})
print(json.dumps({"linalg": "scipy.linalg" in sys.modules, "status": status, "x": x[0]}))
""")
    assert res["linalg"] is True and res["status"] == "optimal"
    assert abs(res["x"] - 3.0) < 1e-6
