name: mfp
kind: floating platform
source: 'Moored floating platform; C. Scherer, P. Gahinet and M. Chilali, Multiobjective output-feedback
  control via LMI optimization, IEEE TAC 42(7), 896-911, 1997; via F. Leibfritz, COMPleib: COnstrained
  Matrix-optimization Problem library, Tech. Report, University of Trier, 2004, example MFP'
domain: continuous
sample_time: 0.2
plant:
  A:
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  - [-0.101, -0.1681, -0.04564, -0.01075]
  - [0.06082, -2.1407, -0.05578, -0.1273]
  B:
  - [0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0]
  - [0.1179, 0.1441, 0.1476]
  - [0.1441, 1.7057, -0.7557]
  C:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
- {name: u3, period: 1}
