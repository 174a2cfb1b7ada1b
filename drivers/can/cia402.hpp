#pragma once
// CiA 402 (drives and motion control) vocabulary shared by the master and the drive emulator:
// objects, controlword commands, statusword bits and the power state machine's states decoded
// from the statusword by the masks of CiA 402 (0x4F for the states whose quick-stop bit is
// irrelevant, 0x6F for the others). Object numbers checked against Beckhoff, Roboteq,
// TR-Electronic and Novanta manuals: 0x606C velocity actual (INT32), 0x6083/0x6084 profile
// acceleration/deceleration (UNSIGNED32), 0x6085 quick-stop deceleration, 0x6042/0x6044 vl
// target/actual (INT16).
#include <cstdint>
#include <string_view>

namespace nearfar::drivers::can {

// ---- Objects ----
constexpr std::uint16_t kObjErrorCode = 0x603F, kObjControlword = 0x6040, kObjStatusword = 0x6041,
                        kObjVlTargetVelocity = 0x6042, kObjVlVelocityActual = 0x6044,
                        kObjQuickStopOption = 0x605A, kObjModesOfOperation = 0x6060,
                        kObjModesDisplay = 0x6061, kObjPositionActual = 0x6064,
                        kObjVelocityActual = 0x606C, kObjProfileAcceleration = 0x6083,
                        kObjProfileDeceleration = 0x6084, kObjQuickStopDeceleration = 0x6085,
                        kObjTargetVelocity = 0x60FF, kObjSupportedModes = 0x6502;
// Low 16 bits of 0x1000 for a CiA 402 device.
constexpr std::uint32_t kDeviceProfile402 = 402;

enum class OperationMode : std::int8_t {
  none = 0,
  profile_position = 1,
  velocity = 2,
  profile_velocity = 3,
  homing = 6,
  cyclic_sync_position = 8,
  cyclic_sync_velocity = 9,
  cyclic_sync_torque = 10,
};

// ---- Controlword 0x6040 ----
namespace cw {
constexpr std::uint16_t kSwitchOn = 1u << 0, kEnableVoltage = 1u << 1,
                        kQuickStop = 1u << 2,  // active low
    kEnableOperation = 1u << 3, kFaultReset = 1u << 7, kHalt = 1u << 8;
// The commands as the master sends them (fault reset: a rising edge of bit 7).
constexpr std::uint16_t kShutdown = 0x0006, kSwitchOnCmd = 0x0007, kEnableOperationCmd = 0x000F,
                        kDisableVoltage = 0x0000, kQuickStopCmd = 0x0002,
                        kDisableOperation = 0x0007, kFaultResetCmd = 0x0080;
}  // namespace cw

// A controlword as a drive reads it (bit 7 apart: the caller watches its edge). "Switch on" and
// "disable operation" share one bit pattern; the state it arrives in tells them apart.
enum class ControlCommand : std::uint8_t {
  shutdown,          // x110 (bits 2,1,0)
  switch_on,         // 0111, also disable operation
  enable_operation,  // 1111
  disable_voltage,   // xx0x
  quick_stop,        // x01x
};
constexpr ControlCommand decode_controlword(std::uint16_t word) noexcept {
  if ((word & 0x02) == 0) return ControlCommand::disable_voltage;
  if ((word & 0x06) == 0x02) return ControlCommand::quick_stop;
  if ((word & 0x07) == 0x06) return ControlCommand::shutdown;
  if ((word & 0x0F) == 0x07) return ControlCommand::switch_on;
  return ControlCommand::enable_operation;  // 1111
}

// ---- Statusword 0x6041 ----
namespace sw {
constexpr std::uint16_t kReadyToSwitchOn = 1u << 0, kSwitchedOn = 1u << 1,
                        kOperationEnabled = 1u << 2, kFault = 1u << 3, kVoltageEnabled = 1u << 4,
                        kQuickStop = 1u << 5, kSwitchOnDisabled = 1u << 6, kWarning = 1u << 7,
                        kRemote = 1u << 9, kTargetReached = 1u << 10, kInternalLimit = 1u << 11;
}  // namespace sw

enum class DriveState : std::uint8_t {
  not_ready_to_switch_on,
  switch_on_disabled,
  ready_to_switch_on,
  switched_on,
  operation_enabled,
  quick_stop_active,
  fault_reaction_active,
  fault,
  unknown,  // a bit pattern no state has
};

constexpr DriveState decode_drive_state(std::uint16_t word) noexcept {
  switch (word & 0x4F) {
    case 0x00:
      return DriveState::not_ready_to_switch_on;
    case 0x40:
      return DriveState::switch_on_disabled;
    case 0x0F:
      return DriveState::fault_reaction_active;
    case 0x08:
      return DriveState::fault;
  }
  switch (word & 0x6F) {
    case 0x21:
      return DriveState::ready_to_switch_on;
    case 0x23:
      return DriveState::switched_on;
    case 0x27:
      return DriveState::operation_enabled;
    case 0x07:
      return DriveState::quick_stop_active;
  }
  return DriveState::unknown;
}

// The state bits of a statusword in `state` (what decode_drive_state reads back).
constexpr std::uint16_t state_bits(DriveState state) noexcept {
  switch (state) {
    case DriveState::not_ready_to_switch_on:
      return 0x0000;
    case DriveState::switch_on_disabled:
      return 0x0040;
    case DriveState::ready_to_switch_on:
      return 0x0021;
    case DriveState::switched_on:
      return 0x0023;
    case DriveState::operation_enabled:
      return 0x0027;
    case DriveState::quick_stop_active:
      return 0x0007;
    case DriveState::fault_reaction_active:
      return 0x000F;
    case DriveState::fault:
      return 0x0008;
    case DriveState::unknown:
      return 0x0000;
  }
  return 0;
}

constexpr bool is_fault(DriveState s) noexcept {
  return s == DriveState::fault || s == DriveState::fault_reaction_active;
}

constexpr std::string_view to_string(DriveState state) noexcept {
  switch (state) {
    case DriveState::not_ready_to_switch_on:
      return "not ready to switch on";
    case DriveState::switch_on_disabled:
      return "switch on disabled";
    case DriveState::ready_to_switch_on:
      return "ready to switch on";
    case DriveState::switched_on:
      return "switched on";
    case DriveState::operation_enabled:
      return "operation enabled";
    case DriveState::quick_stop_active:
      return "quick stop active";
    case DriveState::fault_reaction_active:
      return "fault reaction active";
    case DriveState::fault:
      return "fault";
    case DriveState::unknown:
      return "unknown";
  }
  return "?";
}

}  // namespace nearfar::drivers::can
