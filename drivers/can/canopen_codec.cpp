#include "drivers/can/canopen_codec.hpp"

#include <stdexcept>
#include <string>

namespace nearfar::drivers::can {

namespace {

void check_node(std::uint8_t node_id, const char* what) {
  if (!is_node_id(node_id))
    throw std::invalid_argument(std::string(what) + ": node_id must be 1..127");
}

Frame data_frame(std::uint32_t id, std::uint8_t len) {
  Frame f;
  f.id = id;
  f.len = len;
  return f;
}

// Kind and DLC bound first: a fuzzed Frame may claim len 255 with only 8 bytes of data.
CodecError check_data_frame(const Frame& f) {
  if (f.error || f.rtr || f.extended) return CodecError::not_data_frame;
  if (f.len > 8) return CodecError::bad_length;
  return CodecError::none;
}

std::uint32_t le(const Frame& f, std::size_t offset, std::size_t bytes) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < bytes; ++i) v |= std::uint32_t{f.data[offset + i]} << (8 * i);
  return v;
}

void put(Frame& f, std::size_t offset, std::uint32_t value, std::size_t bytes) {
  for (std::size_t i = 0; i < bytes; ++i)
    f.data[offset + i] = static_cast<std::uint8_t>(value >> (8 * i));
}

Frame sdo_frame(std::uint32_t cob, std::uint8_t command, std::uint16_t index, std::uint8_t sub) {
  Frame f = data_frame(cob, 8);
  f.data[0] = command;
  put(f, 1, index, 2);
  f.data[3] = sub;
  return f;
}

// n = number of bytes that do not hold data (bits 2-3), e = expedited, s = size indicated.
std::uint8_t expedited_command(std::uint8_t base, std::uint8_t size) {
  return static_cast<std::uint8_t>(base | ((4 - size) << 2) | 0x02 | 0x01);
}

void check_size(std::uint32_t value, std::uint8_t size, const char* what) {
  if (size < 1 || size > 4) throw std::invalid_argument(std::string(what) + ": size must be 1..4");
  if (size < 4 && (value >> (8 * size)) != 0)
    throw std::invalid_argument(std::string(what) + ": value must fit in size bytes");
}

// Data and size of an expedited initiate; false for a segmented one.
bool expedited_data(const Frame& f, SdoMessage& m) {
  const std::uint8_t cmd = f.data[0];
  if ((cmd & 0x02) == 0) return false;
  m.size = (cmd & 0x01) ? static_cast<std::uint8_t>(4 - ((cmd >> 2) & 0x03)) : 0;
  m.value = le(f, 4, m.size ? m.size : 4);
  return true;
}

Decoded<SdoMessage> decode_sdo(const Frame& f, std::uint32_t base, bool request) {
  Decoded<SdoMessage> out;
  if ((out.error = check_data_frame(f)) != CodecError::none) return out;
  if (f.id <= base || f.id > base + 127) {
    out.error = CodecError::wrong_cob_id;
    return out;
  }
  if (f.len != 8) {
    out.error = CodecError::bad_length;
    return out;
  }
  SdoMessage& m = out.value;
  m.node_id = static_cast<std::uint8_t>(f.id - base);
  m.index = static_cast<std::uint16_t>(le(f, 1, 2));
  m.subindex = f.data[3];
  const std::uint8_t cs = f.data[0] >> 5;
  if (cs == 4) {
    m.command = SdoCommand::abort;
    m.abort = static_cast<SdoAbortCode>(le(f, 4, 4));
  } else if (request && cs == 1) {
    m.command = SdoCommand::download;
    if (!expedited_data(f, m)) out.error = CodecError::sdo_not_expedited;
  } else if (request && cs == 2) {
    m.command = SdoCommand::upload;
  } else if (!request && cs == 3) {
    m.command = SdoCommand::download;
  } else if (!request && cs == 2) {
    m.command = SdoCommand::upload;
    if (!expedited_data(f, m)) out.error = CodecError::sdo_not_expedited;
  } else {
    out.error = CodecError::unknown_sdo_command;
  }
  return out;
}

template <class T>
Decoded<T> pdo_header(const Frame& f, std::uint32_t cob, std::uint8_t min_len) {
  Decoded<T> out;
  if ((out.error = check_data_frame(f)) != CodecError::none) return out;
  if (f.id != cob) {
    out.error = CodecError::wrong_cob_id;
  } else if (f.len < min_len) {
    out.error = CodecError::bad_length;
  }
  return out;
}

}  // namespace

std::string_view to_string(CodecError error) noexcept {
  switch (error) {
    case CodecError::none:
      return "none";
    case CodecError::not_data_frame:
      return "not a data frame";
    case CodecError::wrong_cob_id:
      return "wrong COB-ID";
    case CodecError::bad_length:
      return "bad length";
    case CodecError::bad_node_id:
      return "bad node id";
    case CodecError::unknown_nmt_command:
      return "unknown NMT command";
    case CodecError::unknown_nmt_state:
      return "unknown NMT state";
    case CodecError::unknown_sdo_command:
      return "unknown SDO command";
    case CodecError::sdo_not_expedited:
      return "SDO not expedited";
  }
  return "?";
}

// ---- NMT ----

Frame encode_nmt(NmtCommand command, std::uint8_t node_id) {
  if (node_id > 127) throw std::invalid_argument("encode_nmt: node_id must be 0 (all) or 1..127");
  Frame f = data_frame(kCobNmt, 2);
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node_id;
  return f;
}

Decoded<NmtMessage> decode_nmt(const Frame& f) noexcept {
  Decoded<NmtMessage> out;
  if ((out.error = check_data_frame(f)) != CodecError::none) return out;
  if (f.id != kCobNmt) {
    out.error = CodecError::wrong_cob_id;
    return out;
  }
  if (f.len != 2) {
    out.error = CodecError::bad_length;
    return out;
  }
  if (f.data[1] > 127) {
    out.error = CodecError::bad_node_id;
    return out;
  }
  switch (f.data[0]) {
    case 0x01:
    case 0x02:
    case 0x80:
    case 0x81:
    case 0x82:
      out.value.command = static_cast<NmtCommand>(f.data[0]);
      break;
    default:
      out.error = CodecError::unknown_nmt_command;
      return out;
  }
  out.value.node_id = f.data[1];
  return out;
}

std::string_view to_string(NmtCommand command) noexcept {
  switch (command) {
    case NmtCommand::start:
      return "start";
    case NmtCommand::stop:
      return "stop";
    case NmtCommand::enter_pre_operational:
      return "enter pre-operational";
    case NmtCommand::reset_node:
      return "reset node";
    case NmtCommand::reset_communication:
      return "reset communication";
  }
  return "?";
}

// ---- Heartbeat ----

Frame encode_heartbeat(std::uint8_t node_id, NmtState state) {
  check_node(node_id, "encode_heartbeat");
  Frame f = data_frame(kCobHeartbeat + node_id, 1);
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

Decoded<Heartbeat> decode_heartbeat(const Frame& f) noexcept {
  Decoded<Heartbeat> out;
  if ((out.error = check_data_frame(f)) != CodecError::none) return out;
  if (f.id <= kCobHeartbeat || f.id > kCobHeartbeat + 127) {
    out.error = CodecError::wrong_cob_id;
    return out;
  }
  if (f.len != 1) {
    out.error = CodecError::bad_length;
    return out;
  }
  out.value.node_id = static_cast<std::uint8_t>(f.id - kCobHeartbeat);
  out.value.toggle = (f.data[0] & 0x80) != 0;
  const std::uint8_t s = f.data[0] & 0x7F;
  switch (s) {
    case 0x00:
    case 0x04:
    case 0x05:
    case 0x7F:
      out.value.state = static_cast<NmtState>(s);
      break;
    default:
      out.error = CodecError::unknown_nmt_state;
  }
  return out;
}

std::string_view to_string(NmtState state) noexcept {
  switch (state) {
    case NmtState::boot_up:
      return "boot-up";
    case NmtState::stopped:
      return "stopped";
    case NmtState::operational:
      return "operational";
    case NmtState::pre_operational:
      return "pre-operational";
  }
  return "?";
}

// ---- SDO ----

std::string_view sdo_abort_name(SdoAbortCode code) noexcept {
  switch (code) {
    case SdoAbortCode::none:
      return "no abort";
    case SdoAbortCode::toggle_bit:
      return "toggle bit not alternated";
    case SdoAbortCode::timeout:
      return "SDO protocol timed out";
    case SdoAbortCode::bad_command:
      return "client/server command specifier not valid or unknown";
    case SdoAbortCode::out_of_memory:
      return "out of memory";
    case SdoAbortCode::unsupported_access:
      return "unsupported access to an object";
    case SdoAbortCode::write_only:
      return "attempt to read a write only object";
    case SdoAbortCode::read_only:
      return "attempt to write a read only object";
    case SdoAbortCode::no_object:
      return "object does not exist";
    case SdoAbortCode::not_mappable:
      return "object cannot be mapped to the PDO";
    case SdoAbortCode::pdo_too_long:
      return "mapped objects would exceed the PDO length";
    case SdoAbortCode::parameter_incompatible:
      return "general parameter incompatibility";
    case SdoAbortCode::device_incompatible:
      return "general internal incompatibility in the device";
    case SdoAbortCode::hardware_error:
      return "access failed due to a hardware error";
    case SdoAbortCode::length_mismatch:
      return "data type does not match, length does not match";
    case SdoAbortCode::length_too_long:
      return "data type does not match, length too high";
    case SdoAbortCode::length_too_short:
      return "data type does not match, length too low";
    case SdoAbortCode::no_subindex:
      return "sub-index does not exist";
    case SdoAbortCode::value_range:
      return "value range exceeded";
    case SdoAbortCode::value_too_high:
      return "value of parameter written too high";
    case SdoAbortCode::value_too_low:
      return "value of parameter written too low";
    case SdoAbortCode::max_below_min:
      return "maximum value is less than minimum value";
    case SdoAbortCode::general:
      return "general error";
    case SdoAbortCode::cannot_store:
      return "data cannot be transferred or stored";
    case SdoAbortCode::local_control:
      return "data cannot be transferred or stored because of local control";
    case SdoAbortCode::device_state:
      return "data cannot be transferred because of the present device state";
    case SdoAbortCode::no_dictionary:
      return "object dictionary not present";
  }
  return "unknown abort code";
}

Frame encode_sdo_download_request(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t value, std::uint8_t size) {
  check_node(node_id, "encode_sdo_download_request");
  check_size(value, size, "encode_sdo_download_request");
  Frame f = sdo_frame(kCobSdoRequest + node_id, expedited_command(0x20, size), index, sub);
  put(f, 4, value, size);
  return f;
}

Frame encode_sdo_upload_request(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub) {
  check_node(node_id, "encode_sdo_upload_request");
  return sdo_frame(kCobSdoRequest + node_id, 0x40, index, sub);
}

Frame encode_sdo_download_response(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub) {
  check_node(node_id, "encode_sdo_download_response");
  return sdo_frame(kCobSdoResponse + node_id, 0x60, index, sub);
}

Frame encode_sdo_upload_response(std::uint8_t node_id, std::uint16_t index, std::uint8_t sub,
                                 std::uint32_t value, std::uint8_t size) {
  check_node(node_id, "encode_sdo_upload_response");
  check_size(value, size, "encode_sdo_upload_response");
  Frame f = sdo_frame(kCobSdoResponse + node_id, expedited_command(0x40, size), index, sub);
  put(f, 4, value, size);
  return f;
}

Frame encode_sdo_abort(std::uint8_t node_id, SdoDirection direction, std::uint16_t index,
                       std::uint8_t sub, SdoAbortCode code) {
  check_node(node_id, "encode_sdo_abort");
  const std::uint32_t base =
      direction == SdoDirection::to_server ? kCobSdoRequest : kCobSdoResponse;
  Frame f = sdo_frame(base + node_id, 0x80, index, sub);
  put(f, 4, static_cast<std::uint32_t>(code), 4);
  return f;
}

Decoded<SdoMessage> decode_sdo_request(const Frame& f) noexcept {
  return decode_sdo(f, kCobSdoRequest, true);
}

Decoded<SdoMessage> decode_sdo_response(const Frame& f) noexcept {
  return decode_sdo(f, kCobSdoResponse, false);
}

// ---- EMCY ----

Frame encode_emcy(const Emcy& e) {
  check_node(e.node_id, "encode_emcy");
  Frame f = data_frame(kCobEmcy + e.node_id, 8);
  put(f, 0, e.code, 2);
  f.data[2] = e.error_register;
  for (std::size_t i = 0; i < e.vendor.size(); ++i) f.data[3 + i] = e.vendor[i];
  return f;
}

Decoded<Emcy> decode_emcy(const Frame& f) noexcept {
  Decoded<Emcy> out;
  if ((out.error = check_data_frame(f)) != CodecError::none) return out;
  if (f.id <= kCobEmcy || f.id > kCobEmcy + 127) {
    out.error = CodecError::wrong_cob_id;
    return out;
  }
  if (f.len != 8) {
    out.error = CodecError::bad_length;
    return out;
  }
  out.value.node_id = static_cast<std::uint8_t>(f.id - kCobEmcy);
  out.value.code = static_cast<std::uint16_t>(le(f, 0, 2));
  out.value.error_register = f.data[2];
  for (std::size_t i = 0; i < out.value.vendor.size(); ++i) out.value.vendor[i] = f.data[3 + i];
  return out;
}

std::string_view emcy_code_name(std::uint16_t code) noexcept {
  switch (code) {
    case 0x0000:
      return "error reset or no error";
    case 0x1000:
      return "generic error";
    case 0x2310:
      return "over-current";
    case 0x2320:
      return "short circuit";
    case 0x3210:
      return "over-voltage";
    case 0x3220:
      return "under-voltage";
    case 0x4210:
      return "device over-temperature";
    case 0x4310:
      return "over-temperature";
    case 0x5000:
      return "device hardware";
    case 0x6100:
      return "internal software";
    case 0x7121:
      return "motor blocked";
    case 0x7300:
      return "sensor";
    case 0x8100:
      return "communication";
    case 0x8110:
      return "CAN overrun (objects lost)";
    case 0x8120:
      return "CAN in error passive mode";
    case 0x8130:
      return "heartbeat or life guard error";
    case 0x8140:
      return "recovered from bus-off";
    case 0x8150:
      return "CAN-ID collision";
    case 0x8210:
      return "PDO not processed due to length error";
    case 0x8220:
      return "PDO length exceeded";
    case 0x8250:
      return "RPDO timeout";
    case 0x8611:
      return "following error";
    case 0x9000:
      return "external error";
  }
  if (code >= 0xFF00) return "device specific (vendor)";
  switch (code >> 12) {
    case 0x1:
      return "generic error";
    case 0x2:
      return "current (class 0x2xxx)";
    case 0x3:
      return "voltage (class 0x3xxx)";
    case 0x4:
      return "temperature (class 0x4xxx)";
    case 0x5:
      return "device hardware (class 0x5xxx)";
    case 0x6:
      return "device software (class 0x6xxx)";
    case 0x7:
      return "additional modules (class 0x7xxx)";
    case 0x8:
      return "monitoring (class 0x8xxx)";
    case 0x9:
      return "external error (class 0x9xxx)";
    case 0xF:
      return "additional functions (class 0xFxxx)";
  }
  return "unknown error code";
}

// ---- SYNC ----

Frame encode_sync() noexcept {
  return data_frame(kCobSync, 0);
}

Frame encode_sync(std::uint8_t counter) noexcept {
  Frame f = data_frame(kCobSync, 1);
  f.data[0] = counter;
  return f;
}

Decoded<Sync> decode_sync(const Frame& f) noexcept {
  Decoded<Sync> out;
  if ((out.error = check_data_frame(f)) != CodecError::none) return out;
  if (f.id != kCobSync) {
    out.error = CodecError::wrong_cob_id;
  } else if (f.len > 1) {
    out.error = CodecError::bad_length;
  } else if (f.len == 1) {
    out.value.has_counter = true;
    out.value.counter = f.data[0];
  }
  return out;
}

// ---- PDO ----

bool pack_le(Frame& f, std::size_t offset, std::uint32_t value, std::size_t bytes) noexcept {
  if (bytes < 1 || bytes > 4 || offset > 8 || offset + bytes > 8) return false;
  put(f, offset, value, bytes);
  if (f.len < offset + bytes) f.len = static_cast<std::uint8_t>(offset + bytes);
  return true;
}

bool unpack_le(const Frame& f, std::size_t offset, std::size_t bytes, std::uint32_t& out) noexcept {
  if (bytes < 1 || bytes > 4 || f.len > 8 || offset > f.len || offset + bytes > f.len) return false;
  out = le(f, offset, bytes);
  return true;
}

Frame encode_drive_command(std::uint8_t node_id, const DriveCommandPdo& pdo) {
  check_node(node_id, "encode_drive_command");
  Frame f = data_frame(kCobRpdo1 + node_id, 6);
  put(f, 0, pdo.controlword, 2);
  put(f, 2, static_cast<std::uint32_t>(pdo.target_velocity), 4);
  return f;
}

Decoded<DriveCommandPdo> decode_drive_command(const Frame& f, std::uint8_t node_id) noexcept {
  auto out = pdo_header<DriveCommandPdo>(f, kCobRpdo1 + node_id, 6);
  if (!out.ok()) return out;
  out.value.controlword = static_cast<std::uint16_t>(le(f, 0, 2));
  out.value.target_velocity = static_cast<std::int32_t>(le(f, 2, 4));
  return out;
}

Frame encode_drive_status(std::uint8_t node_id, const DriveStatusPdo& pdo) {
  check_node(node_id, "encode_drive_status");
  Frame f = data_frame(kCobTpdo1 + node_id, 6);
  put(f, 0, pdo.statusword, 2);
  put(f, 2, static_cast<std::uint32_t>(pdo.velocity_actual), 4);
  return f;
}

Decoded<DriveStatusPdo> decode_drive_status(const Frame& f, std::uint8_t node_id) noexcept {
  auto out = pdo_header<DriveStatusPdo>(f, kCobTpdo1 + node_id, 6);
  if (!out.ok()) return out;
  out.value.statusword = static_cast<std::uint16_t>(le(f, 0, 2));
  out.value.velocity_actual = static_cast<std::int32_t>(le(f, 2, 4));
  return out;
}

Frame encode_drive_position(std::uint8_t node_id, const DrivePositionPdo& pdo) {
  check_node(node_id, "encode_drive_position");
  Frame f = data_frame(kCobTpdo2 + node_id, 4);
  put(f, 0, static_cast<std::uint32_t>(pdo.position_actual), 4);
  return f;
}

Decoded<DrivePositionPdo> decode_drive_position(const Frame& f, std::uint8_t node_id) noexcept {
  auto out = pdo_header<DrivePositionPdo>(f, kCobTpdo2 + node_id, 4);
  if (!out.ok()) return out;
  out.value.position_actual = static_cast<std::int32_t>(le(f, 0, 4));
  return out;
}

}  // namespace nearfar::drivers::can
