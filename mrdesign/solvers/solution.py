"""What every solver of :mod:`mrdesign.solvers` returns, and its statuses.

A solve that ends with a point returns a :class:`Solution`, whose ``status`` says how good the
point is (``optimal``, or ``optimal_inaccurate``: the solver's own tolerance was not met but
its point is returned); a solve that ends without one raises
:class:`mrdesign.errors.SolverError` with the status that says why. The statuses are data:
the callers report them, never use an inaccurate point silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

#: the point meets the solver's tolerances
OPTIMAL = "optimal"
#: a point is returned short of the solver's tolerances (Clarabel's AlmostSolved; the HSD
#: method's last point within its looser tolerances)
OPTIMAL_INACCURATE = "optimal_inaccurate"
#: the statuses that come with a point
WITH_POINT = (OPTIMAL, OPTIMAL_INACCURATE)
#: failures shared by the solvers here
INFEASIBLE = "infeasible"
UNBOUNDED = "unbounded"
MAX_ITERATIONS = "max_iterations"
STALLED = "stalled"
NUMERICAL_ERROR = "numerical_error"
#: the barrier method's start (the old gains) is not strictly feasible
INFEASIBLE_START = "infeasible_start"
#: the compiled kernel is not built, or refuses this size
UNAVAILABLE = "unavailable"


@dataclass(frozen=True)
class Solution:
    """One solve's outcome: ``status``; the primal point ``x`` (None without one); the dual
    ``y`` where the solver gives it; ``iterations``; wall-clock ``time`` in seconds; and
    solver-specific details in ``info`` (e.g. ``{"finished": ...}`` per block)."""

    status: str
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    iterations: int | None = None
    time: float = 0.0
    info: Mapping[str, Any] = field(default_factory=dict)

    @property
    def has_point(self) -> bool:
        """A point was returned (optimal or inaccurate) and it is finite."""
        return (self.status in WITH_POINT and self.x is not None
                and bool(np.all(np.isfinite(self.x))))
