"""One-dimensional minimisation of a convex function on an interval: golden-section search."""

from __future__ import annotations

from typing import Callable

import numpy as np

def golden_section(f: Callable[[float], float], a: float, b: float,
                   steps: int) -> tuple[float, float]:
    """(x, f(x)) of the least value seen by ``steps`` golden-section steps on [a, b], for a
    unimodal f: each step keeps the sub-interval around the lower of its two inner points
    and evaluates f once."""
    r = (np.sqrt(5.0) - 1.0) / 2.0            # the golden ratio's inverse
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(steps):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    return (c, fc) if fc < fd else (d, fd)
