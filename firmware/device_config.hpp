#pragma once
// The `devices:` section of the robot configuration: which real devices `--hal linux` opens
// and how (`--hal mixed` uses the same settings, with the laser's path and the CAN bus replaced
// by the simulator's emulators). Geometry (mounts, track, limits) stays in the camera/laser/
// drive sections that the simulator shares, so that one file describes one robot.
#include <cstdint>
#include <string>

#include "nav/core/yaml.hpp"

namespace nearfar::firmware {

struct LaserDeviceConfig {
  std::string path = "/dev/ttyACM0";  // better: /dev/serial/by-id/usb-Hokuyo_...
  int baud = 115200;                  // ignored over USB CDC-ACM
  int first_step = 44, last_step = 725, cluster = 1;
  // The URG-04LX measures to 5.6 m but is specified (1% accuracy) to 4 m: the map trusts that.
  double range_max_m = 4.0;
  std::int64_t reply_timeout_ns = 1'000'000'000;
  std::int64_t scan_timeout_ns = 500'000'000;  // no scan this long while streaming -> reconnect
};

struct DriveDeviceConfig {
  std::string interface = "can0";
  int master_node_id = 1;
  int left_node_id = 2, right_node_id = 3;
  bool right_inverted = true;             // the right motor is mounted mirrored
  double counts_per_m = 20000;            // drive velocity units per metre of wheel surface
  std::int64_t cycle_ns = 10'000'000;     // RPDOs + SYNC: a 100 Hz velocity loop
  std::int64_t bitrate = 500'000;         // set through libsocketcan on a real controller
  std::int64_t restart_ns = 100'000'000;  // bus-off auto restart (can restart-ms)
  // Supervision (cia402_master.hpp): every node beats this often; a drive silent for the
  // timeout faults and stops the other, and the drives stop themselves when the master is.
  std::int64_t heartbeat_ns = 20'000'000;
  std::int64_t heartbeat_timeout_ns = 60'000'000;
  std::int64_t sdo_timeout_ns = 50'000'000;
};

struct CameraDeviceConfig {
  std::string left = "/dev/video0", right = "/dev/video2";  // right "" = one side-by-side device
  int width = 640, height = 480;                            // of one eye
  int fps = 15;
  std::int64_t max_skew_ns = 0;  // 0 = half a frame period
  std::string calibration;       // OpenCV stereoCalibrate file or nearfar calib.yaml (required)
};

struct DeviceConfig {
  LaserDeviceConfig laser;
  DriveDeviceConfig drive;
  CameraDeviceConfig camera;
};

// Throws yaml::Error naming the file, line and key of a bad value.
void parse_device_config(const yaml::Node& devices, DeviceConfig& out);

}  // namespace nearfar::firmware
