# yaml-language-server: $schema=../schema/spec.schema.json
# A longer period: sensors every 3rd and 4th step, actuators every 5th and every step
# (M = lcm(3, 4, 5, 1) = 60). Algorithm 1 stops early once γ improves by less than 1e-4.
name: m60
plant:
  A:  [[0.92, 0.1, 0.2], [-0.15, 1.1, -0.25], [-0.1, 0.3, 0.95]]
  B:  [[1, -2], [-1, 1.5], [2, 0.5]]
  B2: [[1, -2], [-1, 1.5], [2, 0.5]]
  C:  [[1, 0.5, 0.2], [-0.3, 1, 1]]
  D:  [[1, 0], [0, 1]]
sensors:
  - {name: y1, period: 3, offset: 1}
  - {name: y2, period: 4}
actuators:
  - {name: u1, period: 5, offset: 2}
  - {name: u2, period: 1}
input_model: zero
evaluation: state
design:
  iterations: 60
  rtol: 1.0e-4
expect:
  gamma_max: 27.8
  gap_max: 1.01
  stable: true
  iterations_max: 60
