#pragma once
// A ground plane estimate, as every estimator (Hough + least squares, RANSAC) reports it.
#include <Eigen/Core>

namespace nearfar {

struct GroundPlane {
  bool valid = false;
  const char* failure = "";  // why not valid: "too few points", "degenerate", ...
  // In the robot frame: normal . p + offset = 0, normal unit and pointing up (normal.z > 0).
  Eigen::Vector3d normal{0.0, 0.0, 1.0};
  double offset_m = 0.0;
  // The same plane in disparity space (rectified stereo maps planes to planes):
  // d = disparity[0] * u + disparity[1] * v + disparity[2]; the paper's [row, column,
  // disparity, offset] form is {disparity[1], disparity[0], -1, disparity[2]}.
  Eigen::Vector3d disparity{0.0, 0.0, 0.0};
  // The camera relative to this plane: height of the left optical centre above it, and the
  // optical axis' pitch (down positive) and roll, in degrees.
  double camera_height_m = 0.0;
  double pitch_deg = 0.0;
  double roll_deg = 0.0;
  double inlier_ratio = 0.0;  // inliers / points considered
  // Signed height of a robot-frame point above the plane.
  double height_of(double x, double y, double z) const {
    return normal.x() * x + normal.y() * y + normal.z() * z + offset_m;
  }
};

}  // namespace nearfar
