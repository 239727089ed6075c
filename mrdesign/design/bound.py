"""The best γ any periodic controller of the same order and schedule can reach (docs/method.md §10).

Every observer-based controller is a periodic controller of order N_d, so the convex SDP of
docs/method.md §10 (the linearising change of variables of Scherer, Gahinet & Chilali, in periodic
form) bounds Algorithm 1 from below: γ(Algorithm 1) >= γ*, and their ratio is the design's
optimality gap. The optimal controller is recovered from the SDP solution and its closed loop
is checked with the lifted H∞ norm (the solve: :func:`mrdesign.methods.bound.bound`); here, the
bound as a report (:func:`bound_summary`) and its controller as a start.

Valid when z does not depend on the estimation error (E12 = 0: the ``state`` and ``output``
presets); otherwise :class:`BoundNotApplicable` is raised.

The optimal controller written as an observer-based one (:func:`observer_gains`, exactly
when :mod:`mrdesign.design.observer_form` finds the form) is a start for Algorithm 1
(``design.starts`` ≥ 2): it starts at γ*, where the initial gains of Theorems 5.2 and 5.3
can lead to local optima several percent above it.
"""

from __future__ import annotations


import numpy as np

from mrdesign.lmi.bound import BoundNotApplicable
from mrdesign.methods.bound import BoundResult, bound
from mrdesign.plant.periodic import DesignPlant
from mrdesign.settings import DEFAULTS, Settings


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


def family_bound_summary(spec, settings: Settings = DEFAULTS) -> dict:
    """The lower bound of a family (``models:``): every model's γ* (:func:`bound_summary`);
    no controller does better on the worst model than on any one, so the largest reliable
    γ* bounds the family's worst γ from below. The document is that model's, with
    ``models`` (each model's name, γ* and reliability) and ``model``, its name; the gap
    γ_worst / max γ* is the price of robustness."""
    from mrdesign.plant.periodic import plant_from_spec

    docs = []
    for name in spec.model_names:
        plant, _, E1k, E2k = plant_from_spec(spec.model(name))
        docs.append((name, bound_summary(plant, E1k, E2k, settings=settings)[0]))
    usable = [(n, d) for n, d in docs if d.get("gamma_bound") is not None]
    name, doc = max(usable, key=lambda nd: nd[1]["gamma_bound"]) if usable else docs[0]
    return {**doc, "model": name,
            "models": [{"name": n, "gamma_bound": d.get("gamma_bound"),
                        "reliable": d.get("reliable", False), "applicable": d["applicable"]}
                       for n, d in docs]}


def with_gap(doc: dict, gamma: float | None) -> dict:
    """The bound document of :func:`bound_summary` with its gap γ/γ* for this γ (None when γ
    is None or the bound is not usable)."""
    gb = doc.get("gamma_bound")
    doc["gap"] = gamma / gb if (gamma is not None and gb is not None) else None
    return doc
