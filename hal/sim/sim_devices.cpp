#include "hal/sim/sim_devices.hpp"

namespace nearfar::sim {

bool SimDevice::do_configure() {
  if (!shared_.present[id_].load()) {
    latched_ = true;
    return false;
  }
  if (health_ == hal::Health::unconfigured) health_ = hal::Health::inactive;
  return true;
}

bool SimDevice::do_activate() {
  if (health_ == hal::Health::unconfigured && !do_configure()) return false;
  if (latched_ || !shared_.present[id_].load()) return false;
  health_ = hal::Health::active;
  return true;
}

void SimDevice::do_deactivate() {
  if (health_ == hal::Health::active) health_ = hal::Health::inactive;
}

bool SimDevice::do_recover() {
  if (!shared_.present[id_].load()) return false;
  latched_ = false;
  return true;
}

bool SimDevice::usable() {
  if (!shared_.present[id_].load(std::memory_order_relaxed)) latched_ = true;
  return health_ == hal::Health::active && !latched_;
}

hal::DeviceStatus SimDevice::make_status() const {
  hal::DeviceStatus s;
  s.errors = shared_.errors[id_].load(std::memory_order_relaxed);
  if (latched_ || !shared_.present[id_].load(std::memory_order_relaxed)) {
    s.health = hal::Health::fault;
    s.set_detail(shared_.present[id_].load() ? "was disconnected; recover() to resume"
                                             : "disconnected");
  } else {
    s.health = health_;
  }
  return s;
}

bool SimCamera::read_latest(hal::StereoFrame& out) {
  if (!usable() || !shared_.frames.fetch()) return false;
  const hal::StereoFrame& f = shared_.frames.read_buffer();
  f.left.copyTo(out.left);  // same size and type as prepare()d: no allocation
  f.right.copyTo(out.right);
  out.left_stamp_ns = f.left_stamp_ns;
  out.right_stamp_ns = f.right_stamp_ns;
  out.seq = f.seq;
  return true;
}

bool SimLaser::read_latest(hal::RangeScan& out) {
  if (!usable() || !shared_.scans.fetch()) return false;
  out = shared_.scans.read_buffer();
  return true;
}

bool SimPose::read_latest(hal::PoseEstimate& out) {
  if (!usable() || !shared_.poses.fetch()) return false;
  out = shared_.poses.read_buffer();
  return true;
}

bool SimBumper::read_latest(hal::BumperState& out) {
  if (!usable() || !shared_.bumper.fetch()) return false;
  out = shared_.bumper.read_buffer();
  return true;
}

bool SimDrive::activate() {
  if (!do_activate()) return false;
  if (shared_.drive_state.load() == hal::DriveState::fault) return false;
  shared_.enable_req.fetch_add(1);
  return true;
}

void SimDrive::deactivate() {
  shared_.disable_req.fetch_add(1);
  do_deactivate();
}

bool SimDrive::recover() {
  return do_recover() && reset_fault();
}

bool SimDrive::reset_fault() {
  if (shared_.drive_fault_active.load() || !shared_.present[kDrive].load()) return false;
  shared_.reset_req.fetch_add(1);
  return true;
}

hal::DeviceStatus SimDrive::status() const {
  hal::DeviceStatus s = make_status();
  if (shared_.drive_state.load() == hal::DriveState::fault) {
    s.health = hal::Health::fault;
    s.fault_code = shared_.drive_fault_code.load();
    s.set_detail(s.fault_code == 0x8130 ? "drive heartbeat lost" : "drive fault");
  }
  return s;
}

void SimDrive::command(const hal::WheelCommand& cmd) {
  if (!usable() ||
      shared_.drive_state.load(std::memory_order_relaxed) != hal::DriveState::enabled) {
    shared_.commands_ignored.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  shared_.commands.write_buffer() = cmd;
  shared_.commands.publish();
}

bool SimDrive::read_latest(hal::WheelOdometry& out) {
  if (!usable() || !shared_.odometry.fetch()) return false;
  out = shared_.odometry.read_buffer();
  return true;
}

}  // namespace nearfar::sim
