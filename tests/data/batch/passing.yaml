# a small unstable plant, one sensor every other step: designs in a second
plant: {A: [[1.05, 0.2], [0, 0.9]], B: [[0], [1]], C: [[1, 0]]}
sensors: [{name: y, period: 2}]
actuators: [{name: u, period: 1}]
design: {iterations: 2}
expect: {stable: true, gamma_max: 100}
