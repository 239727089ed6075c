"""The result of Algorithm 1: the gains, the γ history, how every step was solved, and the
independent verification."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrdesign.checks.verify import Verification
from mrdesign.plant.periodic import DesignPlant
from mrdesign.spec.schedule import Schedule
from mrdesign.spec import Spec


@dataclass
class ModelCheck:
    """One model of a family (``models:``) verified on its own with the family's gains."""

    name: str
    verification: Verification

    @property
    def gamma(self) -> float:
        """The model's certified γ, or its exact norm when no certificate verifies."""
        cert = self.verification.certificate
        return cert.gamma if cert.valid else self.verification.lifted_hinf_norm


@dataclass
class DesignResult:
    """Everything Algorithm 1 produced, and its independent verification."""

    spec: Spec
    plant: DesignPlant
    schedule: Schedule
    E1k: np.ndarray
    E2k: np.ndarray
    F: np.ndarray
    L: np.ndarray
    P: np.ndarray                   # the analysis P_k of the final gains
    gamma_history: list[float]      # exact l2-induced norms γ_0 .. γ_i of the iterates
    gamma_lmi_history: list[float]  # the analysis LMI's own optimum for the same iterates
    gamma_observer0: float
    gamma_feedback0: float
    status: str                     # completed | converged | stopped_early | interrupted
    stop_reason: str
    problem1_status: list[str]      # the Problem 1 status behind each accepted step
    solver_statuses: dict[str, dict[str, int]]
    retries: list[dict]
    #: how the analyses and the accepted Problem 1 steps were solved:
    #: {"analysis": {"clarabel": n}, "problem1": {"barrier": n, "clarabel": n}} (SCS fallbacks
    #: under their backend's name)
    methods: dict[str, dict[str, int]]
    verification: Verification
    timings: dict[str, float] = field(default_factory=dict)
    #: what Problem 1's barrier method ran on: "c" (:mod:`mrdesign.solvers.ckernel`; a batch it
    #: reports trouble on still runs in numpy) or "numpy"
    barrier_kernel: str = "numpy"
    #: the iterations asked for (design.iterations, or the caller's override; "auto")
    iterations_requested: int | str | None = None
    #: design.starts > 1: every start's outcome (mrdesign.design.starts.summary), and the
    #: index of the start this design is
    starts: list[dict] = field(default_factory=list)
    start: int = 0
    #: where the initial gains came from: "theorems" (5.2 and 5.3) or "bound" (the optimality
    #: bound's controller read as observer-based; start 1 of design.starts)
    initial: str = "theorems"
    #: a family of plants (``models:``): every model's check, and the name of the worst one,
    #: whose verification is ``verification``; empty for one plant
    models: list[ModelCheck] = field(default_factory=list)
    worst_model: str | None = None

    @property
    def gamma(self) -> float:
        """The final γ: the LMI-certified bound γ_c (Theorem 5.1), or the exact norm when no
        certificate could be found (then ``ok`` is False)."""
        cert = self.verification.certificate
        return cert.gamma if cert.valid else self.gamma_history[-1]

    @property
    def iterations(self) -> int:
        return len(self.gamma_history) - 1

    @property
    def rho(self) -> float:
        """The largest spectral radius of the closed loop's monodromy matrix (over the models
        of a family)."""
        checks = [m.verification for m in self.models] or [self.verification]
        return max(v.stability.rho_closed_loop for v in checks)

    @property
    def rho_met(self) -> bool | None:
        """Whether ρ(Φ) is below ``design.max_rho`` (every model's); None without one."""
        r = self.spec.design.max_rho
        return None if r is None else bool(self.rho < r)

    @property
    def ok(self) -> bool:
        return (self.verification.ok and all(m.verification.ok for m in self.models)
                and self.rho_met is not False)
