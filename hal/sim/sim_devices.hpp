#pragma once
// The simulated devices as the firmware sees them: HAL implementations that read what the
// simulation published into lock-free slots. Internal to hal/sim.
#include <array>
#include <atomic>
#include <cstdint>
#include <string_view>

#include "hal/bumper.hpp"
#include "hal/drive_base.hpp"
#include "hal/latest_slot.hpp"
#include "hal/pose_source.hpp"
#include "hal/range_scanner.hpp"
#include "hal/stereo_camera.hpp"

namespace nearfar::sim {

enum DeviceId : int { kCamera = 0, kLaser, kDrive, kPose, kBumper, kDeviceCount };

// Everything that crosses between the simulation (producer) and the firmware (consumer).
struct SimShared {
  hal::LatestSlot<hal::StereoFrame> frames;
  hal::LatestSlot<hal::RangeScan> scans;
  hal::LatestSlot<hal::WheelOdometry> odometry;
  hal::LatestSlot<hal::PoseEstimate> poses;
  hal::LatestSlot<hal::BumperState> bumper;
  hal::LatestSlot<hal::WheelCommand> commands;
  // Per device: false while the device is unplugged (a `disconnect` fault).
  std::array<std::atomic<bool>, kDeviceCount> present{};
  std::array<std::atomic<std::uint64_t>, kDeviceCount> errors{};
  // Drive: state owned by the simulation; requests from the firmware.
  std::atomic<hal::DriveState> drive_state{hal::DriveState::disabled};
  std::atomic<std::uint32_t> drive_fault_code{0};
  std::atomic<bool> drive_fault_active{false};  // the cause persists (fault window)
  std::atomic<std::uint32_t> enable_req{0}, disable_req{0}, quick_stop_req{0}, reset_req{0};
  std::atomic<std::uint64_t> commands_ignored{0};
  StereoCalibration calibration;
  hal::ScannerMount laser_mount;
  hal::DriveLimits drive_limits;
};

// Lifecycle common to the simulated devices: the firmware's configure/activate, plus a fault
// latched while the device is unplugged and until recover() finds it present again.
class SimDevice {
 public:
  SimDevice(SimShared& shared, DeviceId id, std::string_view name)
      : shared_(shared), id_(id), name_(name) {}

 protected:
  bool do_configure();
  bool do_activate();
  void do_deactivate();
  bool do_recover();
  hal::DeviceStatus make_status() const;
  // True when reads may deliver data; latches the fault on an unplug.
  bool usable();

  SimShared& shared_;
  DeviceId id_;
  std::string_view name_;
  hal::Health health_ = hal::Health::unconfigured;
  bool latched_ = false;
};

#define NEARFAR_SIM_LIFECYCLE                 \
  std::string_view name() const override {    \
    return name_;                             \
  }                                           \
  bool configure() override {                 \
    return do_configure();                    \
  }                                           \
  bool activate() override {                  \
    return do_activate();                     \
  }                                           \
  void deactivate() override {                \
    do_deactivate();                          \
  }                                           \
  bool recover() override {                   \
    return do_recover();                      \
  }                                           \
  hal::DeviceStatus status() const override { \
    return make_status();                     \
  }

class SimCamera final : public hal::StereoCamera, SimDevice {
 public:
  explicit SimCamera(SimShared& s) : SimDevice(s, kCamera, "camera") {}
  NEARFAR_SIM_LIFECYCLE
  const StereoCalibration& calibration() const override { return shared_.calibration; }
  bool read_latest(hal::StereoFrame& out) override;
};

class SimLaser final : public hal::RangeScanner, SimDevice {
 public:
  explicit SimLaser(SimShared& s) : SimDevice(s, kLaser, "laser") {}
  NEARFAR_SIM_LIFECYCLE
  hal::ScannerMount mount() const override { return shared_.laser_mount; }
  bool read_latest(hal::RangeScan& out) override;
};

class SimPose final : public hal::PoseSource, SimDevice {
 public:
  explicit SimPose(SimShared& s) : SimDevice(s, kPose, "pose") {}
  NEARFAR_SIM_LIFECYCLE
  bool read_latest(hal::PoseEstimate& out) override;
};

class SimBumper final : public hal::Bumper, SimDevice {
 public:
  explicit SimBumper(SimShared& s) : SimDevice(s, kBumper, "bumper") {}
  NEARFAR_SIM_LIFECYCLE
  bool read_latest(hal::BumperState& out) override;
};

class SimDrive final : public hal::DriveBase, SimDevice {
 public:
  explicit SimDrive(SimShared& s) : SimDevice(s, kDrive, "drive") {}
  std::string_view name() const override { return name_; }
  bool configure() override { return do_configure(); }
  bool activate() override;
  void deactivate() override;
  bool recover() override;
  hal::DeviceStatus status() const override;
  hal::DriveLimits limits() const override { return shared_.drive_limits; }
  hal::DriveState drive_state() const override { return shared_.drive_state.load(); }
  void command(const hal::WheelCommand& cmd) override;
  void quick_stop() override { shared_.quick_stop_req.fetch_add(1); }
  bool reset_fault() override;
  bool read_latest(hal::WheelOdometry& out) override;
};

#undef NEARFAR_SIM_LIFECYCLE

}  // namespace nearfar::sim
