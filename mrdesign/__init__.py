"""mrdesign: observer-based controllers for multi-rate systems (Okajima, Arinaga & Hayashida 2023).

The Python API (numpydoc-documented, in :mod:`mrdesign.api`)::

    from mrdesign import load_spec, synthesize, analyze, simulate
    spec = load_spec("specs/paper.yaml")
    result = synthesize(spec, iterations=10)      # DesignResult: gamma, F, L, verification
    report = analyze(result)                      # AnalysisReport: ok, lifted_hinf_norm, ...
    trace = simulate(result, seed=1)              # Trace: x, xhat, u, y, z, gsim
"""

from __future__ import annotations

from mrdesign.version import __version__

from mrdesign.errors import DesignError, MrDesignError, ResultFileError, SolverError, SpecError  # noqa: E402
from mrdesign.spec import Spec, load_spec, spec_from_text  # noqa: E402

_LAZY = {"synthesize", "synthesize_with_bound", "analyze", "simulate", "spec_from_statespace",
         "rate_study"}


def __getattr__(name: str):
    # the solver stack (cvxpy, clarabel, scipy) is imported on first use only, so
    # `import mrdesign` and `mrdesign --help` stay fast
    if name == "rate_study":
        from mrdesign import ratestudy

        return ratestudy.rate_study
    if name in _LAZY:
        from mrdesign import api

        return getattr(api, name)
    raise AttributeError(f"module 'mrdesign' has no attribute {name!r}")


__all__ = ["__version__", "DesignError", "MrDesignError", "ResultFileError", "SolverError",
           "Spec", "SpecError", "analyze", "load_spec", "rate_study", "simulate",
           "spec_from_statespace",
           "spec_from_text", "synthesize", "synthesize_with_bound"]
