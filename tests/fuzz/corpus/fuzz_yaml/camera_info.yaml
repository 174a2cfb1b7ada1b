image_width: 640
image_height: 480
camera_name: "left"   # ROS camera_info
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0, 320.5, 0, 502, 240, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5,
  data: [-0.25, 0.08, 0.001, -0.0008, -0.01]}
projection_matrix:
  rows: 3
  cols: 4
  data: [300, 0, 300.5, 0, 0, 300, 240, 0, 0, 0, 1, 0]
