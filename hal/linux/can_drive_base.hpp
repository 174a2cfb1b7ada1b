#pragma once
// The two CiA 402 wheel drives as the HAL's DriveBase: drivers/can's Cia402Master over a
// Transport (SocketCAN on the robot, the simulator's in-process bus in --hal mixed), stepped by
// the device I/O thread (pump).
//
// The loop, the supervisor and the shell call the HAL side from their threads; what they ask
// for crosses to the I/O thread as counters and a seqlocked command, and what the master knows
// comes back as atomics, a seqlocked status and a latest-value odometry slot, so nobody waits.
// A quick stop is applied at the next pump (<= one I/O period, 1-5 ms) and then at once to both
// drives by the master.
//
// Command watchdog: a wheel command older than command_timeout_ns is replaced by zero speed
// (counted): a loop that stops commanding without stalling (the supervisor catches stalls) must
// not leave the robot driving on its last set-point.
//
// State mapping: master operational -> enabled; quick_stopped -> quick_stop; fault -> fault;
// idle / bringing up / disabled -> disabled. activate() brings the drives up (the whole
// CiA 402 bring-up the first time, re-enable after a quick stop or disable); reset_fault()
// runs the master's fault reset, whose outcome shows in drive_state() a few cycles later.
#include <atomic>
#include <cstdint>

#include "drivers/can/cia402_master.hpp"
#include "hal/drive_base.hpp"
#include "hal/latest_slot.hpp"
#include "hal/linux/odometry_pose.hpp"

namespace nearfar::linux_hal {

struct CanDriveParams {
  drivers::can::MasterConfig master;
  hal::DriveLimits limits;
  std::int64_t command_timeout_ns = 500'000'000;
};

class CanDriveBase final : public hal::DriveBase {
 public:
  // The transport must outlive this. Throws std::invalid_argument for a bad master config.
  CanDriveBase(drivers::can::Transport& bus, const CanDriveParams& params);

  // The I/O thread's iteration at now_ns: applies the requests and the newest command, steps
  // the master, publishes state and odometry. No heap allocation.
  void pump(std::int64_t now_ns);

  std::string_view name() const override { return "drive"; }
  bool configure() override { return true; }
  bool activate() override;
  void deactivate() override { disable_req_.fetch_add(1); }
  bool recover() override { return reset_fault(); }
  hal::DeviceStatus status() const override;
  hal::DriveLimits limits() const override { return params_.limits; }
  hal::DriveState drive_state() const override { return state_.load(std::memory_order_relaxed); }
  void command(const hal::WheelCommand& cmd) override;
  void quick_stop() override { quick_stop_req_.fetch_add(1); }
  bool reset_fault() override;
  bool read_latest(hal::WheelOdometry& out) override;

  // Also feeds every odometry sample to `pose` (dead reckoning for a robot without a pose
  // filter). Set before the I/O thread starts.
  void feed_pose(OdometryPose* pose) { pose_ = pose; }

  // The I/O thread's view (reports, the shell): not for other threads while pump() runs.
  const drivers::can::Cia402Master& master() const { return master_; }
  std::uint64_t commands_ignored() const { return ignored_.load(std::memory_order_relaxed); }
  std::uint64_t command_timeouts() const { return timeouts_; }

 private:
  void publish(std::int64_t now_ns);

  CanDriveParams params_;
  drivers::can::Cia402Master master_;
  std::atomic<std::uint32_t> enable_req_{0}, disable_req_{0}, quick_stop_req_{0}, reset_req_{0};
  std::uint32_t seen_enable_ = 0, seen_disable_ = 0, seen_quick_ = 0, seen_reset_ = 0;
  hal::Seqlock<hal::WheelCommand> command_;
  std::int64_t applied_stamp_ = -1;
  bool live_ = false;  // applied_stamp_'s command is the set-point in force
  std::uint64_t timeouts_ = 0;
  std::atomic<std::uint64_t> ignored_{0};
  std::atomic<hal::DriveState> state_{hal::DriveState::disabled};
  hal::Seqlock<hal::DeviceStatus> status_;
  hal::LatestSlot<hal::WheelOdometry> odometry_;
  OdometryPose* pose_ = nullptr;
  std::int64_t last_tpdo_ns_ = 0;
  std::uint64_t odo_seq_ = 0;
};

}  // namespace nearfar::linux_hal
