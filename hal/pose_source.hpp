#pragma once
#include <cstdint>

#include "hal/device.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::hal {

// The robot's pose in the world frame as an IMU/GPS/odometry filter reports it: it drifts and
// jumps, like the LAGR robot's POSE. The vehicle map does not depend on it; the global map does.
struct PoseEstimate {
  std::int64_t stamp_ns = 0;
  Pose2 pose;
  double sigma_xy_m = 0.0;  // the source's own 1-sigma claim
  double sigma_yaw_rad = 0.0;
  std::uint64_t seq = 0;
};

class PoseSource : public Device {
 public:
  virtual bool read_latest(PoseEstimate& out) = 0;
};

}  // namespace nearfar::hal
