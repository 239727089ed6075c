# error: cannot be reached by any scheduled update
# error: valve (period 2, offset 0)
# The valve acts at even steps only, when its input reaches x1 alone; the unstable mode 1.21
# of the 2-periodic plant is out of its reach.
plant:
  A: [[0, 1.1], [1.1, 0]]
  B: [[1], [0]]
  C: [[1, 0]]
sensors: [{name: y, period: 1}]
actuators: [{name: valve, period: 2}]
