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


def unstable_hidden_modes(plant: DesignPlant, settings: Settings = DEFAULTS):
    """(undetectable, unstabilisable): eigenvalues of Φ with |λ| >= 1 that fail PBH."""
    Phi = monodromy(plant.Ak)
    N = plant.N_d
    O, R = _lifted_observability(plant), _lifted_reachability(plant)
    undet, unstab = [], []
    seen: list[complex] = []
    for lam in np.linalg.eigvals(Phi):
        if abs(lam) < 1 - settings.verify.stability_tol:
            continue
        if any(abs(lam - mu) <= 1e-9 * max(1.0, abs(mu)) for mu in seen):
            continue  # a repeated eigenvalue is tested (and reported) once
        seen.append(lam)
        if _rank(np.vstack([Phi - lam * np.eye(N), O])) < N:
            undet.append(lam)
        if _rank(np.hstack([Phi - lam * np.eye(N), R])) < N:
            unstab.append(lam)
    return undet, unstab


def check_well_posed(spec, plant: DesignPlant, settings: Settings = DEFAULTS) -> None:
    """Raise SpecError (exit 2) naming the mode and the channels when the periodic design
    plant is not detectable through the scheduled sensors or not stabilisable through the
    scheduled actuators."""
    undet, unstab = unstable_hidden_modes(plant, settings)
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
