# yaml-language-server: $schema=../schema/spec.schema.json
# The paper's plant with every channel at every step (M = 1): an LTI design problem, the
# baseline that shows what the multi-rate schedule costs.
name: single-rate
plant:
  A:  [[0.92, 0.1, 0.2], [-0.15, 1.1, -0.25], [-0.1, 0.3, 0.95]]
  B:  [[1, -2], [-1, 1.5], [2, 0.5]]
  B2: [[1, -2], [-1, 1.5], [2, 0.5]]
  C:  [[1, 0.5, 0.2], [-0.3, 1, 1]]
  D:  [[1, 0], [0, 1]]
sensors:
  - {name: y1, period: 1}
  - {name: y2, period: 1}
actuators:
  - {name: u1, period: 1}
  - {name: u2, period: 1}
input_model: zero
evaluation: state
design:
  iterations: 60
expect:
  gamma_max: 13.0
  gap_max: 1.001
  stable: true
