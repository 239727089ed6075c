name: psm
kind: power system
source: 'Two-area power system; C. E. Fosha and O. I. Elgerd, The megawatt-frequency control problem:
  a new approach via optimal control theory, IEEE Trans. Power App. Syst. 89, 563-571, 1970; via F. Leibfritz,
  COMPleib: COnstrained Matrix-optimization Problem library, Tech. Report, University of Trier, 2004,
  example PSM'
domain: continuous
sample_time: 0.02
plant:
  A:
  - [-0.04165, 0.0, 4.92, -4.92, 0.0, 0.0, 0.0]
  - [-5.21, -12.5, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 3.33, -3.33, 0.0, 0.0, 0.0, 0.0]
  - [0.545, 0.0, 0.0, 0.0, -0.545, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 4.92, -0.04165, 0.0, 4.92]
  - [0.0, 0.0, 0.0, 0.0, -5.21, -12.5, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 3.33, -3.33]
  B:
  - [-4.92, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, -4.92]
  - [0.0, 0.0]
  - [0.0, 0.0]
  B2:
  - [0.0, 0.0]
  - [12.5, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0, 12.5]
  - [0.0, 0.0]
  C:
  - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
sensors:
- {name: y1, period: 1}
- {name: y2, period: 2}
- {name: y3, period: 4}
actuators:
- {name: u1, period: 2}
- {name: u2, period: 3}
