#pragma once
// fuzz_canopen, part (a): every decoder of drivers/can/canopen_codec.hpp on one frame, with
// what the header promises checked by reference code: a decoder succeeds only on a data frame
// (no error, RTR or extended flag) with its COB-ID and DLC, reads the fields where CiA 301
// puts them (little-endian), and what it decodes encodes back to the same message.
#include <cstddef>
#include <cstdint>

#include "drivers/can/canopen_codec.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace nearfar::fuzz {

namespace can = nearfar::drivers::can;

inline std::uint32_t ref_le(const can::Frame& f, std::size_t offset, std::size_t bytes) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < bytes; ++i) v |= std::uint32_t{f.data[offset + i]} << (8 * i);
  return v;
}

inline bool is_data(const can::Frame& f) {
  return !f.error && !f.rtr && !f.extended;
}

// The same message on the wire: id, flags, DLC and the bytes within the DLC.
inline bool same_wire(const can::Frame& a, const can::Frame& b) {
  if (a.id != b.id || a.extended != b.extended || a.rtr != b.rtr || a.error != b.error ||
      a.len != b.len || a.len > 8)
    return false;
  for (std::size_t i = 0; i < a.len; ++i)
    if (a.data[i] != b.data[i]) return false;
  return true;
}

template <class T>
void check_failed(const can::Decoded<T>& d) {
  if (!d.ok()) FUZZ_CHECK(!can::to_string(d.error).empty());
}

inline bool same_sdo(const can::SdoMessage& a, const can::SdoMessage& b) {
  return a.node_id == b.node_id && a.command == b.command && a.index == b.index &&
         a.subindex == b.subindex && a.value == b.value && a.size == b.size && a.abort == b.abort;
}

inline void check_sdo(const can::Frame& f, bool request) {
  const auto d = request ? can::decode_sdo_request(f) : can::decode_sdo_response(f);
  check_failed(d);
  if (!d.ok()) return;
  const std::uint32_t base = request ? can::kCobSdoRequest : can::kCobSdoResponse;
  const can::SdoMessage& m = d.value;
  FUZZ_CHECK(is_data(f) && f.len == 8 && f.id > base && f.id <= base + 127);
  FUZZ_CHECK(m.node_id == f.id - base && m.index == ref_le(f, 1, 2) && m.subindex == f.data[3]);
  FUZZ_CHECK(m.size <= 4 && (m.size == 0 || m.size == 4 || (m.value >> (8 * m.size)) == 0));
  can::Frame again;
  if (m.command == can::SdoCommand::abort) {
    FUZZ_CHECK(m.abort == static_cast<can::SdoAbortCode>(ref_le(f, 4, 4)));
    FUZZ_CHECK(!can::sdo_abort_name(m.abort).empty());
    again = can::encode_sdo_abort(
        m.node_id, request ? can::SdoDirection::to_server : can::SdoDirection::to_client, m.index,
        m.subindex, m.abort);
  } else if (m.command == can::SdoCommand::upload) {
    if (request) {
      again = can::encode_sdo_upload_request(m.node_id, m.index, m.subindex);
    } else {
      if (m.size == 0) return;  // "not indicated" has no encoder
      again = can::encode_sdo_upload_response(m.node_id, m.index, m.subindex, m.value, m.size);
    }
  } else {
    if (!request) {
      again = can::encode_sdo_download_response(m.node_id, m.index, m.subindex);
    } else {
      if (m.size == 0) return;
      again = can::encode_sdo_download_request(m.node_id, m.index, m.subindex, m.value, m.size);
    }
  }
  const auto d2 = request ? can::decode_sdo_request(again) : can::decode_sdo_response(again);
  FUZZ_CHECK(d2.ok());
  // A download response or upload request carries no data: the re-encoding has none either.
  can::SdoMessage expect = m;
  if ((m.command == can::SdoCommand::upload) == request && m.command != can::SdoCommand::abort) {
    expect.value = d2.value.value;
    expect.size = d2.value.size;
  }
  FUZZ_CHECK(same_sdo(d2.value, expect));
}

inline void check_pdos(const can::Frame& f, std::uint8_t node) {
  const auto c = can::decode_drive_command(f, node);
  check_failed(c);
  if (c.ok()) {
    FUZZ_CHECK(is_data(f) && f.id == can::kCobRpdo1 + node && f.len >= 6 && f.len <= 8);
    FUZZ_CHECK(c.value.controlword == ref_le(f, 0, 2) &&
               static_cast<std::uint32_t>(c.value.target_velocity) == ref_le(f, 2, 4));
    const auto again = can::decode_drive_command(can::encode_drive_command(node, c.value), node);
    FUZZ_CHECK(again.ok() && again.value.controlword == c.value.controlword &&
               again.value.target_velocity == c.value.target_velocity);
  }
  const auto s = can::decode_drive_status(f, node);
  check_failed(s);
  if (s.ok()) {
    FUZZ_CHECK(is_data(f) && f.id == can::kCobTpdo1 + node && f.len >= 6 && f.len <= 8);
    FUZZ_CHECK(s.value.statusword == ref_le(f, 0, 2) &&
               static_cast<std::uint32_t>(s.value.velocity_actual) == ref_le(f, 2, 4));
    const auto again = can::decode_drive_status(can::encode_drive_status(node, s.value), node);
    FUZZ_CHECK(again.ok() && again.value.statusword == s.value.statusword &&
               again.value.velocity_actual == s.value.velocity_actual);
  }
  const auto p = can::decode_drive_position(f, node);
  check_failed(p);
  if (p.ok()) {
    FUZZ_CHECK(is_data(f) && f.id == can::kCobTpdo2 + node && f.len >= 4 && f.len <= 8);
    FUZZ_CHECK(static_cast<std::uint32_t>(p.value.position_actual) == ref_le(f, 0, 4));
    const auto again = can::decode_drive_position(can::encode_drive_position(node, p.value), node);
    FUZZ_CHECK(again.ok() && again.value.position_actual == p.value.position_actual);
  }
}

// pack_le / unpack_le at every offset and width around the valid ones.
inline void check_le(const can::Frame& f) {
  for (std::size_t offset = 0; offset <= 9; ++offset) {
    for (std::size_t bytes = 0; bytes <= 5; ++bytes) {
      std::uint32_t out = 0xDEADBEEF;
      const bool read = can::unpack_le(f, offset, bytes, out);
      FUZZ_CHECK(read == (bytes >= 1 && bytes <= 4 && f.len <= 8 && offset + bytes <= f.len));
      FUZZ_CHECK(read ? out == ref_le(f, offset, bytes) : out == 0xDEADBEEF);
      can::Frame g = f;
      const std::uint32_t value = ref_le(f, 0, 4) ^ 0xA5C3F00Fu;
      const bool wrote = can::pack_le(g, offset, value, bytes);
      FUZZ_CHECK(wrote == (bytes >= 1 && bytes <= 4 && offset + bytes <= 8));
      if (!wrote) {
        FUZZ_CHECK(g == f && g.stamp_ns == f.stamp_ns);
        continue;
      }
      FUZZ_CHECK(g.len == (f.len > offset + bytes ? f.len : offset + bytes));
      for (std::size_t i = 0; i < 8; ++i) {
        const bool inside = i >= offset && i < offset + bytes;
        FUZZ_CHECK(g.data[i] ==
                   (inside ? static_cast<std::uint8_t>(value >> (8 * (i - offset))) : f.data[i]));
      }
    }
  }
}

inline void check_decoders(const can::Frame& f) {
  const auto nmt = can::decode_nmt(f);
  check_failed(nmt);
  if (nmt.ok()) {
    FUZZ_CHECK(is_data(f) && f.id == can::kCobNmt && f.len == 2);
    FUZZ_CHECK(static_cast<std::uint8_t>(nmt.value.command) == f.data[0] &&
               nmt.value.node_id == f.data[1] && f.data[1] <= 127);
    FUZZ_CHECK(!can::to_string(nmt.value.command).empty());
    FUZZ_CHECK(same_wire(can::encode_nmt(nmt.value.command, nmt.value.node_id), f));
  }
  const auto hb = can::decode_heartbeat(f);
  check_failed(hb);
  if (hb.ok()) {
    FUZZ_CHECK(is_data(f) && f.len == 1 && f.id > can::kCobHeartbeat &&
               f.id <= can::kCobHeartbeat + 127);
    FUZZ_CHECK(hb.value.node_id == f.id - can::kCobHeartbeat &&
               hb.value.toggle == ((f.data[0] & 0x80) != 0) &&
               static_cast<std::uint8_t>(hb.value.state) == (f.data[0] & 0x7F));
    FUZZ_CHECK(!can::to_string(hb.value.state).empty());
    can::Frame again = can::encode_heartbeat(hb.value.node_id, hb.value.state);
    again.data[0] |= f.data[0] & 0x80;
    FUZZ_CHECK(same_wire(again, f));
  }
  const auto e = can::decode_emcy(f);
  check_failed(e);
  if (e.ok()) {
    FUZZ_CHECK(is_data(f) && f.len == 8 && f.id > can::kCobEmcy && f.id <= can::kCobEmcy + 127);
    FUZZ_CHECK(e.value.node_id == f.id - can::kCobEmcy && e.value.code == ref_le(f, 0, 2) &&
               e.value.error_register == f.data[2]);
    FUZZ_CHECK(!can::emcy_code_name(e.value.code).empty());
    FUZZ_CHECK(same_wire(can::encode_emcy(e.value), f));
  }
  const auto s = can::decode_sync(f);
  check_failed(s);
  if (s.ok()) {
    FUZZ_CHECK(is_data(f) && f.id == can::kCobSync && f.len <= 1);
    FUZZ_CHECK(s.value.has_counter == (f.len == 1) && (f.len == 0 || s.value.counter == f.data[0]));
    FUZZ_CHECK(
        same_wire(s.value.has_counter ? can::encode_sync(s.value.counter) : can::encode_sync(), f));
  }
  check_sdo(f, true);
  check_sdo(f, false);
  // The PDO decoders for the node the COB-ID names, and for one it does not.
  const auto node = static_cast<std::uint8_t>(f.id & 0x7F);
  if (can::is_node_id(node)) check_pdos(f, node);
  check_pdos(f, node == 5 ? 6 : 5);
  check_le(f);
}

}  // namespace nearfar::fuzz
