"""Continuous-time plants: the zero-order-hold discretisation at the spec's sample time, and the
conversion of channel periods in seconds or rates in Hz into whole steps."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

#: a period or rate is a whole number of steps when it is within this (relative) of one
WHOLE_STEPS_RTOL = 1e-9


def zero_order_hold(A: np.ndarray, B: np.ndarray, B2: np.ndarray, h: float):
    """(A_d, B_d, B2_d) of dx/dt = A x + B u + B2 dv with u and dv held over each step of h
    seconds: A_d = e^{A h}, [B_d B2_d] = ∫_0^h e^{A s} ds [B B2] (scipy.signal.cont2discrete,
    method ``zoh``)."""
    from scipy.signal import cont2discrete

    n, m = A.shape[0], B.shape[1]
    BB = np.hstack([B, B2])
    Ad, Bd, *_ = cont2discrete((A, BB, np.eye(n), np.zeros((n, BB.shape[1]))), h,
                               method="zoh")
    return Ad, Bd[:, :m], Bd[:, m:]


def steps_of(value: float, unit: str, h: float) -> tuple[int | None, str]:
    """A channel's ``period_s`` (unit ``s``) or ``rate_hz`` (unit ``Hz``) in steps of h
    seconds: (steps, "") when whole, else (None, why, with the nearest valid values)."""
    steps = value / h if unit == "s" else 1.0 / (value * h)
    k = round(steps)
    if k >= 1 and abs(steps - k) <= WHOLE_STEPS_RTOL * steps:
        return int(k), ""
    cands = sorted({max(1, math.floor(steps)), max(1, math.ceil(steps))})
    shown = [f"{k * h:.6g} s ({k} step{'s' if k > 1 else ''})" if unit == "s" else
             f"{1.0 / (k * h):.6g} Hz ({k} step{'s' if k > 1 else ''})" for k in cands]
    return None, (f"{value:g} {unit} is {steps:.6g} steps of sample_time {h:g} s, not a whole "
                  f"number; nearest valid: {', '.join(shown)}")


def common_base_period(periods_s: list[float]) -> Fraction | None:
    """The largest step of which every period (seconds) is a whole multiple, as a fraction of
    a second (1/300 for 100 Hz and 30 Hz), each period read as the nearest fraction with a
    denominator up to 10⁶; None when there is none that small."""
    fracs = [Fraction(p).limit_denominator(10**6) for p in periods_s if p > 0]
    if not fracs:
        return None
    num, den = fracs[0].numerator, fracs[0].denominator
    for f in fracs[1:]:
        num, den = math.gcd(num, f.numerator), den * f.denominator // math.gcd(den, f.denominator)
    base = Fraction(num, den)
    return base if base > 0 else None


def continuous_hint(spec, radius: float) -> str:
    """A hint for a design that fails on a discrete plant whose A has a spectral radius above
    ``radius`` (a discrete model of a physical plant sampled fast enough has ρ(A) near 1): A may
    be a continuous-time model given without ``plant.domain: continuous``. "" otherwise."""
    if spec.domain != "discrete" or spec.A.size == 0 or not np.isfinite(spec.A).all():
        return ""
    rho = float(np.max(np.abs(np.linalg.eigvals(spec.A))))
    if not rho > radius:
        return ""
    return (f"plant.A has spectral radius {rho:.3g} as a discrete-time model (x(k+1) = A x(k)); "
            "if it is a continuous-time model dx/dt = A x, set plant.domain: continuous and "
            "sample_time (seconds per step)")
