#pragma once
// Raw stereo pair -> rectified pair (rows aligned, zero-disparity principal points), optionally
// downscaled: FAST-OD runs on 160x120 while the camera may deliver 640x480. The maps are made
// once; rectify() is a cv::remap (and an area-average downscale) into the caller's buffers.
// Our code allocates nothing per frame after the first; cv::remap itself makes ~10 small
// allocations per 640x480 image (OpenCV 4.6), and a non-integer downscale factor goes through
// cv::resize, which builds its tables on every call. The identity path allocates nothing.
#include <opencv2/core.hpp>

#include "nav/core/calibration.hpp"
#include "nav/stereo/camera_info.hpp"

namespace nearfar {

struct RectificationMaps {
  cv::Size size;                         // raw and rectified size (before any downscale)
  cv::Mat left1, left2, right1, right2;  // CV_16SC2 + CV_16UC1 for cv::remap; empty = identity
  StereoCalibration calibration;         // the rectified pair, mount fields from rig.mount
};

// Uses the rig's own R1/P1/R2/P2 when it has them, else cv::stereoRectify (or
// cv::fisheye::stereoRectify) with CALIB_ZERO_DISPARITY and alpha = 0: the rectified images
// hold valid pixels only, since black borders make the matcher invent disparities. A right
// principal point that differs from the left one in x is moved onto it (a shift of the right
// image), so that disparity = fx * baseline / depth holds with no offset. Throws
// std::runtime_error naming rig.source for a vertical rig, swapped cameras, or projection
// matrices that disagree.
RectificationMaps make_rectification_maps(const StereoRig& rig);

// The calibration of an image resized from calib's size to `to` with cv::INTER_AREA (pixel
// centres: u' = (u + 0.5) s - 0.5).
StereoCalibration scale_calibration(const StereoCalibration& calib, cv::Size to);

class Rectifier {
 public:
  // target_width 0: keep the rectified size; otherwise downscale to target_width x
  // round(height * target_width / width). Throws std::invalid_argument for a target wider than
  // the images or not > 0.
  explicit Rectifier(const StereoRig& rig, int target_width = 0);
  // Pass-through for a pair that is already rectified (the simulated camera).
  explicit Rectifier(const StereoCalibration& rectified, int target_width = 0);

  // Inputs: the raw pair, of input_size() and one type (CV_8UC1 or CV_8UC3), else
  // std::invalid_argument. Outputs must not share memory with the inputs; they are (re)created
  // at output_size() only when their size or type differs.
  void rectify(const cv::Mat& left_raw, const cv::Mat& right_raw, cv::Mat& left, cv::Mat& right);

  const StereoCalibration& calibration() const { return calib_; }  // of the output pair
  cv::Size input_size() const { return maps_.size; }
  cv::Size output_size() const { return {calib_.width, calib_.height}; }
  bool identity() const { return maps_.left1.empty(); }

 private:
  void one(const cv::Mat& raw, const cv::Mat& m1, const cv::Mat& m2, cv::Mat& full,
           cv::Mat& out) const;
  void downscale(const cv::Mat& full, cv::Mat& out) const;

  RectificationMaps maps_;
  StereoCalibration calib_;
  bool downscale_ = false;
  int box_factor_ = 0;  // > 0: an integer downscale, done without cv::resize's per-call tables
  cv::Mat full_left_, full_right_;  // full-size rectified images when downscaling
};

}  // namespace nearfar
