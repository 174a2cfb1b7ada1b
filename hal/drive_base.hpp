#pragma once
#include <cstdint>

#include "hal/device.hpp"

namespace nearfar::hal {

// The power stage, as CiA 402 drives expose it (the CAN backend maps onto it directly).
enum class DriveState : std::uint8_t { disabled, enabled, quick_stop, fault };

struct WheelCommand {
  double left_mps = 0.0;  // wheel surface speed, + forward
  double right_mps = 0.0;
  std::int64_t stamp_ns = 0;  // when the command was computed
};

// Encoder odometry: cumulative wheel travel and wheel speeds, as the encoders measure them
// (slip is not in here: that is the point of having a separate pose source).
struct WheelOdometry {
  std::int64_t stamp_ns = 0;
  double left_m = 0.0, right_m = 0.0;
  double left_mps = 0.0, right_mps = 0.0;
  std::uint64_t seq = 0;
};

struct DriveLimits {
  double track_m = 0.6;        // distance between the wheels' contact lines
  double max_speed_mps = 1.3;  // per wheel
  double max_accel_mps2 = 1.0;
};

class DriveBase : public Device {
 public:
  virtual DriveLimits limits() const = 0;
  virtual DriveState drive_state() const = 0;
  // Sets the wheel speed targets; ignored (and counted) unless enabled. Never blocks.
  virtual void command(const WheelCommand& cmd) = 0;
  // Decelerates both wheels to rest at the drives' quick-stop ramp and holds them there.
  virtual void quick_stop() = 0;
  // Fault -> disabled, if the drive's fault has cleared; activate() then re-enables.
  virtual bool reset_fault() = 0;
  virtual bool read_latest(WheelOdometry& out) = 0;
};

}  // namespace nearfar::hal
