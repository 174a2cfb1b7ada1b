# nearfar robot configuration: geometry, devices, budgets. Every key is optional; a key that
# is misspelt or out of range stops the firmware at start with FILE:LINE: KEY: reason.
# Defaults model the LAGR robot of the Hadsell et al. paper (1.3 m/s, 1 m tall) with a 12 cm
# baseline stereo pair and a Hokuyo URG-04LX.
camera:
  width: 320            # 160x120 .. 640x480
  height: 240
  hfov_deg: 66
  baseline_m: 0.12
  mount_x_m: 0.3        # rig centre ahead of the axle
  mount_y_m: 0.0
  height_m: 1.0         # optical centres above the ground
  pitch_deg: 12         # looking down
  fps: 15
  noise_sigma: 1.0      # grey levels
  exposure_jitter: 0.0
  gain_mismatch: 0.0
laser:
  x_m: 0.45
  height_m: 0.3
drive:
  track_m: 0.6
  max_speed_mps: 1.3
  max_accel_mps2: 1.0
  quick_stop_decel_mps2: 3.0
  encoder_ticks_per_m: 2000
body:
  length_m: 1.0
  width_m: 0.7
  height_m: 1.0
  clearance_m: 0.08
sim:
  physics_dt_s: 0.005
  compute_quantum_s: 0.01
control:
  period_s: 0.05        # scripted drive loop
  speed_mps: 1.0
  lookahead_m: 2.0
  pose_max_age_s: 0.5   # older pose -> stop
