"""Is the multi-rate design problem well posed? Checked before any LMI (docs/method.md §1).

The periodic pair (A_k, C_k) is detectable iff its lifted pair over one period is: for every
eigenvalue λ of the monodromy matrix Φ with |λ| >= 1, [Φ - λI; O] has full column rank, O the
observability matrix [C_0; C_1 A_0; …; C_{M-1} A_{M-2} ⋯ A_0]. Likewise (A_k, B_k) is
stabilisable iff [Φ - λI, R] has full row rank, R = [A_{M-1} ⋯ A_1 B_0, …, B_{M-1}]. A schedule
that leaves an unstable mode invisible to every scheduled sample, or out of reach of every
scheduled update, is refused with the eigenvalue and the channels, instead of an LMI that fails.
"""

from __future__ import annotations

import numpy as np

from mrdesign.errors import SpecError
from mrdesign.plant.periodic import DesignPlant, monodromy
from mrdesign.settings import DEFAULTS, Settings



def _lifted_observability(plant: DesignPlant) -> np.ndarray:
    rows, T = [], np.eye(plant.N_d)
    for k in range(plant.M):
        rows.append(plant.Ck[k] @ T)
        T = plant.Ak[k] @ T
    return np.vstack(rows)


def _lifted_reachability(plant: DesignPlant) -> np.ndarray:
    cols = []
    for j in range(plant.M):
        X = plant.Bk[j]
        for k in range(j + 1, plant.M):
            X = plant.Ak[k] @ X
        cols.append(X)
    return np.hstack(cols)


def _rank(X: np.ndarray) -> int:
    if X.size == 0:
        return 0
    s = np.linalg.svd(X, compute_uv=False)
    return int(np.sum(s > max(X.shape) * np.finfo(float).eps * max(s[0], 1.0) * 1e3))


def _fmt(lam: complex, M: int) -> str:
    txt = f"{lam.real:.6g}" if abs(lam.imag) < 1e-12 else f"{lam.real:.6g}{lam.imag:+.6g}j"
    return f"λ = {txt} (|λ|^(1/M) = {abs(lam) ** (1.0 / M):.4g} per step)"


def _stacked_rank(blocks, axis: int) -> int:
    """The rank of the blocks stacked along ``axis``, each scaled to unit norm first (the
    rank does not change, and a block many decades smaller than the other, as O beside
    Φ - λI for |λ| ~ 1e48, is not lost below the other's rounding)."""
    scaled = [B / max(float(np.linalg.norm(B)), 1e-300) for B in blocks]
    return _rank(np.concatenate(scaled, axis=axis))


def unstable_hidden_modes(plant: DesignPlant, settings: Settings = DEFAULTS):
    """(undetectable, unstabilisable): eigenvalues of Φ with |λ| >= 1 that fail PBH. A
    ValueError when Φ or the lifted matrices overflow double precision."""
    with np.errstate(all="ignore"):
        Phi = monodromy(plant.Ak)
        O, R = _lifted_observability(plant), _lifted_reachability(plant)
    if not all(np.all(np.isfinite(X)) for X in (Phi, O, R)):
        raise ValueError("the products of A_k over one period overflow double precision")
    N = plant.N_d
    undet, unstab = [], []
    seen: list[complex] = []
    for lam in np.linalg.eigvals(Phi):
        if abs(lam) < 1 - settings.verify.stability_tol:
            continue
        if any(abs(lam - mu) <= 1e-9 * max(1.0, abs(mu)) for mu in seen):
            continue  # a repeated eigenvalue is tested (and reported) once
        seen.append(lam)
        if _stacked_rank([Phi - lam * np.eye(N), O], axis=0) < N:
            undet.append(lam)
        if _stacked_rank([Phi - lam * np.eye(N), R], axis=1) < N:
            unstab.append(lam)
    return undet, unstab


def check_well_posed(spec, plant: DesignPlant, settings: Settings = DEFAULTS) -> None:
    """Raise SpecError (exit 2) naming the mode and the channels when the periodic design
    plant is not detectable through the scheduled sensors or not stabilisable through the
    scheduled actuators, or when the plant's scale overflows double precision over one
    period."""
    try:
        undet, unstab = unstable_hidden_modes(plant, settings)
    except ValueError as exc:
        big = float(np.abs(plant.Ak).max())
        raise SpecError([f"plant: {exc} (the largest entry of A_k is {big:.3g}); rescale the "
                         "states (their units) so that the plant's entries are moderate"],
                        spec.path) from None
    problems = []
    M = plant.M
    if undet:
        chans = ", ".join(f"{c.name} ({c.describe()})" for c in spec.sensors)
        modes = ", ".join(_fmt(lam, M) for lam in undet)
        problems.append(f"sensors: the unstable mode of the monodromy matrix Φ over one period "
                        f"(M = {M}) {modes} is not seen by any scheduled sample of {chans}; "
                        f"no observer can estimate it (read a sensor that sees it, or at other "
                        f"times)")
    if unstab:
        chans = ", ".join(f"{c.name} ({c.describe()})" for c in spec.actuators)
        modes = ", ".join(_fmt(lam, M) for lam in unstab)
        problems.append(f"actuators: the unstable mode of Φ (M = {M}) {modes} cannot be "
                        f"reached by any scheduled update of {chans}; no feedback can "
                        f"stabilise it")
    if problems:
        raise SpecError(problems, spec.path)
