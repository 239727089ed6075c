# a typo and an impossible period
plant: {A: [[1.05]], B: [[1]], C: [[1]]}
sensors: [{name: y, period: 0}]
actuators: [{name: u, period: 1}]
desing: {iterations: 2}
