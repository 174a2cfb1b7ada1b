#include "hal/linux/can_drive_base.hpp"

#include <cmath>

namespace nearfar::linux_hal {

using drivers::can::MasterState;
using drivers::can::Side;

CanDriveBase::CanDriveBase(drivers::can::Transport& bus, const CanDriveParams& params)
    : params_(params), master_(bus, params.master) {
  hal::WheelCommand zero;
  zero.stamp_ns = -1;
  command_.store(zero);
  hal::DeviceStatus s;
  s.health = hal::Health::inactive;
  s.set_detail("idle");
  status_.store(s);
}

bool CanDriveBase::activate() {
  if (state_.load() == hal::DriveState::fault) return false;
  enable_req_.fetch_add(1);
  return true;
}

bool CanDriveBase::reset_fault() {
  if (state_.load() != hal::DriveState::fault) return false;
  reset_req_.fetch_add(1);
  return true;
}

void CanDriveBase::command(const hal::WheelCommand& cmd) {
  if (state_.load(std::memory_order_relaxed) != hal::DriveState::enabled)
    ignored_.fetch_add(1, std::memory_order_relaxed);
  command_.store(cmd);
}

void CanDriveBase::pump(std::int64_t now_ns) {
  // Requests in the order a drive controller takes them: stop requests win over enables.
  const std::uint32_t qs = quick_stop_req_.load(), dis = disable_req_.load();
  const std::uint32_t en = enable_req_.load(), rs = reset_req_.load();
  if (qs != seen_quick_) master_.quick_stop();
  if (dis != seen_disable_) master_.disable();
  if (rs != seen_reset_ && master_.state() == MasterState::fault) master_.reset_fault(now_ns);
  if (en != seen_enable_ && qs == seen_quick_ && dis == seen_disable_) {
    if (master_.state() == MasterState::idle)
      master_.start(now_ns);
    else if (master_.state() == MasterState::quick_stopped ||
             master_.state() == MasterState::disabled)
      master_.enable(now_ns);
  }
  seen_quick_ = qs;
  seen_disable_ = dis;
  seen_reset_ = rs;
  seen_enable_ = en;

  hal::WheelCommand cmd;
  if (command_.try_load(cmd)) {
    if (master_.state() != MasterState::operational) {
      // A command that came while the drives were not enabled was ignored; it must not act
      // when they are enabled again (found by test_can_drive_base).
      applied_stamp_ = cmd.stamp_ns;
      live_ = false;
    } else if (cmd.stamp_ns != applied_stamp_) {
      applied_stamp_ = cmd.stamp_ns;
      live_ = true;
      master_.command(cmd.left_mps, cmd.right_mps);
    } else if (live_ && now_ns - cmd.stamp_ns > params_.command_timeout_ns) {
      // The watchdog: the set-point in force is older than the timeout.
      ++timeouts_;
      live_ = false;
      master_.command(0.0, 0.0);
    }
  }
  master_.step(now_ns);
  publish(now_ns);
}

void CanDriveBase::publish(std::int64_t) {
  hal::DriveState st = hal::DriveState::disabled;
  switch (master_.state()) {
    case MasterState::operational:
      st = hal::DriveState::enabled;
      break;
    case MasterState::quick_stopped:
      st = hal::DriveState::quick_stop;
      break;
    case MasterState::fault:
      st = hal::DriveState::fault;
      break;
    default:
      break;
  }
  state_.store(st, std::memory_order_relaxed);

  hal::DeviceStatus s;
  const auto& ms = master_.stats();
  s.errors = ms.sdo_timeouts + ms.sdo_aborts + ms.heartbeat_losses + ms.emcys + ms.tx_queue_full +
             ms.bad_frames + ms.bus_offs;
  if (st == hal::DriveState::fault) {
    s.health = hal::Health::fault;
    s.fault_code = master_.fault_code();
    s.set_detail(master_.fault_detail());
  } else {
    s.health = st == hal::DriveState::disabled ? hal::Health::inactive : hal::Health::active;
    s.set_detail(to_string(master_.state()));
  }
  status_.store(s);

  if (master_.newest_tpdo_ns() != last_tpdo_ns_) {
    last_tpdo_ns_ = master_.newest_tpdo_ns();
    hal::WheelOdometry& o = odometry_.write_buffer();
    o.stamp_ns = last_tpdo_ns_;
    o.left_m = master_.travel_m(Side::left);
    o.right_m = master_.travel_m(Side::right);
    o.left_mps = master_.speed_mps(Side::left);
    o.right_mps = master_.speed_mps(Side::right);
    o.seq = ++odo_seq_;
    if (pose_) pose_->feed(o);
    odometry_.publish();
  }
}

hal::DeviceStatus CanDriveBase::status() const {
  hal::DeviceStatus s;
  if (!status_.try_load(s)) {
    s.health = hal::Health::fault;
    s.set_detail("status unreadable (writer busy)");
  }
  return s;
}

bool CanDriveBase::read_latest(hal::WheelOdometry& out) {
  if (!odometry_.fetch()) return false;
  out = odometry_.read_buffer();
  return true;
}

}  // namespace nearfar::linux_hal
