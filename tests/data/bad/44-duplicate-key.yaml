# error: duplicate key 'A'
plant:
  A: [[1]]
  A: [[2]]
  B: 1
  C: 1
sensors: [{period: 1}]
actuators: [{period: 1}]
