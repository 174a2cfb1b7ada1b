#pragma once
// The camera the FAR-OD tests project with: the simulator's rig at 320x240 (FAR-OD's input
// size), 66 degrees wide, 1 m high, pitched 12 degrees down.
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

}  // namespace nearfar::test
