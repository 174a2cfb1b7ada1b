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

// The diagnostics shell (firmware/shell/). Without a password hash nothing can be unlocked:
// the shell is read-only.
struct ShellConfig {
  std::string password_hash;  // crypt(5), e.g. from `nearfar-tool hash-password`
  int serial_baud = 115200;   // --shell-serial DEV
  std::int64_t unlock_timeout_ns = 600'000'000'000;  // an idle unlocked session locks again
  std::int64_t max_jog_ns = 5'000'000'000;           // `drive V W SECONDS` is capped to this
};

struct RobotConfig {
  sim::SimRobotParams sim;
  ControlParams control;  // the scripted drive (--mode route)
  LoopParams loop;
  NavParams nav;
  std::int64_t supervisor_timeout_ns = 100'000'000;
  std::int64_t supervisor_clear_ns = 1'000'000'000;
  DeviceConfig devices;  // --hal linux / mixed
  ShellConfig shell;
};

// Throws yaml::Error naming file, line and key. An empty path gives the defaults.
RobotConfig load_robot_config(const std::string& path);
// The same from text already in memory (tests, the fuzzer); `name` stands for the file in
// errors. Empty text gives the defaults.
RobotConfig parse_robot_config(std::string_view text, const std::string& name);
// `text` (same format, any subset of keys) applied over `base`, with the same checks: the
// shell's parameter overlay (param set/save) is read this way after the config file.
RobotConfig apply_robot_config(RobotConfig base, std::string_view text, const std::string& name);
// The parameter overlay file (--params) over `base`; a missing file changes nothing.
RobotConfig apply_robot_config_file(RobotConfig base, const std::string& path);

}  // namespace nearfar::firmware
