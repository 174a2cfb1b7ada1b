#pragma once
// The robot configuration file (firmware/config/nearfar.yaml documents every key).
#include <string>
#include <string_view>

#include "firmware/control_loop.hpp"
#include "firmware/device_config.hpp"
#include "firmware/navigator.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

struct ControlParams {
  double period_s = 0.05;
  double speed_mps = 1.0;
  double lookahead_m = 2.0;
  double pose_max_age_s = 0.5;
};

struct RobotConfig {
  sim::SimRobotParams sim;
  ControlParams control;  // the scripted drive (--mode route)
  LoopParams loop;
  NavParams nav;
  std::int64_t supervisor_timeout_ns = 100'000'000;
  std::int64_t supervisor_clear_ns = 1'000'000'000;
  DeviceConfig devices;  // --hal linux / mixed
};

// Throws yaml::Error naming file, line and key. An empty path gives the defaults.
RobotConfig load_robot_config(const std::string& path);
// The same from text already in memory (tests, the fuzzer); `name` stands for the file in
// errors. Empty text gives the defaults.
RobotConfig parse_robot_config(std::string_view text, const std::string& name);

}  // namespace nearfar::firmware
