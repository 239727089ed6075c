"""`mrdesign new`: a commented template spec that validates and designs as written.

The plant is a placeholder with one unstable mode (A[0][0] = 1.05 on a stable chain), dense
B and C (so every schedule below can stabilise and observe it); sensors cycle through the
periods 1, 2, 4 and actuators through 1, 3, so M <= 12 whatever the dimensions.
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


def template_text(n: int = 3, m: int = 2, q: int = 2, name: str = "my-plant") -> str:
    """The template spec for n states, m inputs and q outputs."""
    for what, v in (("states", n), ("inputs", m), ("outputs", q)):
        if not 1 <= v <= MAX_TEMPLATE_DIMENSION:
            raise SpecError([f"--{what}: expected an integer in [1, {MAX_TEMPLATE_DIMENSION}], "
                             f"got {v}"])
    A = [[(1.05 if i == j == 0 else 0.95) if i == j else (0.1 if j == i + 1 else 0.0)
          for j in range(n)] for i in range(n)]
    B = [[1.0 if i % m == j else 0.2 for j in range(m)] for i in range(n)]
    C = [[1.0 if j % q == i else 0.2 for j in range(n)] for i in range(q)]
    ind = " " * 5
    sensors = "\n".join(
        f"  - {{name: y{i + 1}, period: {_SENSOR_PERIODS[i % 3]}}}"
        + ("   # read when (k - offset) mod period == 0" if i == 0 else "") for i in range(q))
    actuators = "\n".join(
        f"  - {{name: u{j + 1}, period: {_ACTUATOR_PERIODS[j % 2]}}}"
        + ("   # or pattern: [1, 0, 0] (0/1 over its own period)" if j == 0 else "")
        for j in range(m))
    return f"""# An mrdesign spec, written by `mrdesign new` for n = {n} states, m = {m} inputs, q = {q} outputs.
# Replace the placeholder plant and schedule with yours, then:
#     mrdesign synth {name}.yaml          (design; writes {name}.npz and {name}.json)
# Editor validation: `mrdesign schema --out spec.schema.json`, then make the first line
#     # yaml-language-server: $schema=spec.schema.json
name: {name}

# x(k+1) = A x(k) + B u(k) + B2 dv(k),   y(k) = C x(k) + D dw(k)
plant:
  A: {_matrix(A, ind)}
  B: {_matrix(B, ind)}
  C: {_matrix(C, ind)}
  # B2: process-noise input, n x m2 (default: B)
  # D:  measurement-noise input, q x q2 (default: the q x q identity)

# One entry per row of C, in order: when each output is sampled. A channel has a period
# (and an optional offset in [0, period)) or an explicit pattern. The schedule repeats with
# M = lcm of all periods.
sensors:
{sensors}

# One entry per column of B, in order: when each input is updated.
actuators:
{actuators}

# zero: an input is 0 between updates; hold: it keeps its last value (zero-order hold).
input_model: zero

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
