"""The spec: YAML → validated, frozen :class:`Spec` (:mod:`.load`), its data model and option
tables (:mod:`.model`), the multi-rate schedule (:mod:`.schedule`), the JSON Schema
(:mod:`.schema`) and the starting template (:mod:`.template`)."""

from mrdesign.spec.load import load_spec, parse_yaml, spec_from_dict, spec_from_text
from mrdesign.spec.model import (DEFAULT_CYCLIC_LIMIT, DEFAULT_MAX_PERIOD, EVALUATION_PRESETS,
                                 FORMULATIONS, INPUT_MODELS, MAX_CHANNEL_PERIOD, MAX_DIMENSION,
                                 SOLVERS, DesignOptions, Evaluation, SimulationOptions, Spec)

__all__ = ["DEFAULT_CYCLIC_LIMIT", "DEFAULT_MAX_PERIOD", "EVALUATION_PRESETS", "FORMULATIONS",
           "INPUT_MODELS", "MAX_CHANNEL_PERIOD", "MAX_DIMENSION", "SOLVERS", "DesignOptions",
           "Evaluation", "SimulationOptions", "Spec", "load_spec", "parse_yaml", "spec_from_dict",
           "spec_from_text"]
