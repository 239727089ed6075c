"""Checks of a design that do not depend on how it was made (docs/method.md §4, §5, §9).

Stability from the eigenvalues of monodromy matrices; γ from the analysis LMI (A); the same γ
by the lifted H∞ norm; and the LMI certificate re-assembled in numpy.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from mrdesign.plant.hinf import hinf_peak_ab13dd, sigma_max_at
from mrdesign.plant.lifting import lift
from mrdesign.plant.lyapunov import periodic_lyapunov
from mrdesign.errors import SolverError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.linalg.search import golden_section
from mrdesign.lmi.analysis import AnalysisLMI
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import Hints, analysis_lmi, certificate_lmi
from mrdesign.plant.periodic import DesignPlant, closed_loop, monodromy, spectral_radius
from mrdesign.plant.scaling import loop_scaling, scale_loop, unscale_lyapunov

@dataclass(frozen=True)
class StabilityReport:
    """Spectral radii of the monodromy matrices of A_k - B_k F_k, A_k - L_k C_k, the loop."""

    rho_feedback: float | None   # None for a general (not observer-based) controller
    rho_observer: float | None
    rho_closed_loop: float

    @property
    def stable(self) -> bool:
        return self.rho_closed_loop < 1.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(feedback_stable=None if self.rho_feedback is None else self.rho_feedback < 1.0,
                 observer_stable=None if self.rho_observer is None else self.rho_observer < 1.0,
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
    """The LMI (A) rebuilt in numpy from P_k at γ_c: a proof of ‖G‖ < γ_c when valid."""

    gamma: float                 # γ_c, the γ the certificate is for
    lmi_max_eigenvalue: float    # largest eigenvalue of (A) over k (must be < 0)
    P_min_eigenvalue: float      # smallest eigenvalue of the P_k (must be > 0)
    status: str = "optimal"      # solver status of the certificate LMI
    P: np.ndarray | None = None

    @property
    def valid(self) -> bool:
        return bool(self.lmi_max_eigenvalue < 0 and self.P_min_eigenvalue > 0)

    def to_dict(self) -> dict:
        return {"gamma": self.gamma, "lmi_max_eigenvalue": self.lmi_max_eigenvalue,
                "P_min_eigenvalue": self.P_min_eigenvalue, "solver_status": self.status,
                "valid": self.valid}


def check_certificate(P: np.ndarray, gamma: float, Acl: np.ndarray, Bcl: np.ndarray,
                      E1k: np.ndarray, E2k: np.ndarray, status: str = "optimal") -> Certificate:
    """Eigenvalues in numpy of (A) (docs/method.md §5) for the given P_k and γ."""
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0)
    top = float(np.linalg.eigvalsh(lmi.blocks(P, gamma))[:, -1].max())
    pmin = float(np.linalg.eigvalsh(P)[:, 0].min())
    return Certificate(gamma=float(gamma), lmi_max_eigenvalue=top, P_min_eigenvalue=pmin,
                       status=status, P=P)


def certify(Acl: np.ndarray, Bcl: np.ndarray, E1k: np.ndarray, E2k: np.ndarray, gamma: float,
            backend: str = "clarabel", rtols=None,
            P_hint: np.ndarray | None = None, deadline: float | None = None,
            settings: Settings = DEFAULTS) -> Certificate:
    """A certificate at the smallest γ_c = γ (1 + rtol), rtol in ``rtols`` (default
    ``settings.verify.certificate_rtols``), that the numpy check accepts. Never raises: an
    uncertifiable γ gives an invalid Certificate.

    ``P_hint`` (e.g. the P_k of the design's last analysis) comes first, in numpy: at each
    γ_c, as it is and moved inside the LMI along an interior direction (:func:`moved_inside`).
    When that verifies at the smallest rtol, no LMI is solved (the certificate LMI of a large
    loop costs minutes: n = 12 at M = 12, cones of 38x38); when it verifies at a larger one,
    the centred certificate LMI is tried for the smaller rtols within ``settings.verify.polish_s``
    seconds (on large loops each takes tens of seconds, which would otherwise exhaust the
    whole verification budget).
    ``deadline`` (a time.perf_counter() value) bounds the LMI solves: none is started after
    it, and each is stopped there (the certificate is then invalid, status ``time_limit``).

    The solver's feasibility error grows with the scale of P. When the loop has large
    transient gains, P spans many orders of magnitude and no isotropic margin survives that
    error; the LMI is then solved again in *balanced* periodic coordinates x̃_k = T_k x_k,
    T_k'T_k = Q_k the solution of Q_k = A_k'Q_{k+1}A_k + I (:func:`periodic_lyapunov`), which
    is a congruence of the same LMI. Every certificate is checked in the original coordinates.
    """
    rtols = settings.verify.certificate_rtols if rtols is None else rtols
    best = None                         # the numpy certificate from P_hint, smallest rtol
    if P_hint is not None:
        Q = None
        for rtol in rtols:
            gamma_c = float(gamma) * (1 + rtol)
            hint = check_certificate(P_hint, gamma_c, Acl, Bcl, E1k, E2k, "analysis P")
            if not hint.valid:
                if Q is None:
                    try:
                        Q = periodic_lyapunov(Acl, settings)
                    except (np.linalg.LinAlgError, ValueError):
                        Q = False
                if Q is not False:
                    hint = moved_inside(P_hint, Q, gamma_c, Acl, Bcl, E1k, E2k,
                                        settings)
            if hint.valid:
                best = hint
                break
        if best is not None:
            if best.gamma <= float(gamma) * (1 + rtols[0]):
                return best
            polish = time.perf_counter() + settings.verify.polish_s
            deadline = polish if deadline is None else min(deadline, polish)
    cert = None
    T = None
    for rtol in rtols:
        gamma_c = float(gamma) * (1 + rtol)
        if best is not None and gamma_c >= best.gamma:
            return best
        for balanced in (False, True):
            if balanced and T is None:
                T = balancing(Acl, settings)
                if T is None:
                    continue
            data = transform(T, Acl, Bcl, E1k) if balanced else (Acl, Bcl, E1k)
            left = None if deadline is None else deadline - time.perf_counter()
            if left is not None and left <= 0:
                return best or cert or Certificate(
                    gamma=gamma_c, lmi_max_eigenvalue=float("inf"),
                    P_min_eigenvalue=float("-inf"), status="time_limit")
            try:
                P, _, info = certificate_lmi(Loop(*data, E2k), gamma_c, backend,
                                             time_limit=left, settings=settings)
            except SolverError as exc:
                if cert is None:
                    cert = Certificate(gamma=gamma_c, lmi_max_eigenvalue=float("inf"),
                                       P_min_eigenvalue=float("-inf"), status=exc.status)
                continue
            if balanced:
                P = np.einsum("kji,kjl,klm->kim", T, P, T)  # P_k = T_k' P̃_k T_k
            cert = check_certificate(P, gamma_c, Acl, Bcl, E1k, E2k,
                                     info.status + (" (balanced)" if balanced else ""))
            if cert.valid:
                return cert
    return best or cert


def moved_inside(P: np.ndarray, Q: np.ndarray, gamma: float, Acl, Bcl, E1k, E2k,
                 settings: Settings = DEFAULTS) -> Certificate:
    """The certificate check of P + εQ at γ, for the ε >= 0 that minimises the largest
    eigenvalue of (A) there (Q_k = Acl_k'Q_{k+1}Acl_k + I, :func:`periodic_lyapunov`).

    An analysis P sits on the boundary of (A) at its own γ, and the solver's feasibility
    tolerance may leave it outside by a little (1e-3 at ‖P‖ = 2e5 on the n = 12 sweep case).
    At γ > γ_LMI there is room: Q improves every state direction by εI at a cost of ε B'QB in
    the disturbance block, which γ² - γ_LMI² pays for. The largest eigenvalue of (A) is
    convex in ε (the matrix is affine in it), so a scan over ε = s·10^i (s = ‖P‖/‖Q‖, i from
    ``settings.verify.certificate_scan``) brackets its minimum and a golden-section search in log ε
    (``settings.verify.certificate_golden_steps``) refines it."""
    lmi = AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0)
    X0 = lmi.blocks(P, gamma)
    X1 = lmi.blocks(Q, gamma) - lmi.blocks(np.zeros_like(Q), gamma)

    def top(log_eps: float) -> float:
        return float(np.linalg.eigvalsh(X0 + np.exp(log_eps) * X1)[:, -1].max())

    s = np.log(max(float(np.abs(P).max()), 1e-300) / max(float(np.abs(Q).max()), 1e-300))
    grid = s + np.log(10.0) * np.arange(*settings.verify.certificate_scan, dtype=float)
    vals = [top(g) for g in grid]
    i = int(np.argmin(vals))
    lo, hi = golden_section(top, grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)],
                            settings.verify.certificate_golden_steps)
    mid = 0.5 * (lo + hi)
    best = mid if top(mid) < vals[i] else grid[i]
    return check_certificate(P + np.exp(best) * Q, gamma, Acl, Bcl, E1k, E2k,
                             "analysis P, moved inside")


def balancing(Acl: np.ndarray, settings: Settings = DEFAULTS) -> np.ndarray | None:
    """T_k with T_k'T_k = Q_k (:func:`periodic_lyapunov`), or None if that fails."""
    try:
        Q = periodic_lyapunov(Acl, settings)
        return np.stack([np.linalg.cholesky(Qk).T for Qk in Q])
    except (np.linalg.LinAlgError, ValueError):
        return None


def transform(T: np.ndarray, Acl, Bcl, E1k):
    """(T_{k+1} A_k T_k^{-1}, T_{k+1} B_k, E1_k T_k^{-1})."""
    Ti = np.linalg.inv(T)
    Tn = np.roll(T, -1, axis=0)
    return Tn @ Acl @ Ti, Tn @ Bcl, E1k @ Ti


@dataclass(frozen=True)
class Verification:
    """The final γ proven from two sides, and the loop's stability.

    * ``lifted_hinf_norm`` ν: the H∞ norm of the lifted system (AB13DD), itself checked as a
      lower bound by evaluating σ_max at the reported peak frequency in numpy (``peak_sigma``);
    * ``certificate``: an LMI (A) solution at γ_c ≥ ν checked by numpy eigenvalues, a proof that
      ‖G‖ < γ_c; ``relative_difference`` = (γ_c - ν) / γ_c;
    * ``gamma_lmi``: the analysis LMI's own optimum for the same gains (a third value).
    """

    lifted_hinf_norm: float
    peak_sigma: float
    certificate: Certificate
    stability: StabilityReport
    gamma_lmi: float | None = None
    rtol: float = DEFAULTS.verify.lifted_rtol

    @property
    def relative_difference(self) -> float:
        return relative_difference(self.certificate.gamma, self.lifted_hinf_norm)

    @property
    def gamma_lmi_relative_difference(self) -> float | None:
        if self.gamma_lmi is None or not np.isfinite(self.gamma_lmi):
            return None
        return relative_difference(self.gamma_lmi, self.lifted_hinf_norm)

    @property
    def peak_ok(self) -> bool:
        return relative_difference(self.peak_sigma, self.lifted_hinf_norm) <= 1e-8

    @property
    def ok(self) -> bool:
        return bool(self.stability.stable and self.certificate.valid and self.peak_ok
                    and self.relative_difference <= self.rtol)

    def to_dict(self) -> dict:
        fin = finite_or_none
        return {"lifted_hinf_norm": fin(self.lifted_hinf_norm),
                "peak_sigma_max": fin(self.peak_sigma), "peak_check": self.peak_ok,
                "gamma_certified": fin(self.certificate.gamma),
                "relative_difference": fin(self.relative_difference), "rtol": self.rtol,
                "gamma_lmi": fin(self.gamma_lmi) if self.gamma_lmi is not None else None,
                "gamma_lmi_relative_difference": self.gamma_lmi_relative_difference,
                "certificate": self.certificate.to_dict(), "verified": self.ok}


def finite_or_none(x):
    return float(x) if x is not None and np.isfinite(x) else None


def relative_difference(a: float, b: float) -> float:
    if not (np.isfinite(a) and np.isfinite(b)):
        return float("inf")
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def verify(plant: DesignPlant, F: np.ndarray, L: np.ndarray, E1k: np.ndarray, E2k: np.ndarray,
           gamma_lmi: float | None = None, *, backend: str = "clarabel",
           P_hint: np.ndarray | None = None, deadline: float | None = None,
           settings: Settings = DEFAULTS) -> Verification:
    """Stability, the lifted norm with its peak check, and a certificate (see Verification;
    ``P_hint``, ``deadline``: see :func:`certify`). A design verifies when its certified γ is
    within ``settings.verify.lifted_rtol`` of the lifted norm: usually it is within 1e-5; degenerate
    LMIs, whose P is nearly singular, need up to 1e-3."""
    rtol = settings.verify.lifted_rtol
    Acl, Bcl = closed_loop(plant, F, L)
    stab = stability_report(plant, F, L)
    if not stab.stable:
        bad = Certificate(gamma=float("inf"), lmi_max_eigenvalue=float("inf"),
                          P_min_eigenvalue=float("-inf"), status="unstable")
        return Verification(float("inf"), float("nan"), bad, stab, gamma_lmi, rtol)
    Acl, Bcl, E1k, d = balanced_loop(Acl, Bcl, E1k, settings)
    lifted = lift(Acl, Bcl, E1k, E2k)
    nu, omega = hinf_peak_ab13dd(*lifted, settings.hinf.rtol)
    if P_hint is not None:
        P_hint = P_hint * np.multiply.outer(d, d)      # into the balanced coordinates
    cert = _unscale_certificate(certify(Acl, Bcl, E1k, E2k, nu, backend, P_hint=P_hint,
                                        deadline=deadline, settings=settings), d)
    return Verification(lifted_hinf_norm=nu, peak_sigma=sigma_max_at(*lifted, omega),
                        certificate=cert, stability=stab, gamma_lmi=gamma_lmi, rtol=rtol)


def balanced_loop(Acl, Bcl, Ccl, settings: Settings = DEFAULTS):
    """The loop in balanced state coordinates ξ = D ξ_b (:func:`mrdesign.plant.scaling.loop_scaling`,
    D a diagonal of powers of 2, I for well-scaled loops), and d. It is an exact similarity:
    norms, LMIs and certificates in these coordinates are those of the original loop."""
    d = loop_scaling(Acl, Bcl, Ccl, settings)
    return (*scale_loop(Acl, Bcl, Ccl, d), d)


def _unscale_certificate(cert: Certificate, d: np.ndarray) -> Certificate:
    """The certificate with its P_k mapped back to the original coordinates (it was checked
    in the balanced ones, an exact congruence)."""
    if cert.P is None or np.all(d == 1):
        return cert
    return replace(cert, P=unscale_lyapunov(cert.P, d))



# --------------------------------------------------------------------------------------------
# ``mrdesign analyze``: a design checked from nothing but its gains and plant


@dataclass(frozen=True)
class AnalysisReport:
    """Everything ``mrdesign analyze`` reports about one design."""

    stability: StabilityReport
    lifted_hinf_norm: float
    peak_sigma: float
    gamma_lmi: float | None       # the analysis LMI optimum (periodic form (A))
    lmi_status: str
    certificate: Certificate
    rtol: float
    schedule: list[dict]

    @property
    def relative_difference(self) -> float:
        if self.certificate.valid:
            return relative_difference(self.certificate.gamma, self.lifted_hinf_norm)
        if self.gamma_lmi is not None:
            return relative_difference(self.gamma_lmi, self.lifted_hinf_norm)
        return float("inf")

    @property
    def problems(self) -> list[str]:
        out = []
        st = self.stability
        if not st.stable:
            out.append(f"closed loop not stable: ρ(Φ) = {st.rho_closed_loop:.6g} >= 1")
            return out
        if not self.certificate.valid:
            out.append(f"Theorem 5.1 LMI not feasible within 1e-3 of the lifted norm "
                       f"{self.lifted_hinf_norm:.6g} (certificate: {self.certificate.status}, "
                       f"largest eigenvalue {self.certificate.lmi_max_eigenvalue:.3g})")
        elif self.relative_difference > self.rtol:
            out.append(f"LMI γ {self.certificate.gamma:.8g} and lifted norm "
                       f"{self.lifted_hinf_norm:.8g} differ by {self.relative_difference:.2e}"
                       f" > --rtol {self.rtol:g}")
        if relative_difference(self.peak_sigma, self.lifted_hinf_norm) > 1e-8:
            out.append("the lifted H∞ norm is not attained at its peak frequency")
        return out

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict:
        fin = finite_or_none
        cert = self.certificate
        return {
            "ok": self.ok, "problems": self.problems,
            "stability": self.stability.to_dict(),
            "gamma": fin(cert.gamma) if cert.valid else None,
            "gamma_lmi": fin(self.gamma_lmi) if self.gamma_lmi is not None else None,
            "lmi_status": self.lmi_status,
            "lifted_hinf_norm": fin(self.lifted_hinf_norm),
            "peak_sigma_max": fin(self.peak_sigma),
            "relative_difference": fin(self.relative_difference), "rtol": self.rtol,
            "certificate": {**cert.to_dict(),
                            "eigenvalue_margin": fin(-cert.lmi_max_eigenvalue)},
            "schedule": self.schedule,
        }


def _schedule_rows(plant: DesignPlant, sensor_names, actuator_names) -> list[dict]:
    sensor_names = sensor_names or [f"y{i + 1}" for i in range(plant.q)]
    actuator_names = actuator_names or [f"u{j + 1}" for j in range(plant.m)]
    return [{"k": k,
             "read": [n for n, s in zip(sensor_names, plant.S[k]) if s],
             "updated": [n for n, t in zip(actuator_names, plant.T[k]) if t]}
            for k in range(plant.M)]


def analyze_loop(Acl, Bcl, Ccl, Dcl, stab: StabilityReport, schedule: list[dict],
                 rtol: float | None = None, backend: str = "clarabel",
                 settings: Settings = DEFAULTS) -> AnalysisReport:
    """Every check of a periodic closed loop (Acl_k, Bcl_k, Ccl_k, Dcl_k) from d to z; the
    certified γ must be within ``rtol`` (default ``settings.verify.analyze_rtol``) of the lifted
    norm."""
    rtol = settings.verify.analyze_rtol if rtol is None else rtol
    nan = float("nan")
    if not stab.stable:
        bad = Certificate(gamma=float("inf"), lmi_max_eigenvalue=float("inf"),
                          P_min_eigenvalue=float("-inf"), status="unstable")
        return AnalysisReport(stab, float("inf"), nan, None, "not solved (unstable)", bad,
                              rtol, schedule)
    Acl, Bcl, Ccl, d = balanced_loop(Acl, Bcl, Ccl, settings)
    lifted = lift(Acl, Bcl, Ccl, Dcl)
    nu, omega = hinf_peak_ab13dd(*lifted, settings.hinf.rtol)
    try:
        g, P, info = analysis_lmi(Loop(Acl, Bcl, Ccl, Dcl), nu, backend=backend,
                                  allow_inaccurate=True, settings=settings)
        status = info.status
    except SolverError as exc:
        g, P, status = None, None, exc.status
    # this analysis's own P first (numpy-checked, as synth's verification does with the
    # design's), then the certificate LMIs
    cert = _unscale_certificate(certify(Acl, Bcl, Ccl, Dcl, nu, backend, P_hint=P,
                                        settings=settings), d)
    if not (cert.valid and cert.gamma <= nu * (1 + rtol)) and np.isfinite(nu):
        # an ill-conditioned P (specs/paper-output.yaml): the reduced analysis of the stable
        # loop, with its congruence-scaled remedy (mrdesign.methods.analysis.analysis_lmi), whose P
        # may certify where the full problem's does not; the better certificate is kept
        try:
            g2, P2, info2 = analysis_lmi(Loop(Acl, Bcl, Ccl, Dcl), nu, backend=backend,
                                         allow_inaccurate=True, hints=Hints(stable=True),
                                         settings=settings)
        except SolverError:
            P2 = None
        if P2 is not None:
            cert2 = _unscale_certificate(certify(Acl, Bcl, Ccl, Dcl, nu, backend, P_hint=P2,
                                                 settings=settings), d)
            if cert2.valid and (not cert.valid or cert2.gamma < cert.gamma):
                cert, g, status = cert2, g2, info2.status
    return AnalysisReport(stab, nu, sigma_max_at(*lifted, omega), g, status, cert, rtol,
                          schedule)


def analyze_design(plant: DesignPlant, F: np.ndarray, L: np.ndarray, E1k: np.ndarray,
                   E2k: np.ndarray, sensor_names=None, actuator_names=None,
                   rtol: float | None = None, backend: str = "clarabel",
                   settings: Settings = DEFAULTS) -> AnalysisReport:
    """Check observer-based gains on a design plant by every route: monodromy radii, the
    periodic analysis LMI, the lifted H∞ norm (with its peak check) and a numpy-checked
    certificate."""
    Acl, Bcl = closed_loop(plant, F, L)
    return analyze_loop(Acl, Bcl, E1k, E2k, stability_report(plant, F, L),
                        _schedule_rows(plant, sensor_names, actuator_names), rtol, backend,
                        settings)


def analyze_controller(plant: DesignPlant, controller, E1k: np.ndarray, E2k: np.ndarray,
                       sensor_names=None, actuator_names=None, rtol: float | None = None,
                       backend: str = "clarabel", settings: Settings = DEFAULTS) -> AnalysisReport:
    """The same checks for a general periodic controller (Ac, Bc, Cc, Dc), e.g. the one of
    ``mrdesign bound``."""
    from mrdesign.lmi.bound import BoundLMI

    Acl, Bcl, Ccl, Dcl = BoundLMI(plant, E1k, E2k).closed_loop(controller)
    stab = StabilityReport(None, None, spectral_radius(monodromy(Acl)))
    return analyze_loop(Acl, Bcl, Ccl, Dcl, stab,
                        _schedule_rows(plant, sensor_names, actuator_names), rtol, backend,
                        settings)
