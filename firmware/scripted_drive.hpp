#pragma once
// The scripted drive: the firmware's first job on a robot before any perception runs. It
// brings the devices up, drives either the world's reference route (pure pursuit on the pose
// source) or a script of timed wheel commands, stops on a stale pose, a bump or a drive fault,
// and records what every device did. The perception loop (FAST-OD) replaces the steering.
#include <cstdint>
#include <string>
#include <vector>

#include "firmware/options.hpp"
#include "firmware/robot_config.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

struct ScriptStep {
  double left_mps = 0.0, right_mps = 0.0, seconds = 0.0;
};

// Reads "LEFT RIGHT SECONDS" lines ('#' comments); errors name the file and line.
std::vector<ScriptStep> load_script(const std::string& path);

struct RunResult {
  std::uint64_t seed = 0;
  sim::Truth truth;
  std::string end_reason;
  std::uint64_t ticks = 0, frames = 0, scans = 0, odometry = 0, poses = 0;
  std::uint64_t stops_commanded = 0;
  double loop_hz = 0.0;
  std::vector<std::string> events;  // "T s DEVICE: health (detail)" on every change
};

RunResult run_scripted(sim::SimRobot& robot, const RobotConfig& config, const Options& options,
                       const std::vector<ScriptStep>& script);

}  // namespace nearfar::firmware
