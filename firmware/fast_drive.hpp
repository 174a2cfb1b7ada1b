#pragma once
// --mode fast: the paper's FAST-OD-only mode. Builds the navigator, the supervisor and the
// control loop on the simulated robot, runs the loop on its SCHED_FIFO thread until the robot
// crosses the finish or the time runs out, and reports what happened.
#include "firmware/options.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/run_result.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

// The navigator's parameters for a robot with these drives in this world (map extent, goal).
NavParams nav_params_for(const RobotConfig& config, const sim::World& world,
                         const hal::DriveLimits& limits);

RunResult run_fast(sim::SimRobot& robot, const RobotConfig& config, const Options& options);

}  // namespace nearfar::firmware
