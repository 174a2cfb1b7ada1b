#pragma once
// The simulated drive base "on the wire": two CiA 402 drive emulators on an in-process CAN bus,
// for the firmware's real CANopen master (--hal mixed). Each emulator runs the drive's NMT and
// power state machines and its profile-velocity ramp; the simulator's wheels then turn at the
// emulators' velocity actual, so what the robot does is what the drives did with the master's
// commands, faults and quick stops included.
//
// The fault schedule acts on the wire: `drive:fault` makes the left drive report over-current
// (EMCY 0x2310, fault state) while the fault lasts; `drive:disconnect` silences it (no heartbeat,
// no PDOs: a cut cable). Clearing either leaves the drive in fault until the master's fault
// reset, as a real drive does.
//
// Known difference from a real drive base: the emulators' encoders count motor turns, so when
// the simulated robot is blocked by an obstacle the wheel odometry keeps counting while the
// robot stands (a wheel spinning in place); the pure simulator's odometry stops instead.
#include <cstdint>

#include "drivers/can/cia402_drive_emulator.hpp"
#include "drivers/can/inproc_bus.hpp"

namespace nearfar::sim {

struct WireDriveParams {
  int left_node_id = 2, right_node_id = 3;
  bool right_inverted = true;
  double counts_per_m = 20000;
};

class WireDrive {
 public:
  // Throws std::invalid_argument for node ids outside 1..127 or equal, or counts_per_m <= 0.
  explicit WireDrive(const WireDriveParams& params);

  drivers::can::InprocBus& bus() { return bus_; }
  // Once per physics step: fault edges, then both emulators. The bus stamps frames with t_ns.
  void step(std::int64_t t_ns, bool fault, bool disconnected);
  // Wheel surface speeds the drives turn at, + forward.
  double left_mps() const;
  double right_mps() const;
  const drivers::can::DriveEmulator& left() const { return left_; }
  const drivers::can::DriveEmulator& right() const { return right_; }

 private:
  WireDriveParams params_;
  std::int64_t t_ns_ = 0;
  drivers::can::InprocBus bus_;
  drivers::can::DriveEmulator left_, right_;
  bool faulted_ = false, silenced_ = false;
};

}  // namespace nearfar::sim
