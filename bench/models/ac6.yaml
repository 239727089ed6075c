name: ac6
kind: aircraft
source: 'L-1011 lateral model with actuator dynamics (COMPleib AC6); via F. Leibfritz, COMPleib: COnstrained
  Matrix-optimization Problem library, Tech. Report, University of Trier, 2004, example AC6'
domain: continuous
sample_time: 0.01
plant:
  A:
  - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, -0.154, -0.0042, 1.54, 0.0, -0.744, -0.032]
  - [0.0, 0.249, -1.0, -5.2, 0.0, 0.337, -1.12]
  - [0.0386, -0.996, -0.0003, -2.117, 0.0, 0.02, 0.0]
  - [0.0, 0.5, 0.0, 0.0, -4.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, -20.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -25.0]
  B:
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [20.0, 0.0]
  - [0.0, 25.0]
  C:
  - [0.0, -0.154, -0.0042, 1.54, 0.0, -0.744, -0.032]
  - [0.0, 0.249, -1.0, -5.2, 0.0, 0.337, -1.12]
  - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
- {name: y4, period: 3}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
