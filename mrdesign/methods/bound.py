"""How the optimality bound's SDP (docs/method.md §10, :mod:`mrdesign.lmi.bound`) is solved:
in balanced plant coordinates, with the margins of ``settings.bound.margins`` in turn while the
SDP solves but its recovered controller misses γ*, each with the remedies of
``settings.bound.remedies``; the controller recovered and checked by the lifted norm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.lmi.blocks import sym
from mrdesign.lmi.bound import BoundLMI, Controller
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import DesignPlant, monodromy, spectral_radius
from mrdesign.plant.scaling import plant_scaling, scale_plant
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.backends import CLARABEL_BACKENDS, SolveInfo
from mrdesign.solvers.ladder import scalar, solve_with_remedies


@dataclass(frozen=True)
class BoundResult:
    gamma: float                 # γ* of the SDP
    direct: bool                 # controllers with a direct term allowed
    controller: Controller
    lifted_hinf_norm: float      # of the reconstructed controller's closed loop
    rho_closed_loop: float
    info: SolveInfo
    #: the SDP's X_k, Y_k (M, N_d, N_d) and the controller, in the balanced coordinates in
    #: which it is solved: x = D x_b for the plant given to :func:`bound`, D = diag(scaling)
    X: np.ndarray | None = None
    Y: np.ndarray | None = None
    scaling: np.ndarray | None = None
    #: the margin μ of the SDP's LMIs (≽ μI) it was solved with
    margin: float | None = None

    @property
    def relative_difference(self) -> float:
        return abs(self.lifted_hinf_norm - self.gamma) / self.gamma

    def reliable(self, rtol: float) -> bool:
        """Solved to optimality, and the recovered controller reaches γ* within ``rtol``."""
        return (self.info.status == "optimal" and bool(np.isfinite(self.lifted_hinf_norm))
                and self.relative_difference <= rtol)

    def to_dict(self) -> dict:
        fin = (lambda x: float(x) if np.isfinite(x) else None)
        return {"gamma_bound": self.gamma, "direct": self.direct,
                "controller_lifted_hinf_norm": fin(self.lifted_hinf_norm),
                "relative_difference": fin(self.relative_difference),
                "rho_closed_loop": self.rho_closed_loop, "solver_status": self.info.status,
                "margin": self.margin}


def bound(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, direct: bool = False,
          backend: str = "clarabel", settings: Settings = DEFAULTS) -> BoundResult:
    """Solve the docs/method.md §10 SDP, recover the controller and check it by the lifted
    norm, with each margin of ``settings.bound.margins`` in turn while the SDP solves to
    optimality but its controller does not reach γ* within ``settings.bound.rtol``: the
    smallest margin gives the tightest γ*, a larger one a better-conditioned controller. The
    first reliable result (:meth:`BoundResult.reliable`), else the first one.

    No further margin is tried once the SDP solved only inaccurately: a larger margin does
    not mend that (corpus he1, tg1), and the SDP of a large plant costs about a design. A
    margin whose SDP fails outright (SolverError) is followed by the next; the first error
    is raised when every margin fails."""
    first, error = None, None
    for margin in settings.bound.margins:
        try:
            r = _bound(plant, E1k, E2k, direct, backend, margin, settings)
        except SolverError as exc:          # every remedy failed: the next margin
            error = error or exc
            continue
        first = first or r
        if r.reliable(settings.bound.rtol):
            return r
        if r.info.status != "optimal":
            break
    if first is None:
        raise error
    return first


def _bound(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, direct: bool, backend: str,
           margin: float, settings: Settings) -> BoundResult:
    """The SDP with LMIs ≽ ``margin``·I, its controller and that controller's lifted norm.

    The SDP is solved in balanced plant coordinates (:mod:`mrdesign.plant.scaling`); the
    controller maps y to u, so it is the same for the original plant."""
    d = plant_scaling(plant, E1k)
    plant, E1k = scale_plant(plant, E1k, d)
    lmi = BoundLMI(plant, E1k, E2k, direct)          # BoundNotApplicable before any solve
    remedies = settings.bound.remedies if backend in CLARABEL_BACKENDS else None
    be, handles, info = solve_with_remedies(
        lambda be: lmi.expr(be, margin), backend, {},
        "optimality bound SDP (docs/method.md §10)", allow_inaccurate=True, remedies=remedies,
        settings=settings)
    ctrl = lmi.controller(be, handles)
    Acl, Bcl, Ccl, Dcl = lmi.closed_loop(ctrl)
    rho = spectral_radius(monodromy(Acl))
    nu = lifted_norm(Acl, Bcl, Ccl, Dcl, settings=settings)
    X = np.array([sym(be.value(x)) for x in handles[0]])
    Y = np.array([sym(be.value(y)) for y in handles[1]])
    return BoundResult(gamma=scalar(be, handles[-1]), direct=direct, controller=ctrl,
                       lifted_hinf_norm=nu, rho_closed_loop=rho, info=info, X=X, Y=Y,
                       scaling=d, margin=margin)
