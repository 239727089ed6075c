"""Backends by name and what a solve reports."""

from __future__ import annotations

from dataclasses import dataclass

from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.conic import ClarabelBackend, CvxpyBackend

#: backends by name: Clarabel with the analysis and Problem 1 LMIs assembled in numpy
#: ("clarabel"), the same through the expression layer of mrdesign.solvers.conic ("clarabel-expr",
#: the reference the numpy assembly is tested against), and cvxpy with Clarabel or SCS
BACKENDS = ("clarabel", "clarabel-expr", "cvxpy-clarabel", "cvxpy-scs")


def backend_for_solver(solver: str) -> str:
    """The backend of a spec's ``design.solver``: CLARABEL → direct Clarabel, SCS → cvxpy."""
    return {"CLARABEL": "clarabel", "SCS": "cvxpy-scs"}[solver.upper()]


#: the backends given ``Settings.clarabel.analysis_options`` (Clarabel's own options)
CLARABEL_BACKENDS = ("clarabel", "clarabel-expr", "cvxpy-clarabel")


def make_backend(backend: str = "clarabel", options: dict | None = None,
                 settings: Settings = DEFAULTS):
    """A fresh backend by name with these solver ``options`` (Clarabel's or SCS's) on top of
    its defaults from ``settings``."""
    if backend in ("clarabel", "clarabel-expr"):
        return ClarabelBackend(options, settings.clarabel.defaults)
    if backend == "cvxpy-clarabel":
        return CvxpyBackend("CLARABEL", options)
    if backend == "cvxpy-scs":
        return CvxpyBackend("SCS", {**settings.clarabel.scs_options, **(options or {})})
    raise ValueError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")


@dataclass(frozen=True)
class SolveInfo:
    """What the solver said about one SDP."""

    what: str
    status: str
    solve_time: float | None
    #: "clarabel", "barrier" (mrdesign.solvers.barrier), "structured" (mrdesign.methods.structured) or
    #: "clarabel after structured" (the structured method failed, Clarabel solved it)
    method: str = "clarabel"
