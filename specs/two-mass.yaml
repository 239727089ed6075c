# yaml-language-server: $schema=../schema/spec.schema.json
# One controller for a family of plants: two unit masses joined by a spring of stiffness k
# (the robust-control benchmark of Wie & Bernstein, J. Guidance, Control, and Dynamics 15(5),
# 1992), known only within a factor of two: k = 1 (nominal), 0.5 and 2. A force acts on
# mass 1 and is held between updates; both positions are read, at different rates; zero-order
# hold at 0.1 s. γ is the worst model's.
name: two-mass
sample_time: 0.1
plant:
  domain: continuous
  states: [{name: p1, unit: m}, {name: p2, unit: m}, {name: v1, unit: m/s}, {name: v2, unit: m/s}]
  A: [[0, 0, 1, 0], [0, 0, 0, 1], [-1, 1, 0, 0], [1, -1, 0, 0]]
  B: [[0], [0], [1], [0]]
  B2: [[0, 0], [0, 0], [1, 0], [0, 1]]     # a disturbing force on each mass
  C: [[1, 0, 0, 0], [0, 1, 0, 0]]
models:
  - {name: soft, A: [[0, 0, 1, 0], [0, 0, 0, 1], [-0.5, 0.5, 0, 0], [0.5, -0.5, 0, 0]]}
  - {name: stiff, A: [[0, 0, 1, 0], [0, 0, 0, 1], [-2, 2, 0, 0], [2, -2, 0, 0]]}
sensors:
  - {name: pos1, period: 2}
  - {name: pos2, period: 3}
actuators:
  - {name: force, period: 1}
input_model: hold
design:
  iterations: 60
expect:
  gamma_max: 6.5
  stable: true
