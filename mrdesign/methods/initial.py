"""The initial gains of Theorems 5.2 and 5.3 solved (docs/method.md §6)."""

from __future__ import annotations

import numpy as np

from mrdesign.lmi.initial import feedback_gains, feedback_lmi, observer_gains, observer_lmi
from mrdesign.plant.periodic import DesignPlant
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.ladder import scalar, solve_explained

def initial_observer(plant: DesignPlant, backend: str = "clarabel",
                     settings: Settings = DEFAULTS):
    """Theorem 5.2: L_k = -P_{k+1}^{-1} Y_k S_k. Returns L (M, N_d, q), √γ_L, solver info."""
    be, (P, Yv, gL), info = solve_explained(
        lambda be: observer_lmi(be, plant, settings.lmi.init_margin), backend,
        "initial observer LMI (Theorem 5.2)",
        "no periodic observer exists: an unstable mode may be invisible to the scheduled "
        "sensors", settings)
    L = observer_gains(be, plant, P, Yv)
    return L, float(np.sqrt(max(scalar(be, gL), 0.0))), info


def initial_feedback(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray,
                     backend: str = "clarabel", settings: Settings = DEFAULTS):
    """Theorem 5.3: F_k = T_k Y_k X_k^{-1}. Returns F (M, m, N_d), √γ_F, solver info."""
    be, (X, Yv, gF), info = solve_explained(
        lambda be: feedback_lmi(be, plant, E1k, E2k, settings.lmi.init_margin), backend,
        "initial feedback LMI (Theorem 5.3)",
        "no periodic state feedback exists: an unstable mode may be unreachable by the "
        "scheduled actuators", settings)
    F = feedback_gains(be, plant, X, Yv)
    return F, float(np.sqrt(max(scalar(be, gF), 0.0))), info
