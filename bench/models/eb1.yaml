name: eb1
kind: flexible structure
source: 'Euler-Bernoulli beam, damping 0.01, five modes; J. C. Geromel and P. B. Gapski, Synthesis of
  positive real H2 controllers, IEEE TAC 42(7), 988-992, 1997; via F. Leibfritz, COMPleib: COnstrained
  Matrix-optimization Problem library, Tech. Report, University of Trier, 2004, example EB1'
domain: continuous
sample_time: 0.01
plant:
  A:
  - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [-1.0, -0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, -16.0, -0.08, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, -81.0, -0.18, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -256.0, -0.32, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -625.0, -0.5]
  B:
  - [0.0]
  - [0.9877]
  - [0.0]
  - [-0.309]
  - [0.0]
  - [-0.891]
  - [0.0]
  - [0.5878]
  - [0.0]
  - [0.7071]
  C:
  - [0.0, 0.9877, 0.0, -0.309, 0.0, -0.891, 0.0, 0.5878, 0.0, 0.7071]
sensors:
- {name: y1, period: 1}
actuators:
- {name: u1, period: 2}
