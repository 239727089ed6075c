"""The spec loader's validators: each checks one value, records every problem with its path
(``plant.B``, ``sensors[1].offset``) and what was expected, and returns the value or None."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from mrdesign.spec.model import MAX_DIMENSION, Option


class Problems(list):
    def add(self, path: str, msg: str) -> None:
        self.append(f"{path}: {msg}")


def describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        s = value if len(value) <= 30 else value[:27] + "..."
        return f"string {s!r}"
    if value is None:
        return "nothing (null)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return repr(value)


def is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def finite_number(v: Any, path: str, problems: Problems) -> float | None:
    if not is_number(v):
        problems.add(path, f"expected a number, got {describe(v)}")
        return None
    f = float(v)
    if not math.isfinite(f):
        problems.add(path, f"expected a finite number, got {f}")
        return None
    return f


def integer(v: Any, path: str, problems: Problems, minimum: int | None = None,
         what: str = "an integer") -> int | None:
    ok = isinstance(v, numbers.Integral) and not isinstance(v, bool)
    if not ok and isinstance(v, float) and math.isfinite(v) and v.is_integer():
        ok, v = True, int(v)
    if not ok:
        problems.add(path, f"expected {what}, got {describe(v)}")
        return None
    v = int(v)
    if minimum is not None and v < minimum:
        problems.add(path, f"expected {what}, got {v}")
        return None
    return v


def unknown_keys(d: dict, allowed: tuple[str, ...], path: str, problems: Problems) -> None:
    for key in d:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            problems.add(where, f"unknown key (allowed: {', '.join(allowed)})")


def mapping(v: Any, path: str, problems: Problems) -> dict | None:
    if not isinstance(v, dict):
        problems.add(path, f"expected a mapping, got {describe(v)}")
        return None
    return v


def shape_str(shape: tuple[int, ...]) -> str:
    return "x".join(str(s) for s in shape)


def matrix(v: Any, path: str, problems: Problems) -> np.ndarray | None:
    """A 2-D list of finite numbers (or a scalar for 1x1) → float array, else None."""
    if is_number(v):
        f = finite_number(v, path, problems)
        return None if f is None else np.array([[f]])
    if not isinstance(v, list) or not v:
        problems.add(path, f"expected a matrix (a list of rows), got {describe(v)}")
        return None
    if not all(isinstance(r, list) for r in v):
        problems.add(path, "expected a matrix (a list of rows, each a list of numbers), "
                           "got a list whose entries are not all lists")
        return None
    if len(v) > MAX_DIMENSION or any(len(r) > MAX_DIMENSION for r in v):
        problems.add(path, f"too large: at most {MAX_DIMENSION} rows and columns are accepted")
        return None
    widths = {len(r) for r in v}
    if len(widths) != 1 or 0 in widths:
        problems.add(path, "rows of unequal or zero length "
                           f"({', '.join(str(len(r)) for r in v[:8])}{'...' if len(v) > 8 else ''})")
        return None
    out = np.empty((len(v), len(v[0])))
    bad = 0
    for i, row in enumerate(v):
        for j, x in enumerate(row):
            if is_number(x) and math.isfinite(float(x)):
                out[i, j] = float(x)
                continue
            bad += 1
            if bad <= 3:
                kind = "finite number" if is_number(x) else "number"
                problems.add(f"{path}[{i}][{j}]", f"expected a {kind}, got {describe(x)}")
    if bad > 3:
        problems.add(path, f"{bad - 3} more entries are not finite numbers")
    return None if bad else out


def vector(v: Any, length: int | tuple[int, ...], path: str,
            problems: Problems) -> tuple[float, ...] | None:
    lengths = (length,) if isinstance(length, int) else length
    if is_number(v) and 1 in lengths:
        f = finite_number(v, path, problems)
        return None if f is None else (f,)
    if not isinstance(v, list):
        problems.add(path, f"expected a list of numbers, got {describe(v)}")
        return None
    if len(v) not in lengths:
        exp = " or ".join(str(n) for n in lengths)
        problems.add(path, f"{exp} entries expected, got {len(v)}")
        return None
    vals = [finite_number(x, f"{path}[{i}]", problems) for i, x in enumerate(v)]
    return None if any(x is None for x in vals) else tuple(vals)  # type: ignore[arg-type]


def choice(v: Any, choices: tuple[str, ...], path: str, problems: Problems) -> str | None:
    if not isinstance(v, str) or v not in choices:
        problems.add(path, f"expected one of {', '.join(choices)}, got {describe(v)}")
        return None
    return v


def integer_words(minimum) -> str:
    return {0: "a non-negative integer", 1: "a positive integer"}.get(minimum, "an integer")


def number_words(o: Option) -> str:
    if o.minimum is not None and o.exclusive_maximum is not None:
        return f"a number in [{o.minimum:g}, {o.exclusive_maximum:g})"
    if o.exclusive_minimum is not None and o.maximum is not None:
        return f"a number in ({o.exclusive_minimum:g}, {o.maximum:g}]"
    if o.exclusive_minimum == 0:
        return "a positive number"
    if o.minimum is not None:
        return f"a number >= {o.minimum:g}"
    return "a number"


def option(v: Any, path: str, o: Option, problems: Problems) -> Any:
    """The value of a scalar option checked against its :class:`Option`, or None."""
    if o.auto and v == "auto":
        return v
    if o.kind == "integer":
        if o.auto and isinstance(v, str):
            problems.add(path, f"expected {integer_words(o.minimum)} or auto, got {describe(v)}")
            return None
        val = integer(v, path, problems, o.minimum, integer_words(o.minimum))
        if val is not None and o.maximum is not None and val > o.maximum:
            problems.add(path, f"at most {o.maximum}, got {val}")
            return None
        return val
    if o.kind == "number":
        val = finite_number(v, path, problems)
        if val is None:
            return None
        if ((o.minimum is not None and val < o.minimum)
                or (o.exclusive_minimum is not None and val <= o.exclusive_minimum)
                or (o.maximum is not None and val > o.maximum)
                or (o.exclusive_maximum is not None and val >= o.exclusive_maximum)):
            problems.add(path, f"expected {number_words(o)}, got {val}")
            return None
        return val
    if o.kind == "choice":
        return choice(v.upper() if o.case_insensitive and isinstance(v, str) else v,
                       o.choices, path, problems)
    if o.kind == "boolean":
        if not isinstance(v, bool):
            problems.add(path, f"expected true or false, got {describe(v)}")
            return None
        return v
    raise ValueError(f"not a scalar option kind: {o.kind}")


def eval_matrix(v: Any, path: str, cols: int | None, M: int | None,
                 problems: Problems) -> np.ndarray | None:
    """A constant matrix, or a list of M matrices (an M-periodic one)."""
    periodic = isinstance(v, list) and v and all(isinstance(r, list) for r in v) and \
        all(isinstance(x, list) for r in v for x in r)
    if not periodic:
        mat = matrix(v, path, problems)
        if mat is not None and cols is not None and mat.shape[1] != cols:
            problems.add(path, f"{cols} columns expected, got {shape_str(mat.shape)}")
            return None
        return mat
    if M is not None and len(v) != M:
        problems.add(path, f"a list of M = {M} matrices expected (one per k), got {len(v)}")
        return None
    mats = [matrix(x, f"{path}[{k}]", problems) for k, x in enumerate(v)]
    if any(x is None for x in mats):
        return None
    shapes = {x.shape for x in mats}  # type: ignore[union-attr]
    if len(shapes) != 1:
        problems.add(path, "the M matrices differ in shape: "
                           + ", ".join(sorted(shape_str(s) for s in shapes)))
        return None
    stack = np.stack(mats)  # type: ignore[arg-type]
    if cols is not None and stack.shape[2] != cols:
        problems.add(path, f"{cols} columns expected, got {shape_str(stack.shape[1:])}")
        return None
    return stack


def readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a
