#pragma once
#include <array>
#include <cstdint>

#include "hal/device.hpp"

namespace nearfar::hal {

// One planar scan, counter-clockwise (REP-103), in the scanner's frame. Ranges follow REP-117:
// +inf = no return within range_max ("nothing there", not an obstacle), -inf = closer than
// range_min, NaN = a measurement error. Fixed capacity so that copies never allocate.
struct RangeScan {
  static constexpr int kMaxBeams = 1440;
  std::int64_t stamp_ns = 0;           // time of the first beam
  std::int64_t time_increment_ns = 0;  // between consecutive beams
  float angle_min = 0.f;               // rad, of beam 0
  float angle_increment = 0.f;         // rad
  float range_min = 0.f, range_max = 0.f;
  int count = 0;
  std::uint64_t seq = 0;
  std::array<float, kMaxBeams> ranges{};
};

// Mounting of the scanner on the robot (robot frame, metres/radians).
struct ScannerMount {
  double x = 0.0, y = 0.0, z = 0.3, yaw = 0.0;
};

class RangeScanner : public Device {
 public:
  virtual ScannerMount mount() const = 0;
  virtual bool read_latest(RangeScan& out) = 0;
};

}  // namespace nearfar::hal
