name: ac11
kind: aircraft
source: 'CCV-type aircraft; A. T. Alexandridis and P. N. Paraskevopoulos, A new approach to eigenstructure
  assignment by output feedback, IEEE TAC 41(7), 1046-1050, 1996, example 2; via F. Leibfritz, COMPleib:
  COnstrained Matrix-optimization Problem library, Tech. Report, University of Trier, 2004, example AC11'
domain: continuous
sample_time: 0.01
plant:
  A:
  - [-1.341, 0.9933, 0.0, -0.1689, -0.2518]
  - [43.223, -0.8693, 0.0, -17.251, -1.5766]
  - [1.341, 0.0067, 0.0, 0.1689, 0.2518]
  - [0.0, 0.0, 0.0, -20.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, -20.0]
  B:
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [20.0, 0.0]
  - [0.0, 20.0]
  C:
  - [0.0, 0.0, 1.0, 0.0, 0.0]
  - [47.76, -0.268, 0.0, -4.56, 4.45]
  - [0.0, 0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
- {name: y4, period: 3}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
