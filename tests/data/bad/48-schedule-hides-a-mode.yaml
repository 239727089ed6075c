# error: not seen by any scheduled sample
# error: cam (period 2, offset 0)
# The states swap every step and grow by 1.1; x2 only reaches x1 at odd steps, so a camera
# reading x1 at even steps never sees the unstable mode 1.21 of the 2-periodic plant.
plant:
  A: [[0, 1.1], [1.1, 0]]
  B: [[1], [0]]
  C: [[1, 0]]
sensors: [{name: cam, period: 2}]
actuators: [{name: u, period: 1}]
