name: ac17
kind: aircraft
source: 'L-1011 lateral axis; A. R. Galimidi and B. R. Barmish, The constrained Lyapunov problem and its
  application to robust output feedback stabilization, IEEE TAC 31(5), 410-419, 1986; via F. Leibfritz,
  COMPleib: COnstrained Matrix-optimization Problem library, Tech. Report, University of Trier, 2004,
  example AC17'
domain: continuous
sample_time: 0.1
plant:
  A:
  - [-2.98, 0.93, 0.0, -0.034]
  - [-0.99, -0.21, 0.035, -0.0011]
  - [0.0, 0.0, 0.0, 1.0]
  - [0.39, -5.555, 0.0, -1.89]
  B:
  - [-0.032]
  - [0.0]
  - [0.0]
  - [-1.6]
  C:
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
actuators:
- {name: u1, period: 2}
