"""One-dimensional minimisation of a convex function on an interval: golden-section search."""

from __future__ import annotations

from typing import Callable


def golden_section(f: Callable[[float], float], lo: float, hi: float,
                   steps: int) -> tuple[float, float]:
    """The bracket [lo, hi] of a unimodal f's minimiser after ``steps`` golden-section steps:
    each evaluates f at the two inner points 0.382 and 0.618 of the way and keeps the part
    around the lower. The caller evaluates where it likes in the final bracket (its
    midpoint)."""
    for _ in range(steps):
        a, b = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        if f(a) < f(b):
            hi = b
        else:
            lo = a
    return lo, hi
