# The devices section (firmware/device_config.hpp) as --hal linux reads it.
devices:
  laser: {path: /dev/serial/by-id/usb-Hokuyo, baud: 115200, first_step: 44, last_step: 725,
          cluster: 1, range_max_m: 4.0, reply_timeout_ms: 1000, scan_timeout_ms: 500}
  drive:
    interface: can0
    master_node_id: 1
    left_node_id: 2
    right_node_id: 3
    right_inverted: true
    counts_per_m: 20000
    cycle_ms: 20
    bitrate: 500000
    restart_ms: 100
    log: /var/log/nearfar/can.log
  camera: {left: /dev/video0, right: /dev/video2, width: 640, height: 480, fps: 15,
           max_skew_ms: 5, calibration: calib.yaml}
