"""The initial gains of Theorems 5.2 and 5.3 solved (docs/method.md §6)."""

from __future__ import annotations

import numpy as np

from mrdesign.lmi.initial import FeedbackLMI, ObserverLMI
from mrdesign.plant.periodic import DesignPlant
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.ladder import scalar, solve_explained


def initial_observer(plant: DesignPlant, backend: str = "clarabel",
                     settings: Settings = DEFAULTS):
    """Theorem 5.2: L_k = -P_{k+1}^{-1} Y_k S_k. Returns L (M, N_d, q), √γ_L, solver info."""
    lmi = ObserverLMI(plant, settings.lmi.init_margin)
    be, handles, info = solve_explained(
        lmi.expr, backend, "initial observer LMI (Theorem 5.2)",
        "no periodic observer exists: an unstable mode may be invisible to the scheduled "
        "sensors", settings)
    L = lmi.gains(be, handles)
    return L, float(np.sqrt(max(scalar(be, handles[-1]), 0.0))), info


def initial_feedback(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray,
                     backend: str = "clarabel", settings: Settings = DEFAULTS):
    """Theorem 5.3: F_k = T_k Y_k X_k^{-1}. Returns F (M, m, N_d), √γ_F, solver info."""
    lmi = FeedbackLMI(plant, E1k, E2k, settings.lmi.init_margin)
    be, handles, info = solve_explained(
        lmi.expr, backend, "initial feedback LMI (Theorem 5.3)",
        "no periodic state feedback exists: an unstable mode may be unreachable by the "
        "scheduled actuators", settings)
    F = lmi.gains(be, handles)
    return F, float(np.sqrt(max(scalar(be, handles[-1]), 0.0))), info
