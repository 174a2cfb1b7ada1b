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
loop:
  budget_ms: 300        # capture -> wheel command; a cycle that would breach it commands a stop
  camera_max_age_ms: 300
  pose_max_age_ms: 500
  poll_ms: 5            # how often the loop looks for a new frame
  warmup_cycles: 30     # heap allocations are counted after these
  supervisor_timeout_ms: 100   # loop silent this long -> the supervisor stops the drives
  supervisor_clear_ms: 1000    # the loop must tick normally this long before driving again
nav:
  fastod_width: 160     # FAST-OD resolution (paper: 160x120)
  # rt_bm: our block matcher, allocation-free per frame; bm, sgbm: OpenCV's (allocate per call)
  disparity: {algorithm: rt_bm, num_disparities: 48, block_size: 9, uniqueness: 10}
  # Fit to <= 1500 points (a plane has 3 parameters); between full (Hough) searches, refine the
  # last plane for up to 20 frames (1.3 s at 15 Hz; a refit that degrades or fails searches at
  # once).
  ground: {method: hough, inlier_threshold_m: 0.08, max_points: 1500, track_frames: 20}
  # The global map (the memory): obstacle evidence is cleared at a quarter of the rate it builds.
  map: {resolution_m: 0.2, clear_rate: 0.25}
  fastod: {range_m: 5.0, obstacle_min_height_m: 0.15, robot_height_m: 1.0}
  # A* on rays: weighted (heuristic x2: routes at most 2x the best) and bounded, so a
  # plan fits the loop's budget; unknown ground costs 0.3 (optimistic: the robot explores).
  plan: {max_speed_mps: 1.0, max_nodes: 1500, heuristic_weight: 2.0, unknown_cost: 0.3}
  # --mode fused / laser: Kumar et al.'s laser + stereo occupancy grid and VFH+
  # (firmware/near_range.hpp; the stages in nav/fusion and nav/vfh document each rule).
  near:
    stereo_width: 320        # fused: the pair is matched at 320x240 (the vision map wants density)
    picture_every: 75        # frames between DIR/fusion_SEED_NNN.png (5 s at 15 Hz; 0 = none)
    laser_max_age_ms: 500    # no newer scan: the robot stops (the laser is a required input)
    laser_range_m: 4.0       # the URG-04LX's specified reach; 2.5 reproduces the paper's Fig. 7
    fusion:
      range_tolerance_m: 0.15   # the paper's dr (its example: 1.00 vs 1.01 m agree)
      range_m: 8.0              # R: stereo points farther than this are pruned (noise grows as d^2)
      # Column densities (points per m^3 of a 0.1 x 0.1 x 1.0 m column, i.e. 3 and 15 points):
      # below beta_min free, above beta_max occupied, between: the flag of the cell in front.
      # Chosen on the simulated lab: floor noise stays below 15, a wall keeps > 20 to 8 m.
      beta_min_per_m3: 300
      beta_max_per_m3: 1500
      ground: plane             # plane: the Hough / RANSAC plane of the frame; flat: z = 0
      # Ground cancellation band and the lowest obstacle (the paper's h << clearance), as
      # FAST-OD's: outdoor ground undulates about the frame's plane.
      ground_band_m: 0.08
      min_obstacle_height_m: 0.15
    # VFH+ (Ulrich & Borenstein 1998): 5 degree sectors, s_max 16 and mu 5 / 2 / 2 are the
    # paper's. Thresholds for the 3 m window, where an obstacle cell weighs 1 - d^2 / 9: a sector
    # closes on more than one cell's worth (tau_high 1.0; a wall or a bush is many cells) and
    # opens below 0.6. With 0.3 / 0.5 (the library's default) single cells of stereo noise on
    # course 1's bumpy track closed the way ahead and the robot dithered at the start.
    vfh: {window_radius_m: 3.0, robot_radius_m: 0.35, safety_m: 0.1, tau_low: 0.6, tau_high: 1.0,
          wide_valley_sectors: 16, mu_target: 5, mu_current: 2, mu_previous: 2, max_speed_mps: 1.0}
  # FAR-OD, the long-range vision (--mode far / far-trained; firmware/farod_worker.hpp and the
  # stages in nav/farod). Relative paths are relative to this file.
  farod:
    # The offline-trained feature network and the online classifier's defaults, both from
    # tools/farod_train (nav/farod/models: the shipped model, trained on worlds other than the
    # courses). defaults "" starts from all-zero parameters. tests/data/farod/good.onnx is a
    # random-weight model of the same shape: the whole pipeline runs, but expect chance.
    model: ../../nav/farod/models/farod_net.onnx
    defaults: ../../nav/farod/models/farod_defaults.yaml
    # --mode far-trained loads the warm-up drive's parameters from here (--farod-params FILE
    # overrides); a missing or bad file stops the firmware at start. On the robot: the state
    # directory the package creates (README.md, FAR-OD: the warm-up drive).
    trained_params: /var/lib/nearfar/farod_params.yaml
    width: 320                # FAR-OD sees the left image at 320x240
    picture_every: 20         # FAR-OD frames between DIR/farod_SEED_NNN.png (0 = none)
    # Lockstep: a result becomes visible after its compute time rounded up to this, so that a
    # run repeats while each frame's compute stays within the same quantum. 100: a frame takes
    # ~35 ms of CPU on an idle 2-core host and 44-57 ms (p99 up to 80) beside another run or CI,
    # a range a 50 ms quantum splits (identical runs diverged); later than the robot, never earlier.
    lockstep_quantum_ms: 100
    # FAR-OD takes a frame at most every this often (0 = every frame): 5 Hz, ~20% of a core;
    # the far map changes every 0.26 m at full speed (firmware/farod_worker.hpp).
    min_period_ms: 200
    max_age_s: 3.0            # an older far map is dropped, not merged
    epochs_per_frame: 1
    learning_rate: 0.0001     # the paper's fixed rate
    weight_decay: 0.01        # towards the defaults
    ring_per_class: 300
    held_out_fraction: 0.2    # of the labelled ground, held out for the error rate
    # The window count sets FAR-OD's cost (~0.1 ms of CPU per window, nav/farod/farod.hpp):
    # windows 10 band px (0.9 m) apart, half overlapping, in bands at most 400 band px (36 m)
    # wide: ~360 windows, ~37 ms a frame. 5 and 0 (no cap) are ~870 windows, ~80 ms.
    window_stride: 10
    max_band_width: 400
# The real robot's devices (--hal linux; --hal mixed uses the ids and units with emulated
# devices). Mounts and limits come from the camera/laser/drive sections above.
devices:
  camera:
    left: /dev/video0     # two cameras paired by timestamp ...
    right: /dev/video2    # ... or "" for one side-by-side device (both eyes in one frame)
    width: 640            # of one eye; the calibration must be for this size
    height: 480
    fps: 15
    max_skew_ms: 0        # left/right pairing bound; 0 = half a frame period
    calibration: ""       # required on the robot: OpenCV stereoCalibrate YAML or calib.yaml
  laser:
    path: /dev/ttyACM0    # better /dev/serial/by-id/usb-Hokuyo_...: stable across replugs
    baud: 115200          # RS-232 only; USB CDC-ACM ignores it
    first_step: 44        # URG-04LX: 44..725 = 240 degrees
    last_step: 725
    cluster: 1
    range_max_m: 4.0      # what the map trusts (specified accuracy; the unit reads to 5.6 m)
    reply_timeout_ms: 1000
    scan_timeout_ms: 500  # no scan this long while streaming -> reconnect
  drive:
    interface: can0
    master_node_id: 1
    left_node_id: 2
    right_node_id: 3
    right_inverted: true  # the right motor is mounted mirrored
    counts_per_m: 20000   # drive velocity units per metre of wheel surface
    cycle_ms: 10          # RPDOs + SYNC
    bitrate: 500000       # set with the link down (ip link / libsocketcan); not by nearfard
    restart_ms: 100       # bus-off automatic restart, set through libsocketcan when possible
    heartbeat_ms: 20      # every node's heartbeat period
    heartbeat_timeout_ms: 60   # a silent drive faults and stops the other (and vice versa)
    sdo_timeout_ms: 50

shell:                    # the diagnostics shell (--shell-pty / --shell-serial / --shell-socket)
  password_hash: ""       # crypt(5) hash that `unlock` checks ("" = the shell is read-only);
                          # make one with: nearfar-tool hash-password  (or mkpasswd -m sha-512)
  serial_baud: 115200     # --shell-serial DEV
  unlock_timeout_s: 600   # an idle unlocked session locks again
  max_jog_s: 5            # `drive V W SECONDS` is capped to this
