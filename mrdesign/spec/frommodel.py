"""Specs from models engineers already have: a python-control ``StateSpace`` or a MATLAB file
with A, B, C (and D, Ts).

A continuous model (``dt == 0``, or ``Ts == 0`` in MATLAB) becomes ``plant.domain: continuous``
and needs the sample time of the schedule; a discrete one keeps its ``dt`` (``Ts``) as the
sample time when it has one. mrdesign's plant has no direct feedthrough from u to y, so a
nonzero D is refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mrdesign.errors import SpecError
from mrdesign.spec.load import spec_from_dict
from mrdesign.spec.model import Spec


def _channel(entry: Any, name: str) -> dict:
    """A channel entry: an int (the period in steps) or a mapping, named ``name`` by default."""
    if isinstance(entry, dict):
        return {"name": name, **entry}
    return {"name": name, "period": entry}


def model_dict(A, B, C, D=None, dt: float | bool | None = None, sensors=None, actuators=None,
               source: str = "model", **spec_fields) -> dict:
    """The spec (as YAML data) of x⁺ = A x + B u (or dx/dt = ...), y = C x, with the
    channels and the other spec fields given. ``dt``: 0 continuous, a positive number the
    sample time of a discrete model, True or None a discrete model in steps."""
    A, B, C = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (A, B, C))
    if D is not None and np.any(np.asarray(D, dtype=float) != 0):
        raise SpecError([f"{source}: D is nonzero: mrdesign's plant has no direct feedthrough "
                         "from u to y (y = C x + D dw, D for the measurement noise)"])
    q, m = C.shape[0], B.shape[1]
    labels_y = spec_fields.pop("output_names", None) or [f"y{i + 1}" for i in range(q)]
    labels_u = spec_fields.pop("input_names", None) or [f"u{j + 1}" for j in range(m)]
    sensors = [1] * q if sensors is None else list(sensors)
    actuators = [1] * m if actuators is None else list(actuators)
    plant_extra = spec_fields.pop("plant", {}) or {}
    data: dict = {}
    if "name" in spec_fields:
        data["name"] = spec_fields.pop("name")
    given_h = spec_fields.pop("sample_time", None)
    continuous = dt is not True and dt is not None and float(dt) == 0.0
    if continuous:
        if given_h is None:
            raise SpecError([f"{source}: a continuous-time model needs sample_time (seconds "
                             "per step of the schedule) to be discretised"])
        data["sample_time"] = float(given_h)
    elif dt is not True and dt is not None:
        if given_h is not None and abs(float(given_h) - float(dt)) > 1e-12 * float(dt):
            raise SpecError([f"{source}: sample_time {given_h} differs from the model's "
                             f"dt = {dt} (a discrete model runs at its own dt)"])
        data["sample_time"] = float(dt)
    elif given_h is not None:
        data["sample_time"] = float(given_h)
    data["plant"] = {**({"domain": "continuous"} if continuous else {}),
                     "A": A.tolist(), "B": B.tolist(), "C": C.tolist(),
                     **{k: v if k == "states" else np.asarray(v, dtype=float).tolist()
                        for k, v in plant_extra.items()}}
    data["sensors"] = [_channel(e, n) for e, n in zip(sensors, labels_y)] + [
        _channel(e, f"y{i + 1}") for i, e in enumerate(sensors[len(labels_y):],
                                                          len(labels_y))]
    data["actuators"] = [_channel(e, n) for e, n in zip(actuators, labels_u)] + [
        _channel(e, f"u{j + 1}") for j, e in enumerate(actuators[len(labels_u):],
                                                          len(labels_u))]
    data.update(spec_fields)
    return data


def spec_from_statespace(sys, sensors=None, actuators=None, **spec_fields) -> Spec:
    """A validated spec from a python-control ``StateSpace``.

    Parameters
    ----------
    sys : control.StateSpace
        The plant: continuous (``dt == 0``; then ``sample_time=`` is required) or discrete
        (its ``dt``, when a number, becomes the sample time). D must be zero.
    sensors, actuators : list, optional
        One entry per output (input): a period in steps, or a channel mapping such as
        ``{"rate_hz": 100}`` or ``{"period_s": 0.05}``; default every step. Names default to
        the system's output (input) labels, the state names (``plant.states``) to its state
        labels unless they are python-control's defaults ``x[i]``.
    **spec_fields
        Other spec fields: ``name``, ``sample_time``, ``input_model``, ``evaluation``,
        ``design``, ``simulation``, ``expect``, and ``plant={"B2": ..., "D": ...}`` for the
        noise inputs.

    Returns
    -------
    Spec
        Validated as a YAML spec is (every problem raised at once as a ``SpecError``); its
        ``source_text`` is the YAML, so result files are self-contained.
    """
    if not all(hasattr(sys, k) for k in ("A", "B", "C", "D", "dt")):
        raise SpecError([f"expected a control.StateSpace, got {type(sys).__name__} (convert a "
                         "transfer function with control.ss(sys))"], "spec_from_statespace")
    labels = {"output_names": list(getattr(sys, "output_labels", []) or []) or None,
              "input_names": list(getattr(sys, "input_labels", []) or []) or None}
    given = [str(s) for s in getattr(sys, "state_labels", []) or []]
    if given and given != [f"x[{i}]" for i in range(len(given))]:     # not control's default
        plant = dict(spec_fields.get("plant") or {})
        plant.setdefault("states", given)
        spec_fields["plant"] = plant
    data = model_dict(sys.A, sys.B, sys.C, sys.D, sys.dt, sensors, actuators,
                      source="StateSpace", **labels, **spec_fields)
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    return spec_from_dict(data, name=data.get("name", "statespace"), source_text=text)


def spec_text_from_mat(path: str | Path, sample_time: float | None = None) -> str:
    """The YAML of a spec from a MATLAB file with variables A, B, C and optionally D and Ts
    (Ts = 0: continuous; Ts > 0: discrete at Ts; absent: continuous when ``sample_time`` is
    given, to be discretised at it, else discrete in steps), every channel every step. Raises
    SpecError naming the variable and its shape for a missing or misshapen one."""
    import scipy.io

    p = Path(path)
    try:
        mat = scipy.io.loadmat(p)
    except FileNotFoundError:
        raise SpecError(["file not found"], str(p)) from None
    except (ValueError, OSError, TypeError) as exc:
        raise SpecError([f"not a readable MATLAB file ({exc})"], str(p)) from None
    problems = [f"{k}: missing (a matrix)" for k in ("A", "B", "C") if k not in mat]
    if problems:
        raise SpecError(problems, str(p))

    def var(k):
        v = np.asarray(mat[k])
        if v.dtype.kind not in "fiu" or v.ndim != 2:
            raise SpecError([f"{k}: a real 2-D matrix expected, got dtype {v.dtype} shape "
                             f"{v.shape}"], str(p))
        return v.astype(float)

    A, B, C = var("A"), var("B"), var("C")
    n = A.shape[0]
    checks = [(A.shape == (n, n), f"A: square expected, got {A.shape[0]}x{A.shape[1]}"),
              (B.shape[0] == n, f"B: {n} rows expected (rows of A), got {B.shape[0]}x"
                                f"{B.shape[1]}"),
              (C.shape[1] == n, f"C: {n} columns expected (columns of A), got {C.shape[0]}x"
                                f"{C.shape[1]}")]
    bad = [msg for ok, msg in checks if not ok]
    if bad:
        raise SpecError(bad, str(p))
    D = var("D") if "D" in mat else None
    if D is not None and D.shape != (C.shape[0], B.shape[1]) and D.size:
        raise SpecError([f"D: {C.shape[0]}x{B.shape[1]} expected (outputs x inputs), got "
                         f"{D.shape[0]}x{D.shape[1]}"], str(p))
    dt = None
    if "Ts" in mat:
        ts = np.asarray(mat["Ts"], dtype=float).ravel()
        if ts.size != 1 or not np.isfinite(ts[0]) or ts[0] < 0:
            raise SpecError([f"Ts: a non-negative scalar expected, got {ts.tolist()}"], str(p))
        dt = float(ts[0])
    fields = {"name": p.stem, "design": {"iterations": 60}, "expect": {"stable": True}}
    if sample_time is not None:
        fields["sample_time"] = sample_time
    if dt is None:
        # no Ts: a model in steps, unless a sample time is given, which only a continuous
        # model needs (a discrete one runs at its own Ts): then it is continuous
        dt = 0.0 if sample_time is not None else True
    data = model_dict(A, B, C, D, dt, source=str(p), **fields)
    spec_from_dict(data, name=p.stem, path=str(p))          # refused here, before writing
    head = (f"# made by `mrdesign new --from-mat {p.name}`: every channel runs every step; set "
            f"each sensor's and actuator's period (steps), period_s or rate_hz\n")
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
