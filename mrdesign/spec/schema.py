"""The JSON Schema of the spec, generated from the tables the loader uses (mrdesign.spec).

`mrdesign schema` prints it; `schema/spec.schema.json` is the committed copy that editors
(the YAML language server) validate against, kept equal to this output by a test. The schema
checks structure, types, choices and ranges; what it cannot express (matrix shapes that must
agree with each other, a channel count equal to the rows of C, the schedule period limit,
detectability) is checked by the loader, which stays the authority.
"""

from __future__ import annotations

import dataclasses
import json

from mrdesign.spec import model as S

def _number() -> dict:
    return {"type": "number"}


def _matrix(description: str) -> dict:
    row = {"type": "array", "items": _number(), "minItems": 1, "maxItems": S.MAX_DIMENSION}
    return {"description": description,
            "anyOf": [_number(), {"type": "array", "items": row, "minItems": 1,
                                  "maxItems": S.MAX_DIMENSION}]}


def _option(o: S.Option, default) -> dict:
    out: dict = {"description": o.description}
    if o.kind == "integer":
        out["type"] = "integer"
    elif o.kind == "number":
        out["type"] = "number"
    elif o.kind == "boolean":
        out["type"] = "boolean"
    elif o.kind == "vector":
        out.update(type="array", items=_number(), minItems=1, maxItems=S.MAX_DIMENSION)
    elif o.kind == "choice":
        choices = list(o.choices)
        if o.case_insensitive:
            choices += [c.lower() for c in o.choices if c.lower() not in choices]
        out["enum"] = choices
    for key, name in (("minimum", "minimum"), ("maximum", "maximum"),
                      ("exclusive_minimum", "exclusiveMinimum"),
                      ("exclusive_maximum", "exclusiveMaximum")):
        value = getattr(o, key)
        if value is not None:
            out[name] = value
    if o.auto:
        out = {"description": out.pop("description"),
               "anyOf": [out, {"const": "auto"}]}
    if default is not None:
        out["default"] = default
    return out


def _block(options: dict[str, S.Option], defaults_from, description: str) -> dict:
    defaults = ({f.name: f.default for f in dataclasses.fields(defaults_from)}
                if defaults_from is not None else {})
    return {"description": description, "type": ["object", "null"],
            "additionalProperties": False,
            "properties": {k: _option(o, defaults.get(k)) for k, o in options.items()}}


def _channel() -> dict:
    f = S.CHANNEL_FIELDS
    name = {"type": "string", "minLength": 1, "description": f["name"]}
    periodic = {"type": "object", "additionalProperties": False, "required": ["period"],
                "properties": {
                    "name": name,
                    "period": {"type": "integer", "minimum": 1,
                               "maximum": S.MAX_CHANNEL_PERIOD, "description": f["period"]},
                    "offset": {"type": "integer", "minimum": 0, "default": 0,
                               "description": f["offset"]},
                    "offset_s": {"type": "number", "minimum": 0,
                                 "description": f["offset_s"]}}}
    patterned = {"type": "object", "additionalProperties": False, "required": ["pattern"],
                 "properties": {
                     "name": name,
                     "pattern": {"type": "array", "items": {"enum": [0, 1]}, "minItems": 1,
                                 "maxItems": S.MAX_CHANNEL_PERIOD, "contains": {"const": 1},
                                 "description": f["pattern"]}}}
    timed = [{"type": "object", "additionalProperties": False, "required": [key],
              "properties": {"name": name,
                             key: {"type": "number", "exclusiveMinimum": 0,
                                   "description": f[key]},
                             "offset": periodic["properties"]["offset"],
                             "offset_s": periodic["properties"]["offset_s"]}}
             for key in ("period_s", "rate_hz")]
    return {"oneOf": [periodic, patterned, *timed]}


def _evaluation() -> dict:
    f = S.EVALUATION_FIELDS

    def stack(desc):
        m = _matrix(desc)
        return {"description": desc, "anyOf": m["anyOf"] + [
            {"type": "array", "items": _matrix(desc), "minItems": 1}]}

    return {"description": S.TOP_FIELDS["evaluation"], "default": "state",
            "anyOf": [{"enum": list(S.EVALUATION_PRESETS)},
                      {"type": "object", "additionalProperties": False, "required": ["E1"],
                       "properties": {k: stack(v) for k, v in f.items()}}]}


def spec_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a spec file."""
    t = S.TOP_FIELDS
    channels = {"type": "array", "items": {"$ref": "#/$defs/channel"}, "minItems": 1}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "mrdesign spec",
        "description": "A multi-rate observer-based controller design problem "
                       "(mrdesign synth SPEC). Generated by `mrdesign schema`.",
        "type": "object",
        "additionalProperties": False,
        "required": ["plant", "sensors", "actuators"],
        "$defs": {"channel": _channel()},
        "properties": {
            "name": {"type": "string", "minLength": 1, "description": t["name"]},
            "sample_time": {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                                      {"type": "string", "pattern": S.FRACTION_PATTERN}],
                            "description": t["sample_time"]},
            "plant": {"description": t["plant"], "type": "object",
                      "additionalProperties": False, "required": ["A", "B", "C"],
                      "properties": {
                          "domain": {"enum": list(S.DOMAINS), "default": "discrete",
                                     "description": S.PLANT_FIELDS["domain"]},
                          **{k: _matrix(v) for k, v in S.PLANT_FIELDS.items()
                             if k in S.PLANT_MATRICES},
                          "states": _states()}},
            "sensors": {**channels, "description": t["sensors"]},
            "actuators": {**channels, "description": t["actuators"]},
            "input_model": {"enum": list(S.INPUT_MODELS),
                            "description": t["input_model"]},
            "evaluation": _evaluation(),
            "design": _block(S.DESIGN_OPTIONS, S.DesignOptions, t["design"]),
            "simulation": _block(S.SIMULATION_OPTIONS, S.SimulationOptions, t["simulation"]),
            "expect": _block(S.EXPECT_OPTIONS, None, t["expect"]),
            "models": _models(),
            "rates": _rates(),
        },
    }


def _rates() -> dict:
    from mrdesign.spec.rates import OFFSET_CHOICES

    lists = {"type": "object", "additionalProperties": {
        "type": "array", "minItems": 1, "items": {"type": "number", "exclusiveMinimum": 0}}}
    return {"type": "object", "additionalProperties": False, "description": S.TOP_FIELDS["rates"],
            "properties": {"sensors": lists, "actuators": lists,
                           "offsets": {"enum": list(OFFSET_CHOICES), "default": "given"},
                           "cost": {"type": "object", "additionalProperties": {
                               "type": "number", "minimum": 0}}}}


def _models() -> dict:
    matrices = {k: _matrix(v) for k, v in S.PLANT_FIELDS.items() if k in S.PLANT_MATRICES}
    name = {"type": "string", "minLength": 1, "pattern": r"\S", "not": {"const": S.NOMINAL}}
    return {"type": "array", "minItems": 1, "description": S.TOP_FIELDS["models"],
            "items": {"type": "object", "additionalProperties": False, "required": ["name"],
                      "properties": {"name": name, **matrices}}}


def _states() -> dict:
    name = {"type": "string", "minLength": 1, "pattern": r"\S"}
    return {"type": "array", "description": S.PLANT_FIELDS["states"],
            "items": {"anyOf": [name, {"type": "object", "additionalProperties": False,
                                       "required": ["name"],
                                       "properties": {"name": name,
                                                      "unit": {"type": "string"}}}]}}


def schema_text() -> str:
    """The schema as the committed file holds it (sorted keys, 2-space indent, final newline)."""
    return json.dumps(spec_schema(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"
