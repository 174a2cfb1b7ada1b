#include "hal/linux/odometry_pose.hpp"

#include <cmath>
#include <stdexcept>

namespace nearfar::linux_hal {

OdometryPose::OdometryPose(double track_m) : track_(track_m) {
  if (!(track_m > 0)) throw std::invalid_argument("drive.track_m: must be > 0 for odometry");
}

void OdometryPose::feed(const hal::WheelOdometry& odo) {
  if (!have_last_) {
    have_last_ = true;
  } else {
    const double dl = odo.left_m - last_left_, dr = odo.right_m - last_right_;
    const double ds = 0.5 * (dl + dr), dyaw = (dr - dl) / track_;
    const double mid = pose_.yaw + 0.5 * dyaw;
    pose_.x += ds * std::cos(mid);
    pose_.y += ds * std::sin(mid);
    pose_.yaw = wrap_angle(pose_.yaw + dyaw);
    travelled_ += std::abs(ds);
  }
  last_left_ = odo.left_m;
  last_right_ = odo.right_m;
  hal::PoseEstimate& e = slot_.write_buffer();
  e.stamp_ns = odo.stamp_ns;
  e.pose = pose_;
  e.sigma_xy_m = 0.01 * travelled_;
  e.sigma_yaw_rad = 0.01 * travelled_ / track_;
  e.seq = ++seq_;
  slot_.publish();
  fed_.store(true, std::memory_order_relaxed);
}

bool OdometryPose::activate() {
  active_ = true;
  return true;
}

hal::DeviceStatus OdometryPose::status() const {
  hal::DeviceStatus s;
  s.health = !active_.load() ? hal::Health::inactive : hal::Health::active;
  s.set_detail(fed_.load() ? "wheel odometry" : "wheel odometry: no sample yet");
  return s;
}

bool OdometryPose::read_latest(hal::PoseEstimate& out) {
  if (!active_.load(std::memory_order_relaxed) || !slot_.fetch()) return false;
  out = slot_.read_buffer();
  return true;
}

}  // namespace nearfar::linux_hal
