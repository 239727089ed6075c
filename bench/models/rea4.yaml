name: rea4
kind: chemical reactor
source: 'Chemical reactor (discrete-time model); P. M. Makila, Parametric LQ control, Int. J. Control
  41(6), 1413-1428, 1985; via F. Leibfritz, COMPleib: COnstrained Matrix-optimization Problem library,
  Tech. Report, University of Trier, 2004, example REA4'
note: the process noise enters through the source's disturbance input B1 = e_8
domain: discrete
plant:
  A:
  - [0.5623, -0.01642, 0.01287, -0.0161, 0.02094, -0.02988, 0.0183, 0.008743]
  - [0.102, 0.6114, -0.02468, 0.02468, -0.03005, 0.04195, -0.02559, 0.03889]
  - [0.1361, 0.2523, 0.641, -0.03404, 0.03292, -0.04296, 0.02588, 0.08467]
  - [0.09951, 0.2859, 0.3476, 0.6457, -0.03249, 0.03316, -0.01913, 0.1103]
  - [-0.04794, 0.08708, 0.3297, 0.3102, 0.6201, -0.03015, 0.01547, 0.08457]
  - [-0.1373, -0.1224, 0.1705, 0.3106, 0.191, 0.5815, -0.01274, 0.05394]
  - [-0.1497, -0.1692, 0.1165, 0.2962, 0.1979, 0.07631, 0.5242, 0.04702]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6065]
  B:
  - [-0.1774]
  - [-0.2156]
  - [-0.2194]
  - [-0.09543]
  - [0.0579]
  - [0.09303]
  - [0.08962]
  - [0.0]
  B2:
  - [0.0]
  - [0.0]
  - [0.0]
  - [0.0]
  - [0.0]
  - [0.0]
  - [0.0]
  - [1.0]
  C:
  - [-0.0049, 0.0049, -0.006, 0.01, 0.0263, 0.3416, 0.6759, 0.0]
sensors:
- {name: y1, period: 1}
actuators:
- {name: u1, period: 2}
