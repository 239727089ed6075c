# yaml-language-server: $schema=../schema/spec.schema.json
# The paper's example evaluated on the measured output: z = y = C_k x + D_k dw (docs/method.md §3).
# Same plant and schedule as paper.yaml; only the evaluation preset differs.
name: paper-output
plant:
  A:  [[0.92, 0.1, 0.2], [-0.15, 1.1, -0.25], [-0.1, 0.3, 0.95]]
  B:  [[1, -2], [-1, 1.5], [2, 0.5]]
  B2: [[1, -2], [-1, 1.5], [2, 0.5]]
  C:  [[1, 0.5, 0.2], [-0.3, 1, 1]]
  D:  [[1, 0], [0, 1]]
sensors:
  - {name: y1, period: 2, offset: 1}
  - {name: y2, period: 4, offset: 0}
actuators:
  - {name: u1, period: 2, offset: 0}
  - {name: u2, period: 3, offset: 0}
input_model: zero
evaluation: output
design:
  iterations: 60
  solver: CLARABEL
simulation:
  steps: 600
  noise_off_after: 500
  x0: [3, 3, 3]
  xhat0: [0, 0, 0]
  process_noise_std: 0.1
  measurement_noise_std: 0.05
  seed: 0
expect:
  gamma_max: 15.0
  stable: true
