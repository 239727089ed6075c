# yaml-language-server: $schema=../schema/spec.schema.json
# Irregular schedules given as explicit 0/1 patterns over each channel's own period: a camera
# that delivers two frames out of three, a sensor read once in four steps, actuators updated
# in bursts. M = lcm(3, 4, 2, 4) = 12.
name: patterns
plant:
  A:  [[0.92, 0.1, 0.2], [-0.15, 1.1, -0.25], [-0.1, 0.3, 0.95]]
  B:  [[1, -2], [-1, 1.5], [2, 0.5]]
  B2: [[1, -2], [-1, 1.5], [2, 0.5]]
  C:  [[1, 0.5, 0.2], [-0.3, 1, 1]]
  D:  [[1, 0], [0, 1]]
sensors:
  - {name: camera, pattern: [1, 1, 0]}
  - {name: slow, pattern: [0, 0, 1, 0]}
actuators:
  - {name: u1, pattern: [1, 0]}
  - {name: valve, pattern: [1, 1, 0, 0]}
input_model: hold
evaluation: state
design:
  iterations: 30
expect:
  gamma_max: 29.5
  gap_max: 1.05
  stable: true
