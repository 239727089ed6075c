# yaml-language-server: $schema=../schema/spec.schema.json
# Lateral axis of an L-1011 aircraft as engineers have it: a continuous-time model, rates in Hz.
# States: sideslip, yaw rate, bank angle, roll rate; the rudder-aileron input. A. R. Galimidi
# and B. R. Barmish, IEEE TAC 31(5), 1986 (COMPleib AC17). The schedule's base period is
# 50 ms: the roll-rate gyro is read at 20 Hz, the bank angle at 10 Hz, the actuator updated
# at 10 Hz (M = 2 steps).
name: lateral
sample_time: 0.05                  # seconds per step
plant:
  domain: continuous               # dx/dt = A x + B u + B2 dv, discretised by zero-order hold
  A: [[-2.98, 0.93, 0, -0.034], [-0.99, -0.21, 0.035, -0.0011], [0, 0, 0, 1], [0.39, -5.555, 0, -1.89]]
  B: [[-0.032], [0], [0], [-1.6]]
  C: [[0, 0, 0, 1], [0, 0, 1, 0]]  # roll rate, bank angle
sensors:
  - {name: gyro, rate_hz: 20}
  - {name: bank, rate_hz: 10}
actuators:
  - {name: aileron, rate_hz: 10}
design:
  iterations: 60
  starts: 2                        # start 1 from the optimality bound's controller
expect:
  stable: true
  gap_max: 1.01
