#pragma once
// --mode fast: the paper's FAST-OD-only mode; --mode fused / laser: the same pipeline with the
// laser + stereo occupancy grid and VFH+ of Kumar et al. for near-range avoidance (or the
// laser alone). Builds the navigator, the supervisor and the control loop on the simulated
// robot, runs the loop on its SCHED_FIFO thread until the robot crosses the finish or the time
// runs out, and reports what happened (and, fused / laser, writes the fusion pictures).
#include <functional>
#include <string>

#include "firmware/options.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/run_result.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

// The near-range mode of a --mode value (fast: vision; fused; laser).
NearMode near_mode_of(const std::string& mode);

// The navigator's parameters for a robot with these drives and laser in this world (map
// extent, goal), in this mode.
NavParams nav_params_for(const RobotConfig& config, const sim::World& world,
                         const hal::DriveLimits& limits, const hal::ScannerMount& laser = {},
                         NearMode mode = NearMode::vision);

// The laser and drive the loop uses instead of the simulator's own (--hal mixed: the real
// drivers, talking to the simulator's emulators). Null members keep the simulator's device.
struct DeviceOverrides {
  hal::RangeScanner* laser = nullptr;
  hal::DriveBase* drive = nullptr;
  // The drivers' counters for the shell's `sensors` (called on the shell's thread).
  std::function<std::string()> driver_counters;
};

RunResult run_fast(sim::SimRobot& robot, const RobotConfig& config, const Options& options,
                   const DeviceOverrides& overrides = {});

}  // namespace nearfar::firmware
