"""YAML spec → validated, frozen :class:`Spec` (docs/spec.md).

Every problem is collected with its path (``plant.B``, ``sensors[1].offset``) and what was
expected, and all of them are raised together as one :class:`~mrdesign.errors.SpecError`
before any solver runs. YAML is read with a safe loader that also refuses duplicate keys.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mrdesign.errors import SpecError
from mrdesign.spec.channels import channels
from mrdesign.spec.continuous import common_base_period, zero_order_hold
from mrdesign.spec.family import models as family_models
from mrdesign.spec.names import states as state_names
from mrdesign.spec.rates import rates as rate_candidates
from mrdesign.spec.model import (DESIGN_KEYS, DESIGN_OPTIONS, DOMAINS, EVAL_KEYS,
                                 EVALUATION_PRESETS, FRACTION_PATTERN, EXPECT_KEYS, EXPECT_OPTIONS, INPUT_MODELS,
                                 PLANT_KEYS, PLANT_MATRICES, SIM_KEYS, SIMULATION_OPTIONS,
                                 MAX_DIMENSION, MAX_SPEC_BYTES, TOP_KEYS, DesignOptions, Evaluation,
                                 SimulationOptions, Spec)
from mrdesign.spec.schedule import schedule_period
from mrdesign.spec.validate import (Problems, choice, describe, eval_matrix, finite_number,
                                    mapping, matrix, option, readonly, shape_str,
                                    unknown_keys, vector)

# --------------------------------------------------------------------------------------------
# YAML


class _SafeUniqueLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """The safe loader (libyaml's parser where PyYAML has it: several times faster on large
    matrices) that refuses duplicate mapping keys (a typo must not be silent)."""


def _construct_mapping(loader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "mapping key is not a scalar", key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})",
                key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.constructor.SafeConstructor.construct_mapping(loader, node, deep=deep)


_SafeUniqueLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)

# YAML 1.1 reads 1e-2 and 1E5 (an exponent without a decimal point) as strings; YAML 1.2 and
# every engineer read them as numbers
_SafeUniqueLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))

_FRACTION = re.compile(FRACTION_PATTERN)


def _yaml_error_line(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    return f"not valid YAML: {problem}{where}"


def parse_yaml(text: str, source: str | None = None) -> Any:
    """Parse YAML text with the safe, duplicate-refusing loader; errors become SpecError."""
    try:
        return yaml.load(text, Loader=_SafeUniqueLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise SpecError([_yaml_error_line(exc)], source) from None
    except RecursionError:
        raise SpecError(["not valid YAML: nested too deeply"], source) from None


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file.

    Parameters
    ----------
    path : str or Path
        A YAML spec (docs/spec.md).

    Returns
    -------
    Spec
        The validated, frozen spec: the plant matrices ``A B B2 C D``, ``sensors``,
        ``actuators``, the schedule period ``M``, the design-plant order ``N_d``, and the
        ``design``, ``simulation`` and ``expect`` blocks.

    Raises
    ------
    SpecError
        Every problem found, each naming its path (``plant.B: 3x2 expected ...``).
    """
    p = Path(path)
    if p.suffix in (".npz", ".json", ".mat") and p.is_file():
        what = ("a MATLAB file: make a spec of it with mrdesign new SPEC.yaml --from-mat "
                f"{p.name}" if p.suffix == ".mat" else
                "a result file, not a spec: check a design with mrdesign analyze")
        raise SpecError([f"this is {what}"], str(p))
    try:
        size = p.stat().st_size
        if size > MAX_SPEC_BYTES and p.is_file():
            raise SpecError([f"too large: {size / 2**20:.1f} MiB, at most "
                             f"{MAX_SPEC_BYTES // 2**20} MiB of YAML (plants of at most "
                             f"{MAX_DIMENSION} states, inputs and outputs)"], str(p))
        raw = p.read_bytes()
    except FileNotFoundError:
        raise SpecError(["file not found"], str(p)) from None
    except IsADirectoryError:
        raise SpecError(["is a directory, a YAML spec file was expected"], str(p)) from None
    except OSError as exc:
        raise SpecError([f"cannot read: {exc.strerror}"], str(p)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError(["not UTF-8 text"], str(p)) from None
    return spec_from_text(text, name=p.stem, path=str(p))


def spec_from_text(text: str, name: str = "spec", path: str | None = None) -> Spec:
    """Validate spec YAML text (``name`` is the default for a spec without ``name``)."""
    if len(text) > MAX_SPEC_BYTES:
        raise SpecError([f"too large: {len(text) / 2**20:.1f} MiB, at most "
                         f"{MAX_SPEC_BYTES // 2**20} MiB of YAML"], path)
    data = parse_yaml(text, path)
    return spec_from_dict(data, name=name, path=path, source_text=text)


def spec_from_dict(data: Any, name: str = "spec", path: str | None = None,
                   source_text: str = "") -> Spec:
    """Validate a parsed spec (the YAML as Python data) into a :class:`Spec`; every problem
    found is reported at once (:class:`mrdesign.errors.SpecError`)."""
    problems = Problems()
    if not isinstance(data, dict):
        raise SpecError([f"(top level): expected a mapping with plant, sensors and actuators, "
                         f"got {describe(data)}"], path)
    unknown_keys(data, TOP_KEYS, "", problems)
    spec_name = data.get("name", name)
    if not isinstance(spec_name, str) or not spec_name.strip():
        problems.add("name", f"expected a non-empty string, got {describe(spec_name)}")
        spec_name = name
    sample_time = _sample_time(data, problems)
    pl = _plant(data, sample_time, problems)
    given = data.get("plant") if isinstance(data.get("plant"), dict) else {}
    members = family_models(data.get("models"), pl, given, sample_time, problems)
    sensors = actuators = None
    if data.get("sensors") is None:
        problems.add("sensors", "missing (one entry per row of plant.C)")
    else:
        sensors = channels(data["sensors"], "sensors", pl.q, "rows of plant.C", problems,
                           sample_time)
    if data.get("actuators") is None:
        problems.add("actuators", "missing (one entry per column of plant.B)")
    else:
        actuators = channels(data["actuators"], "actuators", pl.m, "columns of plant.B",
                             problems, sample_time)
    _base_period_hint(data, sample_time, problems)
    study = None
    if sensors is not None and actuators is not None:
        study = rate_candidates(data.get("rates"), [c.name for c in sensors],
                                [c.name for c in actuators], sample_time is not None, problems)
    design = _design(data, problems)
    M = _period(sensors, actuators, design, problems)
    # a DAC holds its last value: hold for a continuous plant; the paper's zero for a discrete one
    default_input = "hold" if pl.domain == "continuous" else "zero"
    input_model = choice(data.get("input_model", default_input), INPUT_MODELS, "input_model",
                         problems)
    N_d = None
    if pl.n is not None and pl.m is not None and input_model is not None:
        N_d = pl.n + (pl.m if input_model == "hold" else 0)
    if (design.formulation == "cyclic" and N_d is not None and M is not None
            and 2 * N_d * M > design.cyclic_limit):
        problems.add("design.formulation",
                     f"cyclic: the dense LMI has a P̃ of size 2·N_d·M = 2·{N_d}·{M} = "
                     f"{2 * N_d * M} > design.cyclic_limit = {design.cyclic_limit}; use "
                     f"formulation: periodic (same γ, M small LMIs) or raise the limit")
    if members and design.formulation == "cyclic":
        problems.add("design.formulation", "cyclic is for one plant; a family (models:) is "
                                           "designed in the periodic formulation")
    evaluation = _evaluation(data, pl, N_d, M, problems)
    simulation = _simulation(data, pl.n, N_d, problems)
    expect = _expect(data, problems)
    if problems:
        raise SpecError(problems, path)
    return Spec(
        name=spec_name, A=readonly(pl.A), B=readonly(pl.B), B2=readonly(pl.B2),
        C=readonly(pl.C), D=readonly(pl.D), sensors=sensors, actuators=actuators,
        input_model=input_model, evaluation=evaluation, design=design, simulation=simulation,
        expect=expect, source_text=source_text, path=path, sample_time=sample_time,
        domain=pl.domain, states=pl.states, state_units=pl.state_units, models=members,
        rates=study,
        continuous=None if pl.continuous is None else tuple(readonly(X) for X in pl.continuous))


def _base_period_hint(data: dict, sample_time: float | None, problems: Problems) -> None:
    """When some channel's period_s, rate_hz or offset_s is not a whole number of sample_time steps,
    the largest sample_time that makes every channel whole (one more line)."""
    if sample_time is None or not any("whole number" in p for p in problems):
        return
    periods = [sample_time]
    for group in ("sensors", "actuators"):
        for ch in data.get(group) or []:
            if not isinstance(ch, dict):
                continue
            for key, seconds in (("period_s", lambda v: v), ("rate_hz", lambda v: 1.0 / v),
                                 ("offset_s", lambda v: v)):
                v = ch.get(key)
                if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                    periods.append(seconds(float(v)))
    base = common_base_period(periods[1:])
    if base is not None:
        problems.add("sample_time", f"{sample_time:g} s is no common base period of the "
                                    f"channels; the largest one is {base} s "
                                    f"({float(base):.6g} s): write sample_time: {base}")


def _sample_time(data: dict, problems: Problems) -> float | None:
    """``sample_time``: seconds per step, positive, a number or a fraction such as 1/300;
    None when absent or wrong."""
    if "sample_time" not in data:
        return None
    value = data["sample_time"]
    m = _FRACTION.match(value) if isinstance(value, str) else None
    if m and float(m.group(2)) > 0:
        value = float(m.group(1)) / float(m.group(2))
    sample_time = finite_number(value, "sample_time", problems)
    if sample_time is not None and not sample_time > 0:
        problems.add("sample_time", f"expected a positive number of seconds, got "
                                    f"{describe(data['sample_time'])}")
        return None
    return sample_time


@dataclass
class _Plant:
    """The plant block as read: its matrices (None where missing or wrong), sizes, domain,
    and the continuous-time (A, B, B2) when it was discretised."""

    A: np.ndarray | None = None
    B: np.ndarray | None = None
    B2: np.ndarray | None = None
    C: np.ndarray | None = None
    D: np.ndarray | None = None
    n: int | None = None
    m: int | None = None
    q: int | None = None
    domain: str = "discrete"
    continuous: tuple | None = None
    states: tuple = ()
    state_units: tuple = ()


def _plant(data: dict, sample_time: float | None, problems: Problems) -> _Plant:
    """``plant``: A, B, C (B2 = B and D = I when not given), their shapes checked against each
    other; a continuous-time plant discretised at ``sample_time`` by zero-order hold."""
    mats: dict[str, np.ndarray | None] = dict.fromkeys(PLANT_MATRICES)
    out = _Plant()
    plant = data.get("plant")
    if plant is None:
        problems.add("plant", "missing (a mapping with A, B, C and optionally B2, D)")
    elif mapping(plant, "plant", problems) is not None:
        unknown_keys(plant, PLANT_KEYS, "plant", problems)
        for key in ("A", "B", "C"):
            if key not in plant:
                problems.add(f"plant.{key}", "missing")
        for key in PLANT_MATRICES:
            if key in plant:
                mats[key] = matrix(plant[key], f"plant.{key}", problems)
        if "domain" in plant:
            out.domain = choice(plant["domain"], DOMAINS, "plant.domain", problems) or "discrete"
    A, B, C = mats["A"], mats["B"], mats["C"]
    n = m = q = None
    if A is not None:
        if A.shape[0] != A.shape[1]:
            problems.add("plant.A", f"square matrix expected, got {shape_str(A.shape)}")
        else:
            n = A.shape[0]
    if B is not None:
        m = B.shape[1]
        if n is not None and B.shape[0] != n:
            problems.add("plant.B", f"{n}x{m} expected (rows of A x inputs), got "
                                    f"{shape_str(B.shape)}")
    if C is not None:
        q = C.shape[0]
        if n is not None and C.shape[1] != n:
            problems.add("plant.C", f"{q}x{n} expected (outputs x columns of A), got "
                                    f"{shape_str(C.shape)}")
    given = plant if isinstance(plant, dict) else {}
    B2 = mats["B2"]
    if plant is not None and isinstance(plant, dict) and "B2" not in given and B is not None:
        B2 = B.copy()
    elif B2 is not None and n is not None and B2.shape[0] != n:
        problems.add("plant.B2", f"{n} rows expected (rows of A), got {shape_str(B2.shape)}")
    D = mats["D"]
    if plant is not None and isinstance(plant, dict) and "D" not in given and q is not None:
        D = np.eye(q)
    elif D is not None and q is not None and D.shape[0] != q:
        problems.add("plant.D", f"{q} rows expected (rows of C), got {shape_str(D.shape)}")
    if out.domain == "continuous":
        if sample_time is None and "sample_time" not in data:
            problems.add("sample_time", "missing: plant.domain: continuous needs the seconds "
                                        "per step, to discretise A, B, B2 by zero-order hold")
        elif (sample_time is not None and n is not None and B is not None and B2 is not None
              and B.shape[0] == n and B2.shape[0] == n):
            out.continuous = (A, B, B2)
            A, B, B2 = zero_order_hold(A, B, B2, sample_time)
    out.A, out.B, out.B2, out.C, out.D, out.n, out.m, out.q = A, B, B2, C, D, n, m, q
    out.states, out.state_units = state_names(given.get("states"), n, problems)
    return out


def _block(data: dict, key: str, problems: Problems) -> dict | None:
    """An optional mapping block of the spec ({} when absent or null), None when it is not a
    mapping."""
    block = data.get(key, {})
    if block is None:
        block = {}
    return block if mapping(block, key, problems) is not None else None


def _design(data: dict, problems: Problems) -> DesignOptions:
    """``design``: the options of Algorithm 1 (defaults where absent)."""
    d = _block(data, "design", problems)
    if d is None:
        return DesignOptions()
    unknown_keys(d, DESIGN_KEYS, "design", problems)
    kw: dict[str, Any] = {key: option(d[key], f"design.{key}", o, problems)
                          for key, o in DESIGN_OPTIONS.items() if key in d}
    if all(v is not None for v in kw.values()):
        return DesignOptions(**kw)
    return DesignOptions()


def _period(sensors, actuators, design: DesignOptions, problems: Problems) -> int | None:
    """The schedule period M, the lcm of the channels' periods, within design.max_period."""
    if sensors is None or actuators is None:
        return None
    M = schedule_period(sensors + actuators)
    if M > design.max_period:
        periods = ", ".join(f"{c.name}: {c.period}" for c in sensors + actuators)
        problems.add("sensors/actuators",
                     f"schedule period M = lcm({periods}) = {M} exceeds the limit "
                     f"{design.max_period}; raise design.max_period to allow it")
        return None
    return M


def _evaluation(data: dict, pl: _Plant, N_d: int | None, M: int | None,
                problems: Problems) -> Evaluation:
    """``evaluation``: a preset name, or E1 (p x 2 N_d, on [x; e]) and optionally E2."""
    ev = data.get("evaluation", "state")
    if isinstance(ev, str) or not isinstance(ev, dict):
        preset = choice(ev, EVALUATION_PRESETS, "evaluation", problems)
        return Evaluation(preset) if preset is not None else Evaluation("state")
    unknown_keys(ev, EVAL_KEYS, "evaluation", problems)
    if "E1" not in ev:
        problems.add("evaluation.E1", "missing (p x 2*N_d, acting on [x; e])")
        return Evaluation("state")
    m2 = pl.B2.shape[1] if pl.B2 is not None else None
    q2 = pl.D.shape[1] if pl.D is not None else None
    cols = 2 * N_d if N_d is not None else None
    E1 = eval_matrix(ev["E1"], "evaluation.E1", cols, M, problems)
    ncols2 = m2 + q2 if m2 is not None and q2 is not None else None
    E2 = None
    if "E2" in ev:
        E2 = eval_matrix(ev["E2"], "evaluation.E2", ncols2, M, problems)
        if E1 is not None and E2 is not None and E1.shape[-2] != E2.shape[-2]:
            problems.add("evaluation.E2", f"{E1.shape[-2]} rows expected (rows of "
                                          f"evaluation.E1), got {E2.shape[-2]}")
    if E1 is not None and ("E2" not in ev or E2 is not None):
        return Evaluation(None, readonly(E1), None if E2 is None else readonly(E2))
    return Evaluation("state")


def _simulation(data: dict, n: int | None, N_d: int | None,
                problems: Problems) -> SimulationOptions:
    """``simulation``: the options of ``mrdesign simulate`` (defaults where absent)."""
    s = _block(data, "simulation", problems)
    if s is None:
        return SimulationOptions()
    unknown_keys(s, SIM_KEYS, "simulation", problems)
    kw = {key: option(s[key], f"simulation.{key}", o, problems)
          for key, o in SIMULATION_OPTIONS.items() if key in s and o.kind != "vector"}
    if "x0" in s:
        kw["x0"] = vector(s["x0"], n, "simulation.x0", problems) if n is not None else None
    if "xhat0" in s:
        lengths = tuple(sorted({n, N_d})) if n is not None and N_d is not None else None
        kw["xhat0"] = (vector(s["xhat0"], lengths, "simulation.xhat0", problems)
                       if lengths else None)
    if all(v is not None for v in kw.values()):
        return SimulationOptions(**kw)
    return SimulationOptions()


def _expect(data: dict, problems: Problems) -> dict[str, Any]:
    """``expect``: what ``--check`` and ``mrdesign batch`` require of the result."""
    e = _block(data, "expect", problems)
    expect: dict[str, Any] = {}
    if e is None:
        return expect
    unknown_keys(e, EXPECT_KEYS, "expect", problems)
    for key, o in EXPECT_OPTIONS.items():
        if key in e:
            val = option(e[key], f"expect.{key}", o, problems)
            if val is not None:
                expect[key] = val
    return expect
