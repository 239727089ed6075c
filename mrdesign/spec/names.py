"""``plant.states`` of a spec read into state names and units.

``plant.states`` lists one entry per state, in the order of A's rows: a name (``angle``) or a
mapping with a name and a unit (``{name: angle, unit: rad}``). Without it the states are
``x1 .. xn`` without units (:func:`mrdesign.spec.model.default_states`).
"""

from __future__ import annotations

from typing import Any

from mrdesign.spec.model import default_states
from mrdesign.spec.validate import Problems, describe, unknown_keys

STATE_KEYS = ("name", "unit")


def states(value: Any, n: int | None, problems: Problems) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``plant.states`` read into (names, units), each of length n ("" for no unit); the
    defaults x1 .. xn when absent or wrong (the problem is added)."""
    if n is None:
        return (), ()
    fallback = default_states(n), ("",) * n
    if value is None:
        return fallback
    if not isinstance(value, list):
        problems.add("plant.states", f"expected a list of {n} state names (one per row of "
                                     f"plant.A), got {describe(value)}")
        return fallback
    if len(value) != n:
        problems.add("plant.states", f"{n} entries expected (one per row of plant.A), got "
                                     f"{len(value)}")
        return fallback
    names, units = [], []
    ok = True
    for i, entry in enumerate(value):
        where = f"plant.states[{i}]"
        unit: Any = ""
        if isinstance(entry, dict):
            unknown_keys(entry, STATE_KEYS, where, problems)
            name, unit = entry.get("name"), entry.get("unit", "")
            if name is None:
                problems.add(f"{where}.name", "missing")
                ok = False
                continue
            if not isinstance(unit, str):
                problems.add(f"{where}.unit", f"expected a string such as rad or m/s, got "
                                              f"{describe(unit)}")
                ok = False
            where += ".name"
        else:
            name = entry
        if not isinstance(name, str) or not name.strip():
            problems.add(where, f"expected a non-empty string, got {describe(name)}")
            ok = False
            continue
        names.append(name.strip())
        units.append(unit.strip() if isinstance(unit, str) else "")
    dup = sorted({s for s in names if names.count(s) > 1})
    if dup:
        problems.add("plant.states", f"names must differ: {', '.join(dup)} repeated")
        ok = False
    return (tuple(names), tuple(units)) if ok else fallback
