#pragma once
// --hal mixed: the robot's real device drivers (hal/linux: the SCIP 2.0 Hokuyo driver on a
// serial port, the CiA 402 master on a CAN transport) against the simulator's emulators of
// those devices (a URG-04LX on a pty, two drives on an in-process CAN bus), with the simulator
// providing the world, the camera, the pose and the bumper. This is the host test of the
// driver stack under the whole firmware: the bytes on the pty and the frames on the bus are the
// ones the real robot carries.
//
// Pumping: in lockstep the drivers are stepped from the simulation's stepping (every physics
// step, on the simulated clock), so that timeouts and heartbeats run on simulated time and a
// run stays reproducible up to the pty's delivery of bytes (a few ms); with --realtime they get
// their own "devio" threads on the monotonic clock, as on the robot.
//
// Every change of a device's health is kept with its time (fixed storage, no allocation) for
// the run report; the CAN traffic is logged in candump -L format when a log path is given, with
// wall-clock stamps as candump writes them (the run's clock plus the wall-clock time at start),
// so that can-utils and Wireshark line it up with other logs.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "drivers/can/candump_log.hpp"
#include "drivers/can/inproc_bus.hpp"
#include "firmware/fast_drive.hpp"
#include "firmware/robot_config.hpp"
#include "hal/latest_slot.hpp"
#include "hal/linux/can_drive_base.hpp"
#include "hal/linux/urg_scanner.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

// The simulator's side of --hal mixed: which devices go on the wire, with the config's ids.
sim::WireParams mixed_wire_params(const RobotConfig& config);

// The drivers' configurations from the robot config (shared with --hal linux).
linux_hal::UrgScannerParams urg_scanner_params(const RobotConfig& config, const std::string& path);
linux_hal::CanDriveParams can_drive_params(const RobotConfig& config);

// One line of the drivers' counters each, for run reports (--hal mixed and linux).
std::string laser_report(const linux_hal::UrgScanner& laser);
std::string drive_report(const linux_hal::CanDriveBase& drive);

// The same lines for the shell's `sensors`, while the drivers run: each device's I/O thread
// (the only one that may read its driver's counters) formats its line into a fixed buffer, at
// most every 200 ms, without allocating; the shell's thread reads them through seqlocks.
class DriverCounters {
 public:
  void publish(const linux_hal::UrgScanner& laser, std::int64_t now_ns);
  void publish(const linux_hal::CanDriveBase& drive, std::int64_t now_ns);
  std::string text() const;  // any thread

 private:
  struct Line {
    std::array<char, 320> text{};
  };
  hal::Seqlock<Line> laser_, drive_;
  std::int64_t next_laser_ns_ = 0, next_drive_ns_ = 0;  // each touched by its own thread only
};

class MixedDevices {
 public:
  // `robot` must have been made with mixed_wire_params(). `can_log`: "" or a candump log path.
  // Throws std::runtime_error naming what cannot be set up (the log file, a missing emulator).
  MixedDevices(sim::SimRobot& robot, const RobotConfig& config, const std::string& can_log);
  ~MixedDevices();
  MixedDevices(const MixedDevices&) = delete;
  MixedDevices& operator=(const MixedDevices&) = delete;

  DeviceOverrides overrides() {
    return {laser_.get(), drive_.get(), [this] { return counters_.text(); }};
  }
  // Lockstep: registers the pumps with the simulation; realtime: starts the devio threads.
  void start();
  void stop();
  // For the run report: health changes ("12.350 s laser: fault (disconnected ...)") and the
  // drivers' counters. Call after stop().
  void report_into(std::vector<std::string>& events) const;

  const linux_hal::UrgScanner& laser() const { return *laser_; }
  const linux_hal::CanDriveBase& drive() const { return *drive_; }

 private:
  struct Change {
    std::int64_t t_ns = 0;
    hal::DeviceStatus status;
  };
  // One writer per device (its pump), read after stop().
  struct History {
    hal::Health last = hal::Health::unconfigured;
    std::array<Change, 32> changes{};
    std::size_t count = 0;
  };
  void pump_laser(int wait_ms);
  void pump_drive(std::int64_t now_ns);
  static void watch(History& h, const hal::DeviceStatus& s, std::int64_t now_ns);
  void drain_log();

  sim::SimRobot& robot_;
  std::atomic<std::int64_t> now_{0};  // lockstep: the simulated time of the pumps
  std::function<std::int64_t()> clock_;
  std::unique_ptr<linux_hal::UrgScanner> laser_;
  std::unique_ptr<linux_hal::CanDriveBase> drive_;
  drivers::can::InprocBus::Endpoint* tap_ = nullptr;
  std::unique_ptr<drivers::can::LogWriter> log_;
  std::string iface_;
  int log_fd_ = -1;
  std::int64_t log_epoch_ns_ = 0;   // wall clock - the run's clock
  std::array<History, 2> history_;  // laser, drive
  DriverCounters counters_;
  std::atomic<bool> running_{false};
  std::thread laser_io_, can_io_, logger_;
};

}  // namespace nearfar::firmware
