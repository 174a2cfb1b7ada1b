#pragma once
// A PoseSource from the wheel encoders alone (differential-drive dead reckoning), for a robot
// whose configuration names no GPS/IMU pose filter. It drifts without bound, like any odometry:
// the vehicle map does not care (it is made in the robot's frame), the global map and the goal
// do, so a route longer than a few hundred metres wants a real pose source.
//
// Fed on the drive's I/O thread (CanDriveBase calls feed() with every odometry sample it
// publishes); read by the loop through a latest-value slot. The reported sigma grows with the
// distance travelled (1% of it, a typical skid-steer figure) so consumers can weigh it.
#include <atomic>

#include "hal/drive_base.hpp"
#include "hal/latest_slot.hpp"
#include "hal/pose_source.hpp"

namespace nearfar::linux_hal {

class OdometryPose final : public hal::PoseSource {
 public:
  // Throws std::invalid_argument for a track <= 0.
  explicit OdometryPose(double track_m);

  // Integrates one odometry sample (the midpoint rule on the wheel travel since the last one).
  // No heap allocation.
  void feed(const hal::WheelOdometry& odo);

  std::string_view name() const override { return "pose"; }
  bool configure() override { return true; }
  bool activate() override;
  void deactivate() override { active_ = false; }
  bool recover() override { return true; }
  hal::DeviceStatus status() const override;
  bool read_latest(hal::PoseEstimate& out) override;

 private:
  double track_;
  bool have_last_ = false;
  double last_left_ = 0, last_right_ = 0, travelled_ = 0;
  Pose2 pose_;
  std::uint64_t seq_ = 0;
  hal::LatestSlot<hal::PoseEstimate> slot_;
  std::atomic<bool> active_{false}, fed_{false};
};

}  // namespace nearfar::linux_hal
