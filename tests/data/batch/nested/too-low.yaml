# the same design, with a gamma_max it cannot meet
plant: {A: [[1.05, 0.2], [0, 0.9]], B: [[0], [1]], C: [[1, 0]]}
sensors: [{name: y, period: 2}]
actuators: [{name: u, period: 1}]
design: {iterations: 2}
expect: {stable: true, gamma_max: 1.0}
