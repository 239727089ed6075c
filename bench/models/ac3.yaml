name: ac3
kind: aircraft
source: 'L-1011 in cruise; C. Edwards and S. K. Spurgeon, On the development of discontinuous observers,
  Int. J. Control 59(5), 1211-1229, 1994; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization
  Problem library, Tech. Report, University of Trier, 2004, example AC3'
domain: continuous
sample_time: 0.2
plant:
  A:
  - [0.0, 0.0, 1.0, 0.0, 0.0]
  - [0.0, -0.154, -0.0042, 1.54, 0.0]
  - [0.0, 0.249, -1.0, -5.2, 0.0]
  - [0.0386, -0.996, -0.0003, -0.117, 0.0]
  - [0.0, 0.5, 0.0, 0.0, -0.5]
  B:
  - [0.0, 0.0]
  - [-0.744, -0.032]
  - [0.337, -1.12]
  - [0.02, 0.0]
  - [0.0, 0.0]
  C:
  - [0.0, 1.0, 0.0, 0.0, -1.0]
  - [0.0, 0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0, 0.0]
  - [1.0, 0.0, 0.0, 0.0, 0.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
- {name: y4, period: 3}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
