"""``models:`` of a spec read into the members of a family of plants.

Each entry has a ``name`` and any of the plant's matrices A, B, B2, C, D, with the plant's
shapes and domain; a matrix it does not give is the plant's (B2 follows the entry's B when the
plant gives no B2 of its own, as the plant's B2 follows its B). The plant itself is the model
named ``nominal``. A continuous family is discretised at the spec's sample time like the plant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mrdesign.spec.continuous import zero_order_hold
from mrdesign.spec.model import NOMINAL, PLANT_MATRICES, Model
from mrdesign.spec.validate import (Problems, describe, mapping, matrix, readonly, shape_str,
                                    unknown_keys)

MODEL_KEYS = ("name",) + PLANT_MATRICES


def models(value: Any, plant, given: dict, sample_time: float | None,
           problems: Problems) -> tuple[Model, ...]:
    """The entries of ``models:`` as :class:`Model` values (none when absent or when the
    plant itself did not validate); every problem is added, naming the entry and field.
    ``plant`` is the loader's plant block (its matrices, domain and continuous form) and
    ``given`` the plant mapping as written."""
    if value is None:
        return ()
    if not isinstance(value, list) or not value:
        problems.add("models", f"expected a non-empty list of models ({{name, A, B, ...}}), "
                               f"got {describe(value)}")
        return ()
    if plant.A is None or plant.B is None or plant.C is None or plant.D is None:
        return ()                   # the plant's own problems are reported already
    out, seen = [], {NOMINAL}
    for i, entry in enumerate(value):
        where = f"models[{i}]"
        if mapping(entry, where, problems) is None:
            continue
        unknown_keys(entry, MODEL_KEYS, where, problems)
        name = entry.get("name")
        if not isinstance(name, str) or not name.strip():
            problems.add(f"{where}.name", f"expected a non-empty string, got {describe(name)}")
            continue
        name = name.strip()
        if name in seen:
            problems.add(f"{where}.name", f"duplicate model name {name!r}"
                         + (" (nominal is the plant itself)" if name == NOMINAL else ""))
            continue
        seen.add(name)
        model = _model(entry, name, where, plant, given, sample_time, problems)
        if model is not None:
            out.append(model)
    return tuple(out)


def _model(entry: dict, name: str, where: str, plant, given: dict,
           sample_time: float | None, problems: Problems) -> Model | None:
    """One entry, its matrices checked against the plant's shapes; None when any is wrong."""
    continuous = plant.domain == "continuous"
    base = dict(zip(("A", "B", "B2"), plant.continuous)) if continuous else {
        "A": plant.A, "B": plant.B, "B2": plant.B2}
    base.update(C=plant.C, D=plant.D)
    if continuous and plant.continuous is None:
        return None                 # no sample time: reported on the plant
    mats, ok = {}, True
    for key in PLANT_MATRICES:
        if key not in entry:
            mats[key] = base[key]
            continue
        X = matrix(entry[key], f"{where}.{key}", problems)
        if X is None:
            ok = False
        elif X.shape != base[key].shape:
            problems.add(f"{where}.{key}", f"{shape_str(base[key].shape)} expected (the shape "
                                           f"of plant.{key}), got {shape_str(X.shape)}")
            ok = False
        else:
            mats[key] = X
    if not ok:
        return None
    if "B" in entry and "B2" not in entry and "B2" not in given:
        mats["B2"] = mats["B"]      # the plant's B2 is its B: the model's follows its own B
    A, B, B2 = mats["A"], mats["B"], mats["B2"]
    cont = None
    if continuous:
        cont = tuple(readonly(X) for X in (A, B, B2))
        A, B, B2 = zero_order_hold(A, B, B2, sample_time)
    if not all(np.isfinite(X).all() for X in (A, B, B2)):
        problems.add(where, "its discretised matrices overflow (not finite)")
        return None
    return Model(name=name, A=readonly(A), B=readonly(B), B2=readonly(B2),
                 C=readonly(mats["C"]), D=readonly(mats["D"]), continuous=cont)
