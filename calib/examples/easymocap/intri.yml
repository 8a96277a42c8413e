%YAML:1.0
---
names:
  - "cam01"
  - "cam02"
  - "cam03"
  - "cam04"
K_cam01: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1452.3, 0.0, 961.2, 0.0, 1450.9, 538.7, 0.0, 0.0, 1.0]
dist_cam01: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.112, 0.0871, 0.00031, -0.00042, -0.0213]
H_cam01: 1080
W_cam01: 1920
K_cam02: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1498.7, 0.0, 955.8, 0.0, 1497.2, 544.1, 0.0, 0.0, 1.0]
dist_cam02: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.098, 0.0712, -0.00018, 0.00027, -0.0154]
H_cam02: 1080
W_cam02: 1920
K_cam03: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1475.1, 0.0, 963.9, 0.0, 1476.0, 541.3, 0.0, 0.0, 1.0]
dist_cam03: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.121, 0.0934, 0.00052, 0.00011, -0.0257]
H_cam03: 1080
W_cam03: 1920
K_cam04: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1461.8, 0.0, 958.4, 0.0, 1460.4, 536.2, 0.0, 0.0, 1.0]
dist_cam04: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.105, 0.0803, -0.00036, -0.00021, -0.0188]
H_cam04: 1080
W_cam04: 1920
