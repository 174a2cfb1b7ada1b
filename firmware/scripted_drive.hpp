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
#include "firmware/run_result.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

struct ScriptStep {
  double left_mps = 0.0, right_mps = 0.0, seconds = 0.0;
};

// Reads "LEFT RIGHT SECONDS" lines ('#' comments); errors name the file and line.
std::vector<ScriptStep> load_script(const std::string& path);

RunResult run_scripted(sim::SimRobot& robot, const RobotConfig& config, const Options& options,
                       const std::vector<ScriptStep>& script);

}  // namespace nearfar::firmware
