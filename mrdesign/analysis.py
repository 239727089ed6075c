"""Checks of a design that do not depend on how it was made (METHOD §4, §5, §9).

Stability from the eigenvalues of monodromy matrices; γ from the analysis LMI (A); the same γ
by the lifted H∞ norm; and the LMI certificate re-assembled in numpy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .lifting import lifted_norm
from .lmi import AnalysisLMI, analysis_block
from .periodic import DesignPlant, closed_loop, monodromy, spectral_radius

#: default relative tolerance between the LMI γ and the lifted H∞ norm
LIFTED_RTOL = 1e-4


@dataclass(frozen=True)
class StabilityReport:
    """Spectral radii of the monodromy matrices of A_k - B_k F_k, A_k - L_k C_k, the loop."""

    rho_feedback: float
    rho_observer: float
    rho_closed_loop: float

    @property
    def stable(self) -> bool:
        return self.rho_closed_loop < 1.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(feedback_stable=self.rho_feedback < 1.0, observer_stable=self.rho_observer < 1.0,
                 closed_loop_stable=self.rho_closed_loop < 1.0, stable=self.stable)
        return d


def stability_report(plant: DesignPlant, F: np.ndarray, L: np.ndarray) -> StabilityReport:
    Acl, _ = closed_loop(plant, F, L)
    return StabilityReport(
        rho_feedback=spectral_radius(monodromy(plant.Ak - plant.Bk @ F)),
        rho_observer=spectral_radius(monodromy(plant.Ak - L @ plant.Ck)),
        rho_closed_loop=spectral_radius(monodromy(Acl)),
    )


@dataclass(frozen=True)
class Certificate:
    """The analysis LMI (A) rebuilt in numpy from P_k and γ: valid when both are < 0."""

    lmi_max_eigenvalue: float    # largest eigenvalue of (A) over k (must be < 0)
    neg_P_min_eigenvalue: float  # -(smallest eigenvalue of the P_k) (must be < 0)

    @property
    def valid(self) -> bool:
        return self.lmi_max_eigenvalue < 0 and self.neg_P_min_eigenvalue < 0

    def to_dict(self) -> dict:
        return {"lmi_max_eigenvalue": self.lmi_max_eigenvalue,
                "P_min_eigenvalue": -self.neg_P_min_eigenvalue, "valid": self.valid}


def certificate(P: np.ndarray, gamma: float, Acl: np.ndarray, Bcl: np.ndarray,
                E1k: np.ndarray, E2k: np.ndarray) -> Certificate:
    M = P.shape[0]
    top = max(float(np.linalg.eigvalsh(analysis_block(P, k, Acl, Bcl, E1k, E2k, gamma))[-1])
              for k in range(M))
    pmin = min(float(np.linalg.eigvalsh(P[k])[0]) for k in range(M))
    return Certificate(lmi_max_eigenvalue=top, neg_P_min_eigenvalue=-pmin)


@dataclass(frozen=True)
class Verification:
    """LMI γ against the lifted H∞ norm, and the certificate."""

    gamma_lmi: float
    lifted_hinf_norm: float
    relative_difference: float
    certificate: Certificate
    stability: StabilityReport
    rtol: float = LIFTED_RTOL

    @property
    def ok(self) -> bool:
        return (self.stability.stable and self.certificate.valid
                and self.relative_difference <= self.rtol)

    def to_dict(self) -> dict:
        return {"gamma_lmi": self.gamma_lmi, "lifted_hinf_norm": self.lifted_hinf_norm,
                "relative_difference": self.relative_difference, "rtol": self.rtol,
                "certificate": self.certificate.to_dict(), "verified": self.ok}


def relative_difference(a: float, b: float) -> float:
    if not (np.isfinite(a) and np.isfinite(b)):
        return float("inf")
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def verify(plant: DesignPlant, F: np.ndarray, L: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
           gamma: float, P: np.ndarray, rtol: float = LIFTED_RTOL) -> Verification:
    """Check a design whose analysis LMI gave (γ, P): stability, lifted norm, certificate."""
    Acl, Bcl = closed_loop(plant, F, L)
    stab = stability_report(plant, F, L)
    lifted = lifted_norm(Acl, Bcl, E1k, E2k) if stab.stable else float("inf")
    return Verification(gamma_lmi=gamma, lifted_hinf_norm=lifted,
                        relative_difference=relative_difference(gamma, lifted),
                        certificate=certificate(P, gamma, Acl, Bcl, E1k, E2k),
                        stability=stab, rtol=rtol)


def lmi_gamma(plant: DesignPlant, F: np.ndarray, L: np.ndarray, E1k: np.ndarray,
              E2k: np.ndarray, solver: str = "CLARABEL"):
    """Theorem 5.1 γ of given gains: (γ, P, solver info). Raises SolverError if infeasible."""
    Acl, Bcl = closed_loop(plant, F, L)
    return AnalysisLMI(E1k, E2k, solver=solver).solve(Acl, Bcl)
