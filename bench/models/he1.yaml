name: he1
kind: helicopter
source: 'Longitudinal motion of a VTOL helicopter; S. N. Singh and A. A. R. Coelho, Nonlinear control
  of mismatched uncertain linear systems and application to control of aircraft, J. Dyn. Syst. Meas. Control
  106, 203-210, 1984; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization Problem library, Tech.
  Report, University of Trier, 2004, example HE1'
note: a second sensor, the pitch angle x4, is added to the source's single output
domain: continuous
sample_time: 0.1
plant:
  A:
  - [-0.0366, 0.0271, 0.0188, -0.4555]
  - [0.0482, -1.01, 0.0024, -4.0208]
  - [0.1002, 0.3681, -0.707, 1.42]
  - [0.0, 0.0, 1.0, 0.0]
  B:
  - [0.4422, 0.1761]
  - [3.5446, -7.5922]
  - [-5.52, 4.49]
  - [0.0, 0.0]
  B2:
  - [0.04678, 0.0]
  - [0.04572, 0.00988]
  - [0.04369, 0.00111]
  - [-0.02179, 0.0]
  C:
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
