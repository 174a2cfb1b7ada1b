#pragma once
// --hal linux: nearfard on the robot. Builds the real devices from the configuration's
// `devices:` section (V4L2 stereo camera, Hokuyo on its serial port, the two CiA 402 drives on a
// SocketCAN interface; the pose from wheel odometry; no bumper), gives each device its own
// "devio" I/O thread, and runs the same supervisor and control loop as the simulator does, on
// CLOCK_MONOTONIC, until the robot is within goal_radius of --goal or SIGINT/SIGTERM arrives.
// Then the drives are stopped and disabled and a report is printed.
//
// A device that is missing or fails at start is not fatal: its driver keeps reopening it (with
// backoff) and the loop does not move the robot until every device it needs delivers. What is
// fatal, with exit code 2 and a message naming the key or file, is configuration that cannot be
// right: a missing calibration file, a calibration for another image size, bad node ids.
#include "firmware/options.hpp"
#include "firmware/robot_config.hpp"

namespace nearfar::firmware {

// Exit codes as main()'s: 0 ok (goal reached or stopped by a signal), 1 a run-time failure,
// 2 bad input.
int linux_main(const Options& options, const RobotConfig& config);

}  // namespace nearfar::firmware
