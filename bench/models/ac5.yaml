name: ac5
kind: aircraft
source: 'Boeing B-747 (discrete-time model); T. Ishihara, H.-J. Guo and H. Takeda, A design of discrete-time
  integral controllers with computation delays via loop transfer recovery, Automatica 28(3), 599-603,
  1992; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization Problem library, Tech. Report, University
  of Trier, 2004, example AC5'
domain: discrete
plant:
  A:
  - [0.9801, 0.0003, -0.098, 0.0038]
  - [-0.3868, 0.9071, 0.0471, -0.0008]
  - [0.1591, -0.0015, 0.9691, 0.0003]
  - [-0.0198, 0.0958, 0.0021, 1.0]
  B:
  - [-0.0001, 0.0058]
  - [0.0296, 0.0153]
  - [0.0012, -0.0908]
  - [0.0015, 0.0008]
  C:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
