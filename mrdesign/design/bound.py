"""The best γ any periodic controller of the same order and schedule can reach (docs/method.md §10).

Every observer-based controller is a periodic controller of order N_d, so the convex SDP of
docs/method.md §10 (the linearising change of variables of Scherer, Gahinet & Chilali, in periodic
form) bounds Algorithm 1 from below: γ(Algorithm 1) >= γ*, and their ratio is the design's
optimality gap. The optimal controller is recovered from the SDP solution and its closed loop
is checked with the lifted H∞ norm.

Valid when z does not depend on the estimation error (E12 = 0: the ``state`` and ``output``
presets); otherwise :class:`BoundNotApplicable` is raised.

The optimal controller written as an observer-based one (:func:`observer_gains`, exactly
when :mod:`mrdesign.design.observer_form` finds the form) is a start for Algorithm 1
(``design.starts`` ≥ 2): it starts at γ*, where the initial gains of Theorems 5.2 and 5.3
can lead to local optima several percent above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.lmi.blocks import sym
from mrdesign.lmi.bound import (BoundNotApplicable, Controller, plant_data, bound_controller,
    bound_lmi, controller_closed_loop)
from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.periodic import DesignPlant, monodromy, spectral_radius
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
    from mrdesign.errors import SolverError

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
    from mrdesign.plant.scaling import plant_scaling, scale_plant

    d = plant_scaling(plant, E1k)
    plant, E1k = scale_plant(plant, E1k, d)
    plant_data(plant, E1k, E2k)            # BoundNotApplicable before any solve
    remedies = settings.bound.remedies if backend in CLARABEL_BACKENDS else None
    be, handles, info = solve_with_remedies(
        lambda be: bound_lmi(be, plant, E1k, E2k, direct, margin), backend, {},
        "optimality bound SDP (docs/method.md §10)", allow_inaccurate=True, remedies=remedies,
        settings=settings)
    ctrl = bound_controller(be, plant, E1k, E2k, handles, direct)
    Acl, Bcl, Ccl, Dcl = controller_closed_loop(plant, E1k, E2k, ctrl)
    rho = spectral_radius(monodromy(Acl))
    nu = lifted_norm(Acl, Bcl, Ccl, Dcl, settings=settings)
    X = np.array([sym(be.value(x)) for x in handles[0]])
    Y = np.array([sym(be.value(y)) for y in handles[1]])
    return BoundResult(gamma=scalar(be, handles[-1]), direct=direct, controller=ctrl,
                       lifted_hinf_norm=nu, rho_closed_loop=rho, info=info, X=X, Y=Y,
                       scaling=d, margin=margin)


def observer_starts(plant: DesignPlant, r: BoundResult,
                    settings: Settings = DEFAULTS) -> list[tuple[np.ndarray, np.ndarray]]:
    """Start 1's candidates from the bound: its controller written exactly as observer-based
    (when :func:`observer_gains` finds that form), then the storage-minimising reading."""
    out = [g for g in (observer_gains(plant, r, settings),
                       observer_gains(plant, r, settings, exact=False)) if g is not None]
    if len(out) == 2 and all(np.array_equal(a, b) for a, b in zip(*out)):
        out = out[:1]
    return out


def observer_gains(plant: DesignPlant, r: BoundResult, settings: Settings = DEFAULTS,
                   exact: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
    """The bound's controller written as an observer-based one on ``plant`` (the plant given
    to :func:`bound`): (F, L) with u = -F_k x̂, x̂(k+1) = A_k x̂ + B_k u + L_k (y - C_k x̂), or
    None when there is none (a direct term, no invertible estimate).

    In the SDP's coordinates x = D x_b the estimate is x̂_b = S_k x_c with S from
    :func:`mrdesign.design.observer_form.observer_form`: an exact solution of its periodic
    Riccati equation when one is found (the one with the smallest gains), from the reference
    S_k = X_k - Y_k⁻¹ (for a given controller state, the plant state that minimises the
    closed loop's storage [x_b; x_c]' [Y N; N' ⋆] [x_b; x_c], N = I - Y X); then the
    observer-based loop *is* the bound's loop. Else (or with ``exact`` False) that reference
    itself, an approximate reading. Then F_k = -C_c,k S_k⁻¹ D⁻¹ and L_k = D S_{k+1} B_c,k.
    Entries the schedule holds at zero (actuators not updated at k, sensors not read, whose
    columns of B_k and rows of C_k are zero) are zero."""
    from mrdesign.design.observer_form import observer_form

    if r.X is None or r.direct:
        return None
    M = plant.M
    d = r.scaling
    ctrl = r.controller
    A = plant.Ak / d[None, :, None] * d[None, None, :]          # D⁻¹ A D, D⁻¹ B, C D
    B, C = plant.Bk / d[None, :, None], plant.Ck * d[None, None, :]
    try:
        S = r.X - np.linalg.inv(r.Y)
        if exact:
            S, _ = observer_form(A, B, C, ctrl.Ac, ctrl.Bc, ctrl.Cc, S, settings)
        F = -np.linalg.solve(np.swapaxes(S, 1, 2), np.swapaxes(ctrl.Cc, 1, 2))
        F = np.swapaxes(F, 1, 2) / d[None, None, :]      # -C_c S⁻¹ D⁻¹, batched
        L = d[None, :, None] * (S[(np.arange(M) + 1) % M] @ ctrl.Bc)
    except np.linalg.LinAlgError:
        return None
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(L))):
        return None
    F = np.where(plant.T[:, :, None] > 0, F, 0.0)
    L = np.where(plant.S[:, None, :] > 0, L, 0.0)
    return F, L


def bound_summary(plant: DesignPlant, E1k, E2k, gamma: float | None = None,
                  direct: bool = False, backend: str = "clarabel",
                  settings: Settings = DEFAULTS) -> tuple[dict, BoundResult | None]:
    """The bound as plain data for reports: γ*, its check, and the gap γ/γ* when γ is given.
    γ* is reliable when the SDP solved to optimality and its recovered controller reaches it
    within ``settings.bound.rtol``.

    The best γ over periodic controllers of order N_d is at most the recovered controller's
    exact lifted norm (attained: an upper bound) and, up to the SDP's margin and tolerance, at
    least the SDP's value; ``interval`` holds the two, sorted. ``gamma_bound`` is the attained
    value, the right end, and the gap γ/γ* is taken against it.

    Never raises for a bound that does not apply or cannot be trusted; says so instead.
    """
    from mrdesign.errors import SolverError

    try:
        r = bound(plant, E1k, E2k, direct=direct, backend=backend, settings=settings)
    except BoundNotApplicable as exc:
        return {"applicable": False, "reason": str(exc), "gamma_bound": None, "gap": None}, None
    except SolverError as exc:
        return {"applicable": True, "reliable": False, "reason": str(exc),
                "gamma_bound": None, "gap": None}, None
    rtol = settings.bound.rtol
    reliable = r.reliable(rtol)
    doc = {"applicable": True, **r.to_dict(), "reliable": reliable, "rtol": rtol,
           "gamma_sdp": r.gamma}
    if reliable and np.isfinite(r.lifted_hinf_norm):
        doc["gamma_bound"] = float(r.lifted_hinf_norm)
        doc["interval"] = sorted([float(r.gamma), float(r.lifted_hinf_norm)])
    if not reliable:
        doc["reason"] = (f"SDP status {r.info.status}; the recovered controller reaches "
                         f"{r.lifted_hinf_norm:.6g} against γ* = {r.gamma:.6g}")
    if not reliable:
        doc["gamma_bound"] = None
        doc["gamma_bound_unreliable"] = r.gamma
    return with_gap(doc, gamma), r


def with_gap(doc: dict, gamma: float | None) -> dict:
    """The bound document of :func:`bound_summary` with its gap γ/γ* for this γ (None when γ
    is None or the bound is not usable)."""
    gb = doc.get("gamma_bound")
    doc["gap"] = gamma / gb if (gamma is not None and gb is not None) else None
    return doc
