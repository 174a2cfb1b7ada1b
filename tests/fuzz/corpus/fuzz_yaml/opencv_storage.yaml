%YAML:1.0
---
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 7.0e+02, 0., 3.2e+02, 0., 7.0e+02, 2.4e+02, 0., 0., 1. ]
D: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -1.0000000000000001e-01, 1.0e-02, 0., 0., 0. ]
image_size: [ 640, 480 ]
