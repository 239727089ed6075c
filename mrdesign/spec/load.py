"""YAML spec → validated, frozen :class:`Spec` (docs/spec.md).

Every problem is collected with its path (``plant.B``, ``sensors[1].offset``) and what was
expected, and all of them are raised together as one :class:`~mrdesign.errors.SpecError`
before any solver runs. YAML is read with a safe loader that also refuses duplicate keys.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mrdesign.errors import SpecError
from mrdesign.spec.model import (CHANNEL_KEYS, DESIGN_KEYS, DESIGN_OPTIONS, DesignOptions,
    EVALUATION_PRESETS, EVAL_KEYS, EXPECT_KEYS, EXPECT_OPTIONS, Evaluation, INPUT_MODELS,
    MAX_CHANNEL_PERIOD, MAX_DIMENSION, Option, PLANT_KEYS, SIMULATION_OPTIONS, SIM_KEYS,
    SimulationOptions, Spec, TOP_KEYS)
from mrdesign.spec.schedule import Channel, schedule_period

# --------------------------------------------------------------------------------------------
# YAML


class _SafeUniqueLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses duplicate mapping keys (a typo must not be silent)."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False):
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
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_SafeUniqueLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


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
    try:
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
    data = parse_yaml(text, path)
    return spec_from_dict(data, name=name, path=path, source_text=text)


# --------------------------------------------------------------------------------------------
# validation helpers


class _Problems(list):
    def add(self, path: str, msg: str) -> None:
        self.append(f"{path}: {msg}")


def _describe(value: Any) -> str:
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


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _finite_number(v: Any, path: str, problems: _Problems) -> float | None:
    if not _is_number(v):
        problems.add(path, f"expected a number, got {_describe(v)}")
        return None
    f = float(v)
    if not math.isfinite(f):
        problems.add(path, f"expected a finite number, got {f}")
        return None
    return f


def _int(v: Any, path: str, problems: _Problems, minimum: int | None = None,
         what: str = "an integer") -> int | None:
    ok = isinstance(v, numbers.Integral) and not isinstance(v, bool)
    if not ok and isinstance(v, float) and math.isfinite(v) and v.is_integer():
        ok, v = True, int(v)
    if not ok:
        problems.add(path, f"expected {what}, got {_describe(v)}")
        return None
    v = int(v)
    if minimum is not None and v < minimum:
        problems.add(path, f"expected {what}, got {v}")
        return None
    return v


def _unknown_keys(d: dict, allowed: tuple[str, ...], path: str, problems: _Problems) -> None:
    for key in d:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            problems.add(where, f"unknown key (allowed: {', '.join(allowed)})")


def _mapping(v: Any, path: str, problems: _Problems) -> dict | None:
    if not isinstance(v, dict):
        problems.add(path, f"expected a mapping, got {_describe(v)}")
        return None
    return v


def _shape_str(shape: tuple[int, ...]) -> str:
    return "x".join(str(s) for s in shape)


def _matrix(v: Any, path: str, problems: _Problems) -> np.ndarray | None:
    """A 2-D list of finite numbers (or a scalar for 1x1) → float array, else None."""
    if _is_number(v):
        f = _finite_number(v, path, problems)
        return None if f is None else np.array([[f]])
    if not isinstance(v, list) or not v:
        problems.add(path, f"expected a matrix (a list of rows), got {_describe(v)}")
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
            if _is_number(x) and math.isfinite(float(x)):
                out[i, j] = float(x)
                continue
            bad += 1
            if bad <= 3:
                kind = "finite number" if _is_number(x) else "number"
                problems.add(f"{path}[{i}][{j}]", f"expected a {kind}, got {_describe(x)}")
    if bad > 3:
        problems.add(path, f"{bad - 3} more entries are not finite numbers")
    return None if bad else out


def _vector(v: Any, length: int | tuple[int, ...], path: str,
            problems: _Problems) -> tuple[float, ...] | None:
    lengths = (length,) if isinstance(length, int) else length
    if _is_number(v) and 1 in lengths:
        f = _finite_number(v, path, problems)
        return None if f is None else (f,)
    if not isinstance(v, list):
        problems.add(path, f"expected a list of numbers, got {_describe(v)}")
        return None
    if len(v) not in lengths:
        exp = " or ".join(str(n) for n in lengths)
        problems.add(path, f"{exp} entries expected, got {len(v)}")
        return None
    vals = [_finite_number(x, f"{path}[{i}]", problems) for i, x in enumerate(v)]
    return None if any(x is None for x in vals) else tuple(vals)  # type: ignore[arg-type]


def _channels(v: Any, path: str, expected: int | None, what: str,
              problems: _Problems) -> tuple[Channel, ...] | None:
    if not isinstance(v, list) or not v:
        problems.add(path, f"expected a non-empty list of channels, got {_describe(v)}")
        return None
    if expected is not None and len(v) != expected:
        problems.add(path, f"{expected} entries expected ({what}), got {len(v)}")
    prefix = path[0]  # "s" -> y, "a" -> u
    default_stem = "y" if prefix == "s" else "u"
    out: list[Channel] = []
    names: dict[str, int] = {}
    for i, c in enumerate(v):
        cp = f"{path}[{i}]"
        if not isinstance(c, dict):
            problems.add(cp, "expected a mapping with period (and offset) or pattern, "
                             f"got {_describe(c)}")
            continue
        _unknown_keys(c, CHANNEL_KEYS, cp, problems)
        name = c.get("name", f"{default_stem}{i + 1}")
        if not isinstance(name, str) or not name.strip():
            problems.add(f"{cp}.name", f"expected a non-empty string, got {_describe(name)}")
            name = f"{default_stem}{i + 1}"
        elif name in names:
            problems.add(f"{cp}.name", f"duplicate channel name {name!r} "
                                       f"(also {path}[{names[name]}])")
        names.setdefault(name, i)
        has_period, has_pattern = "period" in c, "pattern" in c
        if has_period and has_pattern:
            problems.add(cp, "give either period (with offset) or pattern, not both")
            continue
        if not has_period and not has_pattern:
            problems.add(cp, "missing period (a positive integer) or pattern (a list of 0/1)")
            continue
        if has_pattern:
            if "offset" in c:
                problems.add(f"{cp}.offset", "offset goes with period, not with pattern "
                                             "(shift the pattern instead)")
            pat = c["pattern"]
            if not isinstance(pat, list) or not pat:
                problems.add(f"{cp}.pattern", f"expected a non-empty list of 0/1, got "
                                              f"{_describe(pat)}")
                continue
            if len(pat) > MAX_CHANNEL_PERIOD:
                problems.add(f"{cp}.pattern", f"too long: {len(pat)} entries, at most "
                                              f"{MAX_CHANNEL_PERIOD}")
                continue
            bits = []
            for j, b in enumerate(pat):
                if isinstance(b, bool) or b not in (0, 1):
                    problems.add(f"{cp}.pattern[{j}]", f"expected 0 or 1, got {_describe(b)}")
                    bits = None
                    break
                bits.append(int(b))
            if bits is None:
                continue
            if not any(bits):
                problems.add(f"{cp}.pattern", "never active: at least one entry must be 1")
                continue
            out.append(Channel(name=name, pattern=tuple(bits)))
            continue
        period = _int(c["period"], f"{cp}.period", problems, minimum=1,
                      what="a positive integer")
        if period is not None and period > MAX_CHANNEL_PERIOD:
            problems.add(f"{cp}.period", f"too large: {period:.3g}, at most "
                                         f"{MAX_CHANNEL_PERIOD}")
            continue
        offset = 0
        if "offset" in c:
            off = _int(c["offset"], f"{cp}.offset", problems, minimum=None, what="an integer")
            if off is None:
                continue
            if period is not None and not 0 <= off < period:
                problems.add(f"{cp}.offset", f"expected an integer in [0, {period}) "
                                             f"(the period), got {off}")
                continue
            offset = off
        if period is None:
            continue
        out.append(Channel.periodic(name=name, period=period, offset=offset))
    if len(out) != len(v):
        return None
    return tuple(out)


def _choice(v: Any, choices: tuple[str, ...], path: str, problems: _Problems) -> str | None:
    if not isinstance(v, str) or v not in choices:
        problems.add(path, f"expected one of {', '.join(choices)}, got {_describe(v)}")
        return None
    return v


def _integer_words(minimum) -> str:
    return {0: "a non-negative integer", 1: "a positive integer"}.get(minimum, "an integer")


def _number_words(o: Option) -> str:
    if o.minimum is not None and o.exclusive_maximum is not None:
        return f"a number in [{o.minimum:g}, {o.exclusive_maximum:g})"
    if o.exclusive_minimum == 0:
        return "a positive number"
    if o.minimum is not None:
        return f"a number >= {o.minimum:g}"
    return "a number"


def _option(v: Any, path: str, o: Option, problems: _Problems) -> Any:
    """The value of a scalar option checked against its :class:`Option`, or None."""
    if o.kind == "integer":
        val = _int(v, path, problems, o.minimum, _integer_words(o.minimum))
        if val is not None and o.maximum is not None and val > o.maximum:
            problems.add(path, f"at most {o.maximum}, got {val}")
            return None
        return val
    if o.kind == "number":
        val = _finite_number(v, path, problems)
        if val is None:
            return None
        if ((o.minimum is not None and val < o.minimum)
                or (o.exclusive_minimum is not None and val <= o.exclusive_minimum)
                or (o.maximum is not None and val > o.maximum)
                or (o.exclusive_maximum is not None and val >= o.exclusive_maximum)):
            problems.add(path, f"expected {_number_words(o)}, got {val}")
            return None
        return val
    if o.kind == "choice":
        return _choice(v.upper() if o.case_insensitive and isinstance(v, str) else v,
                       o.choices, path, problems)
    if o.kind == "boolean":
        if not isinstance(v, bool):
            problems.add(path, f"expected true or false, got {_describe(v)}")
            return None
        return v
    raise ValueError(f"not a scalar option kind: {o.kind}")


def _eval_matrix(v: Any, path: str, cols: int | None, M: int | None,
                 problems: _Problems) -> np.ndarray | None:
    """A constant matrix, or a list of M matrices (an M-periodic one)."""
    periodic = isinstance(v, list) and v and all(isinstance(r, list) for r in v) and \
        all(isinstance(x, list) for r in v for x in r)
    if not periodic:
        mat = _matrix(v, path, problems)
        if mat is not None and cols is not None and mat.shape[1] != cols:
            problems.add(path, f"{cols} columns expected, got {_shape_str(mat.shape)}")
            return None
        return mat
    if M is not None and len(v) != M:
        problems.add(path, f"a list of M = {M} matrices expected (one per k), got {len(v)}")
        return None
    mats = [_matrix(x, f"{path}[{k}]", problems) for k, x in enumerate(v)]
    if any(x is None for x in mats):
        return None
    shapes = {x.shape for x in mats}  # type: ignore[union-attr]
    if len(shapes) != 1:
        problems.add(path, "the M matrices differ in shape: "
                           + ", ".join(sorted(_shape_str(s) for s in shapes)))
        return None
    stack = np.stack(mats)  # type: ignore[arg-type]
    if cols is not None and stack.shape[2] != cols:
        problems.add(path, f"{cols} columns expected, got {_shape_str(stack.shape[1:])}")
        return None
    return stack


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a


# --------------------------------------------------------------------------------------------
# the spec


def spec_from_dict(data: Any, name: str = "spec", path: str | None = None,
                   source_text: str = "") -> Spec:
    """Validate a parsed spec (the YAML as Python data) into a :class:`Spec`."""
    problems = _Problems()
    if not isinstance(data, dict):
        raise SpecError([f"(top level): expected a mapping with plant, sensors and actuators, "
                         f"got {_describe(data)}"], path)
    _unknown_keys(data, TOP_KEYS, "", problems)

    spec_name = data.get("name", name)
    if not isinstance(spec_name, str) or not spec_name.strip():
        problems.add("name", f"expected a non-empty string, got {_describe(spec_name)}")
        spec_name = name

    # plant -------------------------------------------------------------------------------
    mats: dict[str, np.ndarray | None] = dict.fromkeys(PLANT_KEYS)
    plant = data.get("plant")
    if plant is None:
        problems.add("plant", "missing (a mapping with A, B, C and optionally B2, D)")
    elif _mapping(plant, "plant", problems) is not None:
        _unknown_keys(plant, PLANT_KEYS, "plant", problems)
        for key in ("A", "B", "C"):
            if key not in plant:
                problems.add(f"plant.{key}", "missing")
        for key in PLANT_KEYS:
            if key in plant:
                mats[key] = _matrix(plant[key], f"plant.{key}", problems)
    A, B, C = mats["A"], mats["B"], mats["C"]
    n = m = q = None
    if A is not None:
        if A.shape[0] != A.shape[1]:
            problems.add("plant.A", f"square matrix expected, got {_shape_str(A.shape)}")
        else:
            n = A.shape[0]
    actuators_raw, sensors_raw = data.get("actuators"), data.get("sensors")
    if B is not None:
        m = B.shape[1]
        if n is not None and B.shape[0] != n:
            problems.add("plant.B", f"{n}x{m} expected (rows of A x inputs), got "
                                    f"{_shape_str(B.shape)}")
    if C is not None:
        q = C.shape[0]
        if n is not None and C.shape[1] != n:
            problems.add("plant.C", f"{q}x{n} expected (outputs x columns of A), got "
                                    f"{_shape_str(C.shape)}")
    B2 = mats["B2"]
    if plant is not None and isinstance(plant, dict) and "B2" not in plant and B is not None:
        B2 = B.copy()
    elif B2 is not None and n is not None and B2.shape[0] != n:
        problems.add("plant.B2", f"{n} rows expected (rows of A), got {_shape_str(B2.shape)}")
    D = mats["D"]
    if plant is not None and isinstance(plant, dict) and "D" not in plant and q is not None:
        D = np.eye(q)
    elif D is not None and q is not None and D.shape[0] != q:
        problems.add("plant.D", f"{q} rows expected (rows of C), got {_shape_str(D.shape)}")

    # channels ----------------------------------------------------------------------------
    sensors = actuators = None
    if sensors_raw is None:
        problems.add("sensors", "missing (one entry per row of plant.C)")
    else:
        sensors = _channels(sensors_raw, "sensors", q, "rows of plant.C", problems)
    if actuators_raw is None:
        problems.add("actuators", "missing (one entry per column of plant.B)")
    else:
        actuators = _channels(actuators_raw, "actuators", m, "columns of plant.B", problems)

    # design ------------------------------------------------------------------------------
    design = DesignOptions()
    d = data.get("design", {})
    if d is None:
        d = {}
    if _mapping(d, "design", problems) is not None:
        _unknown_keys(d, DESIGN_KEYS, "design", problems)
        kw: dict[str, Any] = {key: _option(d[key], f"design.{key}", o, problems)
                              for key, o in DESIGN_OPTIONS.items() if key in d}
        if all(v is not None for v in kw.values()):
            design = DesignOptions(**kw)

    # schedule period ---------------------------------------------------------------------
    M = None
    if sensors is not None and actuators is not None:
        M = schedule_period(sensors + actuators)
        if M > design.max_period:
            periods = ", ".join(f"{c.name}: {c.period}" for c in sensors + actuators)
            problems.add("sensors/actuators",
                         f"schedule period M = lcm({periods}) = {M} exceeds the limit "
                         f"{design.max_period}; raise design.max_period to allow it")
            M = None

    # input model, evaluation -------------------------------------------------------------
    input_model = data.get("input_model", "zero")
    input_model = _choice(input_model, INPUT_MODELS, "input_model", problems)
    N_d = None
    if n is not None and m is not None and input_model is not None:
        N_d = n + (m if input_model == "hold" else 0)
    if (design.formulation == "cyclic" and N_d is not None and M is not None
            and 2 * N_d * M > design.cyclic_limit):
        problems.add("design.formulation",
                     f"cyclic: the dense LMI has a P̃ of size 2·N_d·M = 2·{N_d}·{M} = "
                     f"{2 * N_d * M} > design.cyclic_limit = {design.cyclic_limit}; use "
                     f"formulation: periodic (same γ, M small LMIs) or raise the limit")
    m2 = B2.shape[1] if B2 is not None else None
    q2 = D.shape[1] if D is not None else None

    evaluation = Evaluation("state")
    ev = data.get("evaluation", "state")
    if isinstance(ev, str) or not isinstance(ev, dict):
        preset = _choice(ev, EVALUATION_PRESETS, "evaluation", problems)
        if preset is not None:
            evaluation = Evaluation(preset)
    else:
        _unknown_keys(ev, EVAL_KEYS, "evaluation", problems)
        if "E1" not in ev:
            problems.add("evaluation.E1", "missing (p x 2*N_d, acting on [x; e])")
        else:
            cols = 2 * N_d if N_d is not None else None
            E1 = _eval_matrix(ev["E1"], "evaluation.E1", cols, M, problems)
            ncols2 = m2 + q2 if m2 is not None and q2 is not None else None
            E2 = None
            if "E2" in ev:
                E2 = _eval_matrix(ev["E2"], "evaluation.E2", ncols2, M, problems)
                if E1 is not None and E2 is not None and E1.shape[-2] != E2.shape[-2]:
                    problems.add("evaluation.E2", f"{E1.shape[-2]} rows expected (rows of "
                                                  f"evaluation.E1), got {E2.shape[-2]}")
            if E1 is not None and ("E2" not in ev or E2 is not None):
                evaluation = Evaluation(None, _readonly(E1),
                                        None if E2 is None else _readonly(E2))

    # simulation --------------------------------------------------------------------------
    simulation = SimulationOptions()
    s = data.get("simulation", {})
    if s is None:
        s = {}
    if _mapping(s, "simulation", problems) is not None:
        _unknown_keys(s, SIM_KEYS, "simulation", problems)
        kw = {key: _option(s[key], f"simulation.{key}", o, problems)
              for key, o in SIMULATION_OPTIONS.items() if key in s and o.kind != "vector"}
        if "x0" in s:
            kw["x0"] = _vector(s["x0"], n, "simulation.x0", problems) if n is not None else None
        if "xhat0" in s:
            lengths = tuple(sorted({n, N_d})) if n is not None and N_d is not None else None
            kw["xhat0"] = (_vector(s["xhat0"], lengths, "simulation.xhat0", problems)
                           if lengths else None)
        if all(v is not None for v in kw.values()):
            simulation = SimulationOptions(**kw)

    # expect ------------------------------------------------------------------------------
    expect: dict[str, Any] = {}
    e = data.get("expect", {})
    if e is None:
        e = {}
    if _mapping(e, "expect", problems) is not None:
        _unknown_keys(e, EXPECT_KEYS, "expect", problems)
        for key, o in EXPECT_OPTIONS.items():
            if key in e:
                val = _option(e[key], f"expect.{key}", o, problems)
                if val is not None:
                    expect[key] = val

    if problems:
        raise SpecError(problems, path)
    return Spec(
        name=spec_name, A=_readonly(A), B=_readonly(B), B2=_readonly(B2), C=_readonly(C),
        D=_readonly(D), sensors=sensors, actuators=actuators, input_model=input_model,
        evaluation=evaluation, design=design, simulation=simulation, expect=expect,
        source_text=source_text, path=path)
