#pragma once
// The camera the FAR-OD tests project with: the simulator's rig at 320x240 (FAR-OD's input
// size), 66 degrees wide, 1 m high, pitched 12 degrees down.
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross()
#include <cmath>

#include "nav/core/calibration.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::test {

inline StereoCalibration farod_test_calibration(double mount_y_m = 0.0) {
  StereoCalibration c;
  c.width = 320;
  c.height = 240;
  c.fx = c.fy = 160.0 / std::tan(deg2rad(33.0));
  c.cx = 159.5;
  c.cy = 119.5;
  c.baseline_m = 0.12;
  c.mount_x_m = 0.3;
  c.mount_y_m = mount_y_m;
  c.camera_height_m = 1.0;
  c.camera_pitch_deg = 12.0;
  return c;
}

// The camera in the robot frame: pitched by the calibration, then rolled (right side down) by
// roll_deg about its optical axis. Axes as OpenCV's: x right, y down, z forward.
struct TestCamera {
  Eigen::Vector3d o, x, y, z;
};
inline TestCamera test_camera(const StereoCalibration& c, double roll_deg) {
  using V = Eigen::Vector3d;
  const double p = deg2rad(c.camera_pitch_deg), r = deg2rad(roll_deg);
  const V z(std::cos(p), 0, -std::sin(p)), x0(0, -1, 0), y0 = z.cross(x0);
  return {V(c.mount_x_m, c.mount_y_m, c.camera_height_m), std::cos(r) * x0 + std::sin(r) * y0,
          std::cos(r) * y0 - std::sin(r) * x0, z};
}

}  // namespace nearfar::test
