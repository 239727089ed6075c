name: ac15
kind: aircraft
source: 'Supersonic transport at Mach 2.7; L. F. Miller, R. G. Cochran and J. W. Howze, Computation of
  optimal output feedback gains for linear multivariable systems, IEEE TAC 19, 257-258, 1974; via F. Leibfritz,
  COMPleib: COnstrained Matrix-optimization Problem library, Tech. Report, University of Trier, 2004,
  example AC15'
domain: continuous
sample_time: 0.2
plant:
  A:
  - [-0.037, 0.0123, 0.00055, -1.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [-6.37, 0.0, -0.23, 0.0618]
  - [1.25, 0.0, 0.016, -0.0457]
  B:
  - [0.00084, 0.000236]
  - [0.0, 0.0]
  - [0.08, 0.804]
  - [-0.0862, -0.0665]
  C:
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
