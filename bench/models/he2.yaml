name: he2
kind: helicopter
source: 'AH-64 helicopter at 130 knots; P. M. Fitzsimons, Reducing the computation required to solve a
  standard minimax problem, Automatica 31, 1885-1887, 1995; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization
  Problem library, Tech. Report, University of Trier, 2004, example HE2'
domain: continuous
sample_time: 0.1
plant:
  A:
  - [-0.0649, 0.0787, 0.1705, -0.5616]
  - [0.0386, -0.939, 4.2277, 0.0198]
  - [0.1121, -0.4254, -0.7968, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  B:
  - [-0.9454, 0.5313]
  - [-8.6476, -10.769]
  - [19.0824, -2.8959]
  - [0.0, 0.0]
  C:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
