#pragma once
#include <cstdint>

#include <opencv2/core.hpp>

#include "hal/device.hpp"
#include "nav/core/calibration.hpp"

namespace nearfar::hal {

// A rectified stereo pair. The buffers are allocated once (at configure) and reused.
struct StereoFrame {
  cv::Mat left;                     // CV_8UC3 BGR, rectified
  cv::Mat right;                    // same size and type
  std::int64_t left_stamp_ns = 0;   // mid-exposure, on the Clock's timeline
  std::int64_t right_stamp_ns = 0;  // |left - right| is the pair skew
  std::uint64_t seq = 0;            // increments per delivered pair; gaps = dropped frames
};

class StereoCamera : public Device {
 public:
  // Calibration of the rectified pair: valid after configure().
  virtual const StereoCalibration& calibration() const = 0;
  // Copies the newest pair into `out` if one arrived since the last call; never blocks. `out`
  // must have been prepared with prepare() so that the copy does not allocate.
  virtual bool read_latest(StereoFrame& out) = 0;
  void prepare(StereoFrame& f) const {
    const auto& c = calibration();
    f.left.create(c.height, c.width, CV_8UC3);
    f.right.create(c.height, c.width, CV_8UC3);
  }
};

}  // namespace nearfar::hal
