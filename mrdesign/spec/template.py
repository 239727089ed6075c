"""`mrdesign new`: a commented template spec that validates and designs as written.

The plant is a placeholder with one unstable mode (A[0][0] = 1.05 on a stable chain; with a
sample time, the continuous-time A[0][0] = 0.5 on a chain of -1), dense B and C (so every
schedule below can stabilise and observe it); sensors cycle through the periods 1, 2, 4 and
actuators through 1, 3, so M <= 12 whatever the dimensions. With a sample time the channels are
given in seconds and hertz and the actuators hold their value (a DAC).
"""

from __future__ import annotations


from mrdesign.errors import SpecError

#: largest dimensions `new` writes (a template, not a model; edit the file for more)
MAX_TEMPLATE_DIMENSION = 50

_SENSOR_PERIODS = (1, 2, 4)
_ACTUATOR_PERIODS = (1, 3)


def _row(values) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def _matrix(rows, indent: str) -> str:
    return "[" + (",\n" + indent + " ").join(_row(r) for r in rows) + "]"


def template_text(n: int = 3, m: int = 2, q: int = 2, name: str = "my-plant",
                  sample_time: float | None = None) -> str:
    """The template spec for n states, m inputs and q outputs; with ``sample_time`` (seconds
    per step) a continuous-time plant with its channels in hertz and seconds."""
    for what, v in (("states", n), ("inputs", m), ("outputs", q)):
        if not 1 <= v <= MAX_TEMPLATE_DIMENSION:
            raise SpecError([f"--{what}: expected an integer in [1, {MAX_TEMPLATE_DIMENSION}], "
                             f"got {v}"])
    if sample_time is not None and not sample_time > 0:
        raise SpecError([f"--sample-time: expected seconds per step > 0, got {sample_time:g}"])
    h = sample_time
    if h is None:
        A = [[(1.05 if i == j == 0 else 0.95) if i == j else (0.1 if j == i + 1 else 0.0)
              for j in range(n)] for i in range(n)]
    else:
        A = [[(0.5 if i == j == 0 else -1.0) if i == j else (1.0 if j == i + 1 else 0.0)
              for j in range(n)] for i in range(n)]
    B = [[1.0 if i % m == j else 0.2 for j in range(m)] for i in range(n)]
    C = [[1.0 if j % q == i else 0.2 for j in range(n)] for i in range(q)]
    ind = " " * 5
    sensors = "\n".join(
        f"  - {{name: y{i + 1}, {_when(_SENSOR_PERIODS[i % 3], h, 'rate_hz')}}}"
        + (f"   # {_SENSOR_NOTE[h is None]}" if i == 0 else "") for i in range(q))
    actuators = "\n".join(
        f"  - {{name: u{j + 1}, {_when(_ACTUATOR_PERIODS[j % 2], h, 'period_s')}}}"
        + (f"   # {_ACTUATOR_NOTE[h is None]}" if j == 0 else "")
        for j in range(m))
    return _TEXT.format(n=n, m=m, q=q, name=name, A=_matrix(A, ind), B=_matrix(B, ind),
                        C=_matrix(C, ind), sensors=sensors, actuators=actuators,
                        time=_TIME[h is None].format(h=h), input_model=_INPUT[h is None],
                        model=_MODEL[h is None],
                        domain="" if h is None else "\n  domain: continuous")


def _when(period: int, h: float | None, unit: str) -> str:
    """A channel's period in steps, or (with a sample time h) its rate in Hz or period in s."""
    if h is None:
        return f"period: {period}"
    if unit == "rate_hz":
        return f"rate_hz: {1.0 / (period * h):.12g}"
    return f"period_s: {period * h:.12g}"


_SENSOR_NOTE = {True: "read when (k - offset) mod period == 0",
                False: "or period_s: seconds, or period: steps (offset_s, offset: the phase)"}
_ACTUATOR_NOTE = {True: "or pattern: [1, 0, 0] (0/1 over its own period)",
                  False: "or rate_hz; a whole number of steps of sample_time"}
_TIME = {True: "",
         False: "\n# Seconds per step: the schedule's base period (every channel's period is a whole "
                "number of steps).\nsample_time: {h:.12g}\n"}
_MODEL = {True: "# x(k+1) = A x(k) + B u(k) + B2 dv(k),   y(k) = C x(k) + D dw(k)",
          False: "# dx/dt = A x + B u + B2 dv,   y = C x + D dw: discretised by zero-order hold at "
                 "sample_time"}
_INPUT = {True: "# zero: an input is 0 between updates; hold: it keeps its last value (zero-order "
                "hold).\ninput_model: zero",
          False: "# hold: an input keeps its last value between updates, as a DAC does (the default "
                 "for a\n# continuous plant); zero: it is 0 between updates.\ninput_model: hold"}

_TEXT = """# An mrdesign spec, written by `mrdesign new` for n = {n} states, m = {m} inputs, q = {q} outputs.
# Replace the placeholder plant and schedule with yours, then:
#     mrdesign synth {name}.yaml          (design; writes {name}.npz and {name}.json)
# Editor validation: `mrdesign schema --out spec.schema.json`, then make the first line
#     # yaml-language-server: $schema=spec.schema.json
name: {name}
{time}
{model}
plant:{domain}
  A: {A}
  B: {B}
  C: {C}
  # B2: process-noise input, n x m2 (default: B)
  # D:  measurement-noise input, q x q2 (default: the q x q identity)
  # states: [{{name: angle, unit: rad}}, rate, ...]   # one per row of A (default x1 .. xn)

# One entry per row of C, in order: when each output is sampled. A channel has a period
# (and an optional offset in [0, period)) or an explicit pattern. The schedule repeats with
# M = lcm of all periods.
sensors:
{sensors}

# One entry per column of B, in order: when each input is updated.
actuators:
{actuators}

{input_model}

# The signal whose l2 gain from the noise is minimised: state (z = x), output (z = y), or
# {{E1: p x 2N_d matrix on [x; e], E2: p x (m2 + q2) matrix on [dv; dw]}}.
evaluation: state

design:
  iterations: auto      # Algorithm 1 until γ stops falling (at most 500), or a number
  starts: 2             # starts from other initial gains, in parallel; the best is kept
  # solver: CLARABEL    # or SCS

simulation:             # used by `mrdesign simulate`
  steps: 200
  seed: 0

# Checked by `mrdesign synth --check` and by `mrdesign batch`; uncomment what you need.
expect:
  stable: true
  # gamma_max: 100      # the certified γ must not exceed this
  # gap_max: 1.01       # γ / γ* (distance from the best achievable) must not exceed this
"""
