#pragma once
// CANopen (CiA 301) frames as the CiA 402 master and the drive emulator exchange them: NMT,
// heartbeat, expedited SDO, EMCY, SYNC and little-endian PDO packing. Pure: no I/O, no
// allocation. Device bytes never throw: every decoder checks the frame kind (no error, RTR or
// extended frames), the COB-ID range and the length before it reads a byte, and returns a
// CodecError. Encoders throw std::invalid_argument for bad caller arguments (a node id outside
// 1..127, an SDO size outside 1..4), which the callers validate once in their constructors.
//
// Only expedited SDO (<= 4 data bytes) is spoken: every object a wheel drive needs fits, and a
// segmented initiate decodes as CodecError::sdo_not_expedited (a server answers it with abort
// 0x05040001).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "drivers/can/can_frame.hpp"

namespace nearfar::drivers::can {

// ---- COB-IDs: the CiA 301 predefined connection set ----------------------------------------

constexpr std::uint32_t kCobNmt = 0x000, kCobSync = 0x080, kCobEmcy = 0x080, kCobTpdo1 = 0x180,
                        kCobRpdo1 = 0x200, kCobTpdo2 = 0x280, kCobRpdo2 = 0x300, kCobTpdo3 = 0x380,
                        kCobRpdo3 = 0x400, kCobTpdo4 = 0x480, kCobRpdo4 = 0x500,
                        kCobSdoResponse = 0x580, kCobSdoRequest = 0x600, kCobHeartbeat = 0x700;
constexpr bool is_node_id(unsigned id) noexcept {
  return id >= 1 && id <= 127;
}

// ---- CiA 301 communication objects the stack touches -----------------------------------------

constexpr std::uint16_t kObjDeviceType = 0x1000, kObjErrorRegister = 0x1001,
                        kObjConsumerHeartbeat = 0x1016, kObjProducerHeartbeat = 0x1017,
                        kObjIdentity = 0x1018, kObjRpdoComm = 0x1400, kObjRpdoMap = 0x1600,
                        kObjTpdoComm = 0x1800, kObjTpdoMap = 0x1A00;
constexpr std::uint32_t kPdoCobInvalid = 0x80000000u;  // COB-ID bit 31: the PDO does not exist
constexpr std::uint8_t kPdoSyncEvery = 1, kPdoEventDriven = 255;  // transmission types

// 0x1016 sub-entry: node id in bits 16..23, time in ms in bits 0..15.
constexpr std::uint32_t consumer_heartbeat_entry(std::uint8_t node_id, std::uint16_t ms) noexcept {
  return (std::uint32_t{node_id} << 16) | ms;
}

// ---- Errors ----------------------------------------------------------------------------------

enum class CodecError : std::uint8_t {
  none,
  not_data_frame,       // an error, RTR or extended frame where a data frame is due
  wrong_cob_id,         // not the COB-ID (range) of this message
  bad_length,           // DLC not what the message needs (or > 8)
  bad_node_id,          // an NMT node id above 127
  unknown_nmt_command,  //
  unknown_nmt_state,    // a heartbeat state other than 0x00/0x04/0x05/0x7F
  unknown_sdo_command,  // a command specifier this codec does not speak (segment, block)
  sdo_not_expedited,    // a segmented initiate
};
std::string_view to_string(CodecError error) noexcept;

template <class T>
struct Decoded {
  T value{};
  CodecError error = CodecError::none;
  bool ok() const noexcept { return error == CodecError::none; }
};

// ---- NMT -------------------------------------------------------------------------------------

enum class NmtCommand : std::uint8_t {
  start = 0x01,
  stop = 0x02,
  enter_pre_operational = 0x80,
  reset_node = 0x81,
  reset_communication = 0x82,
};
struct NmtMessage {
  NmtCommand command = NmtCommand::start;
  std::uint8_t node_id = 0;  // 0 = every node
};
// node_id 0 (all) or 1..127, else throws.
Frame encode_nmt(NmtCommand command, std::uint8_t node_id);
Decoded<NmtMessage> decode_nmt(const Frame& frame) noexcept;
std::string_view to_string(NmtCommand command) noexcept;

// ---- Heartbeat -------------------------------------------------------------------------------

enum class NmtState : std::uint8_t {
  boot_up = 0x00,
  stopped = 0x04,
  operational = 0x05,
  pre_operational = 0x7F,
};
struct Heartbeat {
  std::uint8_t node_id = 0;
  NmtState state = NmtState::boot_up;
  bool toggle = false;  // bit 7 (the node-guarding toggle; masked off the state)
};
Frame encode_heartbeat(std::uint8_t node_id, NmtState state);
Decoded<Heartbeat> decode_heartbeat(const Frame& frame) noexcept;
std::string_view to_string(NmtState state) noexcept;

// ---- SDO -------------------------------------------------------------------------------------

// CiA 301 abort codes. A typed value, not a closed set: any 32-bit code a device sends
// round-trips through static_cast.
enum class SdoAbortCode : std::uint32_t {
  none = 0,
  toggle_bit = 0x05030000,
  timeout = 0x05040000,
  bad_command = 0x05040001,
  out_of_memory = 0x05040005,
  unsupported_access = 0x06010000,
  write_only = 0x06010001,
  read_only = 0x06010002,
  no_object = 0x06020000,
  not_mappable = 0x06040041,
  pdo_too_long = 0x06040042,
  parameter_incompatible = 0x06040043,
  device_incompatible = 0x06040047,
  hardware_error = 0x06060000,
  length_mismatch = 0x06070010,
  length_too_long = 0x06070012,
  length_too_short = 0x06070013,
  no_subindex = 0x06090011,
  value_range = 0x06090030,
  value_too_high = 0x06090031,
  value_too_low = 0x06090032,
  max_below_min = 0x06090036,
  general = 0x08000000,
  cannot_store = 0x08000020,
  local_control = 0x08000021,
  device_state = 0x08000022,
  no_dictionary = 0x08000023,
};
// "SDO protocol timed out", "object does not exist", ...; "unknown abort code" otherwise.
std::string_view sdo_abort_name(SdoAbortCode code) noexcept;

enum class SdoCommand : std::uint8_t {
  download,  // request: write; response: the write's confirmation
  upload,    // request: read; response: the value
  abort,
};
enum class SdoDirection : std::uint8_t { to_server, to_client };  // 0x600+id, 0x580+id

struct SdoMessage {
  std::uint8_t node_id = 0;  // the server's
  SdoCommand command = SdoCommand::abort;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;  // download request / upload response data, zero-extended LE
  std::uint8_t size = 0;    // data bytes 1..4; 0 = not indicated (e=1, s=0: up to 4)
  SdoAbortCode abort = SdoAbortCode::none;
};

// node_id 1..127, size 1..4 (value must fit in size bytes), else throws.
Frame encode_sdo_download_request(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t value, std::uint8_t size);
Frame encode_sdo_upload_request(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub);
Frame encode_sdo_download_response(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub);
Frame encode_sdo_upload_response(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub,
                                 std::uint32_t value, std::uint8_t size);
Frame encode_sdo_abort(std::uint8_t node_id, SdoDirection direction, std::uint16_t index,
                       std::uint8_t sub, SdoAbortCode code);
// Client-to-server frames (0x601..0x67F, DLC 8): download requests, upload requests, aborts.
Decoded<SdoMessage> decode_sdo_request(const Frame& frame) noexcept;
// Server-to-client frames (0x581..0x5FF, DLC 8): download/upload responses, aborts.
Decoded<SdoMessage> decode_sdo_response(const Frame& frame) noexcept;

// ---- EMCY ------------------------------------------------------------------------------------

namespace emcy {
constexpr std::uint16_t kErrorReset = 0x0000, kGeneric = 0x1000, kOverCurrent = 0x2310,
                        kShortCircuit = 0x2320, kOverVoltage = 0x3210, kUnderVoltage = 0x3220,
                        kOverTemperature = 0x4310, kDeviceHardware = 0x5000, kSoftware = 0x6100,
                        kMotorBlocked = 0x7121, kSensor = 0x7300, kCommunication = 0x8100,
                        kCanOverrun = 0x8110, kCanPassive = 0x8120, kHeartbeat = 0x8130,
                        kBusOffRecovered = 0x8140, kPdoLength = 0x8210, kPdoTooLong = 0x8220,
                        kFollowingError = 0x8611, kExternal = 0x9000, kVendor = 0xFF00;
// 0x1001 error register bits.
constexpr std::uint8_t kRegGeneric = 0x01, kRegCurrent = 0x02, kRegVoltage = 0x04,
                       kRegTemperature = 0x08, kRegCommunication = 0x10, kRegProfile = 0x20,
                       kRegVendor = 0x80;
}  // namespace emcy

struct Emcy {
  std::uint8_t node_id = 0;
  std::uint16_t code = 0;
  std::uint8_t error_register = 0;
  std::array<std::uint8_t, 5> vendor{};
};
Frame encode_emcy(const Emcy& emcy);  // node_id 1..127 else throws
// 0x081..0x0FF, DLC 8.
Decoded<Emcy> decode_emcy(const Frame& frame) noexcept;
// The exact name of a common code ("over-current", "heartbeat or life guard error"), else the
// name of its class ("current (class 0x2xxx)", "device specific (vendor)").
std::string_view emcy_code_name(std::uint16_t code) noexcept;

// ---- SYNC ------------------------------------------------------------------------------------

struct Sync {
  bool has_counter = false;
  std::uint8_t counter = 0;
};
Frame encode_sync() noexcept;
Frame encode_sync(std::uint8_t counter) noexcept;
Decoded<Sync> decode_sync(const Frame& frame) noexcept;  // 0x080, DLC 0 or 1

// ---- PDO -------------------------------------------------------------------------------------

// A mapping entry (0x1600+/0x1A00+ sub 1..8): index << 16 | subindex << 8 | bit length.
struct PdoMapEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;
};
constexpr std::uint32_t pdo_map_entry(std::uint16_t index, std::uint8_t sub,
                                      std::uint8_t bits) noexcept {
  return (std::uint32_t{index} << 16) | (std::uint32_t{sub} << 8) | bits;
}
constexpr PdoMapEntry decode_pdo_map_entry(std::uint32_t entry) noexcept {
  return {static_cast<std::uint16_t>(entry >> 16), static_cast<std::uint8_t>(entry >> 8),
          static_cast<std::uint8_t>(entry)};
}

// Little-endian field access in a frame's payload. pack_le writes bytes 1..4 at offset and
// grows frame.len to cover them; unpack_le reads only within frame.len. Both return false
// (and do nothing) if the field does not fit.
bool pack_le(Frame& frame, std::size_t offset, std::uint32_t value, std::size_t bytes) noexcept;
bool unpack_le(const Frame& frame, std::size_t offset, std::size_t bytes,
               std::uint32_t& out) noexcept;

// The three PDOs the CiA 402 master maps (see cia402_master.hpp). Decoders accept a PDO
// longer than its mapping (CiA 301 lets a receiver ignore the tail) and reject a shorter one.
struct DriveCommandPdo {  // RPDO1: controlword 0x6040 (u16) + target velocity 0x60FF (i32)
  std::uint16_t controlword = 0;
  std::int32_t target_velocity = 0;
};
struct DriveStatusPdo {  // TPDO1: statusword 0x6041 (u16) + velocity actual 0x606C (i32)
  std::uint16_t statusword = 0;
  std::int32_t velocity_actual = 0;
};
struct DrivePositionPdo {  // TPDO2: position actual 0x6064 (i32)
  std::int32_t position_actual = 0;
};
Frame encode_drive_command(std::uint8_t node_id, const DriveCommandPdo& pdo);
Decoded<DriveCommandPdo> decode_drive_command(const Frame& frame, std::uint8_t node_id) noexcept;
Frame encode_drive_status(std::uint8_t node_id, const DriveStatusPdo& pdo);
Decoded<DriveStatusPdo> decode_drive_status(const Frame& frame, std::uint8_t node_id) noexcept;
Frame encode_drive_position(std::uint8_t node_id, const DrivePositionPdo& pdo);
Decoded<DrivePositionPdo> decode_drive_position(const Frame& frame, std::uint8_t node_id) noexcept;

}  // namespace nearfar::drivers::can
