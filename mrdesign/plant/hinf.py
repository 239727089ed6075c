"""The H∞ norm of a stable discrete-time LTI system G(z) = D + C (zI - A)⁻¹ B.

Two implementations of the same two-step method (Bruinsma & Steinbuch, 1990):

- :func:`hinf_peak_dt`, in numpy, used for every γ of a design. A lower bound γ_lb is the
  largest singular value at ω = 0, π, a hint frequency and the frequency of the pole nearest
  the unit circle (and ‖D‖, which never exceeds the norm of a stable causal system: G is
  analytic outside the unit disc, ∞ included). At γ = γ_lb (1 + 2 rtol) the frequencies where
  a singular value of G(e^{jω}) equals γ are the angles of the generalised eigenvalues on the
  unit circle of the symplectic pencil

      z [I 0; H Fᵀ] - [F G; 0 I],   R = γ²I - DᵀD,  F = A + B R⁻¹ DᵀC,
      G = B R⁻¹ Bᵀ,  H = Cᵀ (I + D R⁻¹ Dᵀ) C,

  of order 2n, whatever the number of inputs and outputs (the eliminated input u and
  co-state q of γ²u = G(z)ᴴ G(z) u). With none, the norm lies in [γ_lb, γ]; otherwise the
  midpoints of consecutive crossings are evaluated, γ_lb rises, and the test repeats. A lifted
  loop has a few states and hundreds of inputs and outputs; its frequency response is the cost,
  and this method evaluates it at a handful of frequencies.
- :func:`hinf_peak_ab13dd`, SLICOT AB13DD through slycot, exactly as python-control's
  ``linfnorm`` calls it (without importing python-control, which takes 1.5 s): the final
  verification's norm (:mod:`mrdesign.checks.verify`), independent of the first, and the
  first's fallback when γ²I - DᵀD is nearly singular at the lower bound
  (``Settings.hinf.feedthrough_margin``) or its crossings do not settle
  (``Settings.hinf.max_sweeps``).

The returned norm is a lower bound attained at the returned frequency (up to the rounding of
one frequency response), within ``Settings.hinf.rtol`` of the supremum.
"""

from __future__ import annotations

import numpy as np

from mrdesign.settings import DEFAULTS, Settings
from mrdesign.linalg.blas import flapack


def sigma_max_at(A, B, C, D, omega: float) -> float:
    """Largest singular value of C (e^{jω} I - A)^{-1} B + D: a lower bound of the H∞ norm
    (in real arithmetic at ω = 0 and π)."""
    n = A.shape[0]
    if omega == 0.0 or omega == np.pi:
        z = 1.0 if omega == 0.0 else -1.0
    else:
        z = np.exp(1j * omega)
    G = C @ np.linalg.solve(z * np.eye(n) - A, B) + D
    return float(np.linalg.svd(G, compute_uv=False)[0]) if G.size else 0.0


def _trivial(A, B, C, D) -> tuple[float, float] | None:
    """(norm, frequency) where no search is needed: unstable, no state, no input or output."""
    if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return float("inf"), float("nan")
    if A.size == 0:
        return (float(np.linalg.norm(D, 2)) if D.size else 0.0), 0.0
    if B.shape[1] == 0 or C.shape[0] == 0:
        return 0.0, 0.0                  # G = 0
    return None


def hinf_peak_ab13dd(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                     tol: float = DEFAULTS.hinf.rtol) -> tuple[float, float]:
    """(H∞ norm, peak frequency in rad/sample) by SLICOT AB13DD; inf (frequency nan) when A
    is not Schur stable."""
    done = _trivial(A, B, C, D)
    if done is not None:
        return done
    from slycot import ab13dd

    A, B, C, D = (np.asarray(X, dtype=float) for X in (A, B, C, D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    jobd = "Z" if not np.any(D) else "D"
    # the arguments of control.linfnorm: discrete, E = I, equilibrated
    gpeak, fpeak = ab13dd("D", "I", "S", jobd, n, m, p, A, np.eye(n), B, C, D, tol)
    return float(gpeak), float(fpeak)


def crossings(A, B, C, D, gamma: float, uc_rtol: float) -> np.ndarray:
    """The frequencies in [0, π] (sorted) where a singular value of G(e^{jω}) equals γ, for
    γ > ‖D‖: the unit-circle eigenvalues of the symplectic pencil (module docstring), within
    ``uc_rtol`` of the circle in modulus."""
    n, m = A.shape[0], B.shape[1]
    R = gamma * gamma * np.eye(m) - D.T @ D
    np.linalg.cholesky(R)                      # LinAlgError unless γ > ‖D‖
    Rinv = np.linalg.solve(R, np.hstack([B.T, D.T @ C]))
    RB, RDC = Rinv[:, :n], Rinv[:, n:]
    F = A + B @ RDC
    H = C.T @ C + (C.T @ D) @ RDC
    I, Z = np.eye(n), np.zeros((n, n))
    left = np.block([[F, B @ RB], [Z, I]])
    right = np.block([[I, Z], [(H + H.T) / 2, F.T]])
    # the QZ algorithm (LAPACK dggev), as scipy.linalg.eig(left, right) without importing it
    ar, ai, beta, _, _, _, info = flapack().dggev(left, right, compute_vl=0, compute_vr=0,
                                                  overwrite_a=1, overwrite_b=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"dggev: info {info}")
    alpha = ar + 1j * ai
    ma, mb = np.abs(alpha), np.abs(beta)
    on = (mb > 0) & (np.abs(ma - mb) <= uc_rtol * np.maximum(ma, mb))
    return np.sort(np.abs(np.angle(alpha[on] / beta[on])))


def _resonance(A) -> float | None:
    """The angle of A's complex eigenvalue nearest the unit circle, or None (real
    eigenvalues' frequencies, 0 and π, are tried anyway)."""
    lam = np.linalg.eigvals(A)
    angle = np.abs(np.angle(lam))
    near = np.where((angle > 0) & (angle < np.pi), 1.0 - np.abs(lam), np.inf)
    i = int(np.argmin(near))
    return float(angle[i]) if np.isfinite(near[i]) else None


def hinf_peak_dt(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 hint: float | None = None,
                 settings: Settings = DEFAULTS) -> tuple[float, float]:
    """(H∞ norm, peak frequency in rad/sample) of the discrete-time system (A, B, C, D) by the
    symplectic pencil (module docstring); ``hint``: a frequency to try first (a previous
    peak). inf (frequency nan) when A is not Schur stable."""
    done = _trivial(A, B, C, D)
    if done is not None:
        return done
    A, B, C, D = (np.asarray(X, dtype=float) for X in (A, B, C, D))
    tol = settings.hinf.rtol
    trial = [0.0, np.pi]
    if hint is not None and np.isfinite(hint) and 0.0 < abs(hint) < np.pi:
        trial.append(float(abs(hint)))
    pole = _resonance(A)
    if pole is not None:
        trial.append(pole)
    best, omega = max((sigma_max_at(A, B, C, D, w), w) for w in trial)
    d = float(np.linalg.norm(D, 2)) if np.any(D) else 0.0
    if best <= 0.0 or d >= (1.0 - settings.hinf.feedthrough_margin) * best:
        return hinf_peak_ab13dd(A, B, C, D, tol)
    for _ in range(settings.hinf.max_sweeps):
        gamma = (1.0 + 2.0 * tol) * best
        try:
            w = crossings(A, B, C, D, gamma, settings.hinf.unit_circle_rtol)
        except (np.linalg.LinAlgError, ValueError):
            return hinf_peak_ab13dd(A, B, C, D, tol)
        if w.size == 0:
            return best, omega
        mids = (w[:-1] + w[1:]) / 2 if w.size > 1 else w
        top, at = max((sigma_max_at(A, B, C, D, float(x)), float(x)) for x in mids)
        if top > best:
            best, omega = top, at
        if top <= gamma:
            # every interval between crossings is below γ: no frequency exceeds it
            return best, omega
    return hinf_peak_ab13dd(A, B, C, D, tol)


def hinf_norm_dt(A, B, C, D, settings: Settings = DEFAULTS) -> float:
    """H∞ norm of the discrete-time LTI system (A, B, C, D) (:func:`hinf_peak_dt`); inf when
    A is not Schur stable."""
    return hinf_peak_dt(A, B, C, D, settings=settings)[0]
