name: dis4
kind: interconnected system
source: 'H. T. Toivonen and P. M. Makila, A descent Anderson-Moore algorithm for optimal decentralized
  control, Automatica 21(6), 743-744, 1985; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization
  Problem library, Tech. Report, University of Trier, 2004, example DIS4'
domain: continuous
sample_time: 0.1
plant:
  A:
  - [0.0, 1.0, 0.5, 1.0, 0.6, 0.0]
  - [-2.0, -3.0, 1.0, 0.0, 0.0, 1.0]
  - [0.0, 2.0, 0.5, 1.0, 1.0, 0.5]
  - [1.0, 3.0, 0.0, 0.5, 0.0, -0.5]
  - [0.0, 1.0, 1.0, 0.0, 1.0, 0.0]
  - [-3.0, -4.0, 0.0, 0.5, 0.5, 0.0]
  B:
  - [1.0, 0.0, 0.0, 0.0]
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 3.0, 0.0, 0.0]
  - [0.0, 0.0, 4.0, 0.0]
  - [0.0, 0.0, 0.0, 2.0]
  - [0.0, 0.0, 0.0, 3.0]
  C:
  - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
- {name: y4, period: 3}
- {name: y5, period: 6}
- {name: y6, period: 12}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
- {name: u3, period: 1}
- {name: u4, period: 4}
