name: rea1
kind: chemical reactor
source: 'Y. S. Hung and A. G. J. MacFarlane, Multivariable Feedback: A Quasi-Classical Approach, LNCIS
  40, Springer, 1982 (chemical reactor); via F. Leibfritz, COMPleib: COnstrained Matrix-optimization Problem
  library, Tech. Report, University of Trier, 2004, example REA1'
domain: continuous
sample_time: 0.02
plant:
  A:
  - [1.38, -0.2077, 6.715, -5.676]
  - [-0.5814, -4.29, 0.0, 0.675]
  - [1.067, 4.273, -6.654, 5.893]
  - [0.048, 4.273, 1.343, -2.104]
  B:
  - [0.0, 0.0]
  - [5.679, 0.0]
  - [1.136, -3.146]
  - [1.136, 0.0]
  C:
  - [1.0, 0.0, 1.0, -1.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, -1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
