"""The retry ladders: one SDP solved with Clarabel options tried in turn until one succeeds.

``Settings.clarabel.remedies`` is the ladder: the dense cyclic LMI fails with Clarabel's
defaults on about one random problem in five (numerical error), badly scaled periodic ones (γ
in the hundreds) now and then; with equilibration off, or more regularisation and iterations,
most of those solve. SCS takes no remedies (its options are not Clarabel's)."""

from __future__ import annotations

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.backends import SolveInfo, make_backend
from mrdesign.solvers.conic import OPTIMAL, OPTIMAL_INACCURATE, solve_psd_conic

def solve_once(be, what: str, allow_inaccurate: bool = False) -> SolveInfo:
    status = be.solve()
    ok = (OPTIMAL, OPTIMAL_INACCURATE) if allow_inaccurate else (OPTIMAL,)
    if status not in ok:
        raise SolverError(what, status)
    return SolveInfo(what, status, be.solve_time)


def solve_explained(build, backend: str, what: str, why_infeasible: str,
                    settings: Settings = DEFAULTS):
    """Build and solve an initial-gain LMI, with what an infeasible status means added to
    the error. An inaccurate solve is accepted (and its status returned): initial gains are
    only Algorithm 1's starting point, and their exact norm is checked before anything
    else. A failed solve (insufficient_progress, numerical_error, ...) is retried with each
    of ``settings.clarabel.remedies``; an infeasible one is not. ``build(be)`` adds the problem to a fresh
    backend and returns what to read back. Returns (backend, handles, info)."""
    first_error = None
    for extra in ({},) if backend == "cvxpy-scs" else settings.clarabel.remedies:
        be = make_backend(backend, extra or None, settings)
        handles = build(be)
        try:
            return be, handles, solve_once(be, what, allow_inaccurate=True)
        except SolverError as exc:
            if exc.status.startswith("infeasible"):
                raise SolverError(exc.what, exc.status, why_infeasible) from None
            first_error = first_error or exc
    raise first_error


def solve_with_remedies(build, backend: str, base: dict, what: str, allow_inaccurate: bool,
                        remedies=None, settings: Settings = DEFAULTS):
    """Build and solve with each settings in ``clarabel.remedies`` (after ``base``) until one is
    optimal; then the first inaccurate result if allowed; otherwise raise the first error.
    ``build(be)`` adds the problem to a fresh backend and returns what to read back."""
    first_error, inaccurate = None, None
    if remedies is None:
        remedies = ({},) if backend == "cvxpy-scs" else settings.clarabel.remedies
    for extra in remedies:
        be = make_backend(backend, {**base, **extra}, settings)
        handles = build(be)
        try:
            info = solve_once(be, what, allow_inaccurate=True)
        except SolverError as exc:
            first_error = first_error or exc
            continue
        if info.status == OPTIMAL:
            return be, handles, info
        inaccurate = inaccurate or (be, handles, info)
    if inaccurate is not None:
        if allow_inaccurate:
            return inaccurate
        raise SolverError(what, inaccurate[2].status)
    raise first_error


def conic_with_remedies(data, base: dict, what: str, allow_inaccurate: bool, remedies=None,
                        settings: Settings = DEFAULTS):
    """:func:`solve_with_remedies` for data already in Clarabel's form: (x, SolveInfo)."""
    q, A, b, sizes = data
    first_error, inaccurate = None, None
    for extra in (remedies or settings.clarabel.remedies):
        sol = solve_psd_conic(q, A, b, sizes, {**base, **extra},
                              defaults=settings.clarabel.defaults)
        if sol.status == OPTIMAL:
            return sol.x, SolveInfo(what, sol.status, sol.time)
        if sol.status == OPTIMAL_INACCURATE:
            inaccurate = inaccurate or (sol.x, SolveInfo(what, sol.status, sol.time))
        else:
            first_error = first_error or SolverError(what, sol.status)
    if inaccurate is not None:
        if allow_inaccurate:
            return inaccurate
        raise SolverError(what, inaccurate[1].status)
    raise first_error


def scalar(be, v) -> float:
    return float(np.asarray(be.value(v)).reshape(-1)[0])
