#pragma once
// Disparity image -> point cloud in the robot frame, keeping each point's (u, v, d) for the
// stages that work in disparity space.
//
// Camera frame (OpenCV: x right, y down, z forward) from the rectified pinhole:
//   Z = fx B / d,  X = (u - cx) Z / fx,  Y = (v - cy) Z / fy.
// Robot frame (REP-103) from the mount of the left camera: optical centre at (mount_x_m,
// mount_y_m, camera_height_m), optical axis pitched down by camera_pitch_deg, no roll or yaw:
//   x = mount_x + Z cos p - Y sin p,  y = mount_y - X,  z = height - Z sin p - Y cos p.
#include <cstddef>

#include <opencv2/core.hpp>

#include "nav/core/calibration.hpp"
#include "nav/core/point_cloud.hpp"

namespace nearfar {

class CloudBuilder {
 public:
  // stride: use every stride-th column and row (>= 1). Points farther than max_range_m along
  // the optical axis (disparity below fx B / max_range_m) are dropped: their range error grows
  // with the square of the range. Throws std::invalid_argument on a bad calibration, stride or
  // range.
  explicit CloudBuilder(const StereoCalibration& calib, int stride = 1, double max_range_m = 40.0);

  // disparity: CV_32F of the calibration's size, pixels, <= 0 or non-finite = invalid (what
  // DisparityEngine writes). Clears `out` and fills it up to its capacity, row by row from the
  // top; size it with max_points() to keep every point. Never allocates. Throws
  // std::invalid_argument on a wrong size or type.
  void build(const cv::Mat& disparity, PointCloud& out) const;

  // The most points build() can produce from an image of this size.
  std::size_t max_points(cv::Size size) const;

  const StereoCalibration& calibration() const { return calib_; }
  int stride() const { return stride_; }

 private:
  StereoCalibration calib_;
  int stride_;
  float min_disparity_;
  float cos_p_, sin_p_;
};

}  // namespace nearfar
