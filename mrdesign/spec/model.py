"""The spec's data model: the frozen :class:`Spec` and its option tables (each field with its
type, default and a one-line description, which the loader, the JSON Schema and the template
all read)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mrdesign.spec.schedule import Channel, schedule_period

INPUT_MODELS = ("zero", "hold")
DOMAINS = ("discrete", "continuous")
PLANT_MATRICES = ("A", "B", "B2", "C", "D")
EVALUATION_PRESETS = ("state", "output")
FORMULATIONS = ("periodic", "cyclic")
DEFAULT_CYCLIC_LIMIT = 120
SOLVERS = ("CLARABEL", "SCS")
DEFAULT_MAX_PERIOD = 1000
#: largest state, input or output dimension accepted; refused before any array is built
MAX_DIMENSION = 500
#: longest channel period or pattern accepted (refused before any pattern is built)
MAX_CHANNEL_PERIOD = 1_000_000
#: largest spec text accepted, refused before it is parsed (a 500-state plant with full A, B2
#: and E1 written to 10 digits is about 10 MB)
MAX_SPEC_BYTES = 16 * 2**20


def default_states(n: int) -> tuple[str, ...]:
    """The state names of a spec without ``plant.states``: x1 .. xn."""
    return tuple(f"x{i + 1}" for i in range(n))



@dataclass(frozen=True)
class DesignOptions:
    """The ``design`` block: how Algorithm 1 is run."""

    iterations: int | str = 60      # or "auto"
    rtol: float = 0.0
    starts: int = 1
    formulation: str = "periodic"
    solver: str = "CLARABEL"
    fast: bool = True
    max_period: int = DEFAULT_MAX_PERIOD
    max_rho: float | None = None    # a bound on ρ(Φ) of the closed loop (every model's)
    cyclic_limit: int = DEFAULT_CYCLIC_LIMIT


@dataclass(frozen=True)
class SimulationOptions:
    """The ``simulation`` block; defaults are the paper's run (docs/method.md §11)."""

    steps: int = 600
    noise_off_after: int = 500
    x0: tuple[float, ...] | None = None
    xhat0: tuple[float, ...] | None = None
    process_noise_std: float = 0.1
    measurement_noise_std: float = 0.05
    seed: int = 0
    substeps: int = 10


@dataclass(frozen=True)
class Evaluation:
    """The evaluated signal z: a preset name, or user matrices.

    ``E1``/``E2`` are None for presets; for user matrices each is either one matrix (constant) or
    an (M, p, ·) stack (M-periodic); ``E2`` None means zero.
    """

    preset: str | None
    E1: np.ndarray | None = None
    E2: np.ndarray | None = None


@dataclass(frozen=True)
class Model:
    """One member of a family of plants (``models:``): its discrete-time matrices, the same
    shapes as the spec's plant, and for ``domain: continuous`` the continuous (A, B, B2)."""

    name: str
    A: np.ndarray
    B: np.ndarray
    B2: np.ndarray
    C: np.ndarray
    D: np.ndarray
    continuous: tuple | None = None


#: the name of the spec's own plant among its models
NOMINAL = "nominal"


@dataclass(frozen=True)
class Spec:
    """A validated spec. Arrays are read-only."""

    name: str
    A: np.ndarray
    B: np.ndarray
    B2: np.ndarray
    C: np.ndarray
    D: np.ndarray
    sensors: tuple[Channel, ...]
    actuators: tuple[Channel, ...]
    input_model: str
    evaluation: Evaluation
    design: DesignOptions
    simulation: SimulationOptions
    expect: dict[str, Any] = field(default_factory=dict)
    source_text: str = ""
    path: str | None = None
    #: seconds per step (the base period of the schedule), or None: time in steps only
    sample_time: float | None = None
    #: the plant as given: ``discrete``, or ``continuous`` (A, B, B2 above are then its
    #: zero-order-hold discretisation at sample_time)
    domain: str = "discrete"
    #: the continuous-time (A, B, B2) as given, for ``domain: continuous``; else None
    continuous: tuple | None = None
    #: the state names (``plant.states``; default x1 .. xn) and their units ("" for none)
    states: tuple[str, ...] = ()
    state_units: tuple[str, ...] = ()
    #: the other members of the family (``models:``); the plant itself is :data:`NOMINAL`
    models: tuple[Model, ...] = ()
    #: the candidates of a rate study (``rates:``, :mod:`mrdesign.spec.rates`), or None
    rates: Any = None

    @property
    def model_names(self) -> list[str]:
        """The family's names, the nominal plant first; one name for a single plant."""
        return [NOMINAL] + [m.name for m in self.models]

    def model(self, name: str) -> "Spec":
        """The spec of one member of the family: its matrices, everything else shared, no
        other models (:data:`NOMINAL` is the plant itself)."""
        import dataclasses

        if name == NOMINAL:
            return dataclasses.replace(self, models=())
        for m in self.models:
            if m.name == name:
                return dataclasses.replace(self, A=m.A, B=m.B, B2=m.B2, C=m.C, D=m.D,
                                           continuous=m.continuous, models=())
        raise KeyError(name)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def q(self) -> int:
        return self.C.shape[0]

    @property
    def M(self) -> int:
        return schedule_period(self.sensors + self.actuators)

    @property
    def N_d(self) -> int:
        return self.n + (self.m if self.input_model == "hold" else 0)

    @property
    def state_labels(self) -> list[str]:
        """Each state's name with its unit, ``angle [rad]``, for figures and tables."""
        names = self.states or default_states(self.n)
        units = self.state_units or ("",) * self.n
        return [f"{s} [{u}]" if u else s for s, u in zip(names, units)]

    @property
    def design_states(self) -> list[str]:
        """The names of the design plant's N_d states (the held inputs after the plant's)."""
        held = [f"{c.name}_held" for c in self.actuators] if self.input_model == "hold" else []
        return list(self.states or default_states(self.n)) + held

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.source_text.encode("utf-8")).hexdigest()


#: the spec's blocks and fields, with what they mean: the loader's key checks and the JSON
#: Schema (mrdesign.schema) are both made from these tables
#: a fraction such as 1/300 (a sample time given as the inverse of a rate); the loader and the
#: JSON Schema read it from here
FRACTION_PATTERN = r"^\s*([0-9]+(?:\.[0-9]*)?)\s*/\s*([0-9]+(?:\.[0-9]*)?)\s*$"

TOP_FIELDS = {
    "name": "Name of the design (default: the file name without .yaml).",
    "sample_time": "Seconds per step, the base period of the schedule (optional; needed by "
                   "plant.domain: continuous and by channels given in period_s or rate_hz): "
                   "a number (1e-2 and 0.01 alike) or a fraction such as 1/300.",
    "plant": "The plant x(k+1) = A x + B u + B2 dv, y = C x + D dw.",
    "sensors": "One entry per row of C, in order: when each output is read.",
    "actuators": "One entry per column of B, in order: when each input is updated.",
    "input_model": "What an actuator does between updates: zero (input 0) or hold "
                   "(keeps its last value, as a DAC does). Default: hold for a plant with "
                   "domain: continuous, zero (the paper's) for a discrete one.",
    "evaluation": "The evaluated signal z: state (z = x), output (z = y), or matrices E1, E2.",
    "design": "How Algorithm 1 is run.",
    "simulation": "The step-by-step simulation of mrdesign simulate.",
    "expect": "Expectations checked by synth --check and by batch.",
    "models": "Other members of a family of plants, designed for with one controller: a "
              "list of {name, A, B, B2, C, D} (missing matrices are the plant's; the plant "
              "is the model named nominal). γ is then the worst over the models.",
    "rates": "Candidate sampling rates for mrdesign rates (ignored by synth): sensors and "
             "actuators {channel: [rates in Hz, or periods in steps without sample_time]}, "
             "offsets (given or best), cost {channel: per sample}.",
}
PLANT_FIELDS = {
    "domain": "discrete (default: A, B, B2 per step) or continuous (dx/dt = A x + B u + B2 dv, "
              "discretised by zero-order hold at sample_time).",
    "A": "n x n state matrix.",
    "B": "n x m input matrix.",
    "B2": "n x m2 process-noise input matrix (default: B).",
    "C": "q x n output matrix.",
    "D": "q x q2 measurement-noise matrix (default: the q x q identity).",
    "states": "The state names, one per row of A: a name, or {name, unit} (default x1 .. xn, "
              "no units); used in figures, result JSON and exports.",
}
CHANNEL_FIELDS = {
    "name": "Channel name (default y1, y2, ... for sensors, u1, u2, ... for actuators).",
    "period": "Active at k with (k - offset) mod period = 0.",
    "offset": "First active step, in [0, period) (default 0).",
    "offset_s": "The offset in seconds (instead of offset): a whole number of sample_time steps, "
                "in [0, the period).",
    "pattern": "Explicit 0/1 activity over the channel's own period (instead of period).",
    "period_s": "The period in seconds (instead of period): a whole number of sample_time steps.",
    "rate_hz": "The rate in Hz (instead of period): 1/rate_hz a whole number of sample_time "
               "steps.",
}
EVALUATION_FIELDS = {
    "E1": "p x 2N_d matrix acting on [x; e], or a list of M such matrices (one per k).",
    "E2": "p x (m2 + q2) matrix acting on [dv; dw], or M of them (default: zero).",
}


@dataclass(frozen=True)
class Option:
    """One scalar option of the design, simulation or expect block: how the loader checks it
    and how the JSON Schema describes it (one source for both)."""

    kind: str                       # integer | number | choice | boolean | vector
    description: str
    minimum: float | None = None    # inclusive bounds
    maximum: float | None = None
    exclusive_minimum: float | None = None
    exclusive_maximum: float | None = None
    choices: tuple[str, ...] = ()
    case_insensitive: bool = False
    auto: bool = False              # the word "auto" is accepted too


DESIGN_OPTIONS = {
    "iterations": Option("integer", "Iterations of Algorithm 1 (i_max), or auto: until γ "
                         "falls by less than a relative 1e-5 over 10 iterations, or is within "
                         "1e-4 of the optimality bound γ* computed beside the design (at most "
                         "500; Settings.auto_*).", minimum=0, maximum=100_000, auto=True),
    "rtol": Option("number", "Stop early when γ decreases by less than this fraction in one "
                   "iteration (0: run all iterations).", minimum=0, exclusive_maximum=1),
    "starts": Option("integer", "Starts of Algorithm 1 from different initial gains, run in "
                     "parallel; the best verified design is kept (1: the paper's Algorithm 1 "
                     "alone; `mrdesign new` writes 2). The starts after the first stop when "
                     "γ falls by less than 1e-4 over 10 iterations (Settings.starts.start_rtol).",
                     minimum=1, maximum=64),
    "formulation": Option("choice", "periodic (M small LMIs) or cyclic (the paper's dense "
                          "cyclic LMI; small problems only).", choices=FORMULATIONS),
    "solver": Option("choice", "SDP solver.", choices=SOLVERS, case_insensitive=True),
    "fast": Option("boolean", "With solver CLARABEL: Problem 1's blocks by mrdesign's "
                   "structured barrier method (Clarabel when it fails) and the analysis LMI "
                   "without its implied P_k > 0 cones; false: Clarabel on the full LMIs, step "
                   "for step the reference formulation."),
    "max_period": Option("integer", "Largest schedule period M accepted.", minimum=1),
    "max_rho": Option("number", "A decay-rate requirement r: the closed loop's spectral "
                      "radius over one period ρ(Φ) below r (for a family, every model's), "
                      "kept by every step of Algorithm 1 beside the γ it minimises (default: "
                      "none).", exclusive_minimum=0, maximum=1),
    "cyclic_limit": Option("integer", "Largest 2·N_d·M accepted with formulation: cyclic.",
                           minimum=1),
}
SIMULATION_OPTIONS = {
    "steps": Option("integer", "Steps simulated.", minimum=1, maximum=10_000_000),
    "noise_off_after": Option("integer", "Noise is switched off from this step on.",
                              minimum=0),
    "x0": Option("vector", "Initial plant state (n entries; default zero)."),
    "xhat0": Option("vector", "Initial observer state (n or N_d entries; default zero)."),
    "process_noise_std": Option("number", "Standard deviation of dv.", minimum=0),
    "measurement_noise_std": Option("number", "Standard deviation of dw.", minimum=0),
    "seed": Option("integer", "Seed of the noise generator.", minimum=0),
    "substeps": Option("integer", "For a continuous plant, points per base step at which "
                       "the plant is also evaluated between the samples (1: the samples "
                       "only).", minimum=1, maximum=1000),
}
EXPECT_OPTIONS = {
    "gamma_max": Option("number", "The certified γ must not exceed this.",
                        exclusive_minimum=0),
    "gap_max": Option("number", "γ/γ* (the optimality gap) must not exceed this.",
                      exclusive_minimum=0),
    "stable": Option("boolean", "The closed loop must be stable (true) or not (false)."),
    "lifted_rtol": Option("number", "Largest relative difference between the certified γ and "
                          "the lifted H∞ norm.", exclusive_minimum=0),
    "iterations_max": Option("integer", "Algorithm 1 must not run more iterations than this.",
                             minimum=0),
}

TOP_KEYS = tuple(TOP_FIELDS)
PLANT_KEYS = tuple(PLANT_FIELDS)
CHANNEL_KEYS = tuple(CHANNEL_FIELDS)
DESIGN_KEYS = tuple(DESIGN_OPTIONS)
SIM_KEYS = tuple(SIMULATION_OPTIONS)
EXPECT_KEYS = tuple(EXPECT_OPTIONS)
EVAL_KEYS = tuple(EVALUATION_FIELDS)
