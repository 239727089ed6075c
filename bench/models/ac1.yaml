name: ac1
kind: aircraft
source: 'Y. S. Hung and A. G. J. MacFarlane, Multivariable Feedback: A Quasi-Classical Approach, LNCIS
  40, Springer, 1982; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization Problem library, Tech.
  Report, University of Trier, 2004, example AC1'
domain: continuous
sample_time: 0.2
plant:
  A:
  - [0.0, 0.0, 1.132, 0.0, -1.0]
  - [0.0, -0.0538, -0.1712, 0.0, 0.0705]
  - [0.0, 0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0485, 0.0, -0.8556, -1.013]
  - [0.0, -0.2909, 0.0, 1.0532, -0.6859]
  B:
  - [0.0, 0.0, 0.0]
  - [-0.12, 1.0, 0.0]
  - [0.0, 0.0, 0.0]
  - [4.419, 0.0, -1.665]
  - [1.575, 0.0, -0.0732]
  B2:
  - [0.03593, 0.0, 0.01672]
  - [0.0, 0.00989, 0.0]
  - [0.0, -0.07548, 0.0]
  - [0.0, 0.0, 0.05635]
  - [0.00145, 0.0, 0.06743]
  C:
  - [1.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0, 0.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
- {name: u3, period: 1}
