name: ac12
kind: aircraft
source: 'ASTOVL aircraft; S. Toffner-Clausen, System Identification and Robust Control: A Case Study Approach,
  Springer, 1996, p. 274; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization Problem library,
  Tech. Report, University of Trier, 2004, example AC12'
domain: continuous
sample_time: 0.2
plant:
  A:
  - [-0.0017, 0.0413, -5.3257, -9.7565]
  - [-0.0721, -0.3393, 49.5146, -1.0097]
  - [-0.0008, 0.0138, -0.2032, 0.0009]
  - [0.0, 0.0, 1.0, 0.0]
  B:
  - [0.2086, -0.0005, -0.0271]
  - [-0.0005, 0.2046, 0.0139]
  - [-0.0047, 0.0023, 0.1226]
  - [0.0, 0.0, 0.0]
  B2:
  - [0.033, 0.0, 0.0]
  - [0.0, 0.048, -0.002]
  - [-0.064, 0.0, 0.34]
  - [0.0, 0.0, 0.006]
  C:
  - [0.0, 0.0, 57.2958, 0.0]
  - [0.0, 0.0, 0.0, 57.2958]
  - [0.1045, -0.9945, 0.1375, 51.5791]
  - [-0.0002, 0.0045, 0.0, 0.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
- {name: y4, period: 3}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
- {name: u3, period: 1}
