// CANopen codec: byte layouts against CiA 301 (and a CODESYS trace of a 0x1016 write),
// round trips, every decoder's rejections, names, and random/mutated frames through every
// decoder (under ASan this is the fuzz run: nothing may read outside Frame::data).
#include "drivers/can/canopen_codec.hpp"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>
#include <vector>

#include "drivers/can/cia402.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers::can;

Frame frame(std::uint32_t id, std::vector<std::uint8_t> bytes) {
  Frame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size() && i < 8; ++i) f.data[i] = bytes[i];
  return f;
}

std::vector<std::uint8_t> bytes(const Frame& f) {
  return {f.data.begin(), f.data.begin() + f.len};
}

TEST(CanopenCodec, Nmt) {
  const Frame f = encode_nmt(NmtCommand::reset_communication, 5);
  EXPECT_EQ(f.id, 0u);
  EXPECT_EQ(bytes(f), (std::vector<std::uint8_t>{0x82, 0x05}));
  EXPECT_EQ(bytes(encode_nmt(NmtCommand::start, 0)), (std::vector<std::uint8_t>{0x01, 0x00}));
  const auto d = decode_nmt(f);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value.command, NmtCommand::reset_communication);
  EXPECT_EQ(d.value.node_id, 5);
  EXPECT_EQ(decode_nmt(frame(0, {0x03, 0x05})).error, CodecError::unknown_nmt_command);
  EXPECT_EQ(decode_nmt(frame(0, {0x01})).error, CodecError::bad_length);
  EXPECT_EQ(decode_nmt(frame(0, {0x01, 0x80})).error, CodecError::bad_node_id);
  EXPECT_EQ(decode_nmt(frame(1, {0x01, 0x01})).error, CodecError::wrong_cob_id);
  Frame rtr = f;
  rtr.rtr = true;
  EXPECT_EQ(decode_nmt(rtr).error, CodecError::not_data_frame);
  EXPECT_THROW(encode_nmt(NmtCommand::stop, 128), std::invalid_argument);
  EXPECT_EQ(to_string(NmtCommand::reset_node), "reset node");
}

TEST(CanopenCodec, HeartbeatMasksTheToggleBit) {
  const Frame f = encode_heartbeat(0x12, NmtState::pre_operational);
  EXPECT_EQ(f.id, 0x712u);
  EXPECT_EQ(bytes(f), std::vector<std::uint8_t>{0x7F});
  auto d = decode_heartbeat(frame(0x712, {0x85}));
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value.state, NmtState::operational);
  EXPECT_TRUE(d.value.toggle);
  EXPECT_EQ(d.value.node_id, 0x12);
  d = decode_heartbeat(frame(0x77F, {0x04}));
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value.state, NmtState::stopped);
  EXPECT_FALSE(d.value.toggle);
  EXPECT_EQ(decode_heartbeat(frame(0x712, {0x06})).error, CodecError::unknown_nmt_state);
  EXPECT_EQ(decode_heartbeat(frame(0x700, {0x05})).error, CodecError::wrong_cob_id);
  EXPECT_EQ(decode_heartbeat(frame(0x780, {0x05})).error, CodecError::wrong_cob_id);
  EXPECT_EQ(decode_heartbeat(frame(0x712, {0x05, 0x00})).error, CodecError::bad_length);
  EXPECT_EQ(decode_heartbeat(frame(0x712, {})).error, CodecError::bad_length);
  EXPECT_THROW(encode_heartbeat(0, NmtState::boot_up), std::invalid_argument);
}

TEST(CanopenCodec, SdoExpeditedLayouts) {
  // CODESYS writing 0x1016:01 = 0x007F012C on node 2: 602 23 16 10 01 2C 01 7F 00.
  const Frame w4 = encode_sdo_download_request(2, 0x1016, 1, 0x007F012C, 4);
  EXPECT_EQ(w4.id, 0x602u);
  EXPECT_EQ(bytes(w4), (std::vector<std::uint8_t>{0x23, 0x16, 0x10, 0x01, 0x2C, 0x01, 0x7F, 0x00}));
  EXPECT_EQ(encode_sdo_download_request(2, 0x6040, 0, 0x0F, 2).data[0], 0x2B);
  EXPECT_EQ(encode_sdo_download_request(2, 0x6060, 0, 3, 1).data[0], 0x2F);
  EXPECT_EQ(encode_sdo_download_request(2, 0x1400, 1, 0x123456, 3).data[0], 0x27);
  EXPECT_EQ(bytes(encode_sdo_upload_request(3, 0x6041, 0)),
            (std::vector<std::uint8_t>{0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0}));
  const Frame ack = encode_sdo_download_response(2, 0x1016, 1);
  EXPECT_EQ(ack.id, 0x582u);
  EXPECT_EQ(bytes(ack), (std::vector<std::uint8_t>{0x60, 0x16, 0x10, 0x01, 0, 0, 0, 0}));
  const Frame up = encode_sdo_upload_response(3, 0x6041, 0, 0x0237, 2);
  EXPECT_EQ(bytes(up), (std::vector<std::uint8_t>{0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0}));
  const Frame ab =
      encode_sdo_abort(3, SdoDirection::to_client, 0x6083, 0, SdoAbortCode::value_too_high);
  EXPECT_EQ(ab.id, 0x583u);
  EXPECT_EQ(bytes(ab), (std::vector<std::uint8_t>{0x80, 0x83, 0x60, 0x00, 0x31, 0x00, 0x09, 0x06}));
  EXPECT_EQ(encode_sdo_abort(3, SdoDirection::to_server, 0, 0, SdoAbortCode::timeout).id, 0x603u);
  EXPECT_THROW(encode_sdo_download_request(2, 0x6040, 0, 0x10000, 2), std::invalid_argument);
  EXPECT_THROW(encode_sdo_download_request(2, 0x6040, 0, 1, 5), std::invalid_argument);
  EXPECT_THROW(encode_sdo_upload_request(0, 0x6040, 0), std::invalid_argument);
}

TEST(CanopenCodec, SdoDecodeRoundTripsAndRejects) {
  for (std::uint8_t size = 1; size <= 4; ++size) {
    const std::uint32_t v = size == 4 ? 0xDEADBEEF : (0xA5u << (8 * (size - 1)));
    auto d = decode_sdo_request(encode_sdo_download_request(9, 0x60FF, 0, v, size));
    ASSERT_TRUE(d.ok());
    EXPECT_EQ(d.value.command, SdoCommand::download);
    EXPECT_EQ(d.value.node_id, 9);
    EXPECT_EQ(d.value.index, 0x60FF);
    EXPECT_EQ(d.value.size, size);
    EXPECT_EQ(d.value.value, v);
    d = decode_sdo_response(encode_sdo_upload_response(9, 0x606C, 0, v, size));
    ASSERT_TRUE(d.ok());
    EXPECT_EQ(d.value.command, SdoCommand::upload);
    EXPECT_EQ(d.value.value, v);
    EXPECT_EQ(d.value.size, size);
  }
  auto d = decode_sdo_response(encode_sdo_abort(9, SdoDirection::to_client, 0x2000, 3,
                                                static_cast<SdoAbortCode>(0x12345678)));
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value.command, SdoCommand::abort);
  EXPECT_EQ(static_cast<std::uint32_t>(d.value.abort), 0x12345678u);
  EXPECT_EQ(d.value.subindex, 3);
  EXPECT_EQ(decode_sdo_response(encode_sdo_download_response(9, 1, 2)).value.command,
            SdoCommand::download);
  // e = 1, s = 0: size not indicated, all four bytes.
  d = decode_sdo_request(frame(0x609, {0x22, 0x00, 0x10, 0x00, 1, 2, 3, 4}));
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value.size, 0);
  EXPECT_EQ(d.value.value, 0x04030201u);
  EXPECT_EQ(decode_sdo_request(frame(0x609, {0x21, 0, 0x10, 0, 9, 0, 0, 0})).error,
            CodecError::sdo_not_expedited);
  EXPECT_EQ(decode_sdo_response(frame(0x589, {0x41, 0, 0x10, 0, 9, 0, 0, 0})).error,
            CodecError::sdo_not_expedited);
  EXPECT_EQ(decode_sdo_request(frame(0x609, {0xC0, 0, 0x10, 0, 0, 0, 0, 0})).error,
            CodecError::unknown_sdo_command);  // block download
  EXPECT_EQ(decode_sdo_request(frame(0x609, {0x60, 0, 0x10, 0, 0, 0, 0, 0})).error,
            CodecError::unknown_sdo_command);  // a response on the request channel
  EXPECT_EQ(decode_sdo_request(frame(0x609, {0x40, 0, 0x10, 0})).error, CodecError::bad_length);
  EXPECT_EQ(decode_sdo_request(frame(0x589, {0x40, 0, 0x10, 0, 0, 0, 0, 0})).error,
            CodecError::wrong_cob_id);
  EXPECT_EQ(decode_sdo_response(frame(0x580, {0x60, 0, 0x10, 0, 0, 0, 0, 0})).error,
            CodecError::wrong_cob_id);
}

TEST(CanopenCodec, SdoAbortNames) {
  EXPECT_EQ(sdo_abort_name(SdoAbortCode::timeout), "SDO protocol timed out");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x06020000)), "object does not exist");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x06090011)), "sub-index does not exist");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x06090030)), "value range exceeded");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x08000022)),
            "data cannot be transferred because of the present device state");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x06010002)),
            "attempt to write a read only object");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x06040041)),
            "object cannot be mapped to the PDO");
  EXPECT_EQ(sdo_abort_name(static_cast<SdoAbortCode>(0x0BADC0DE)), "unknown abort code");
}

TEST(CanopenCodec, EmcyLayoutAndNames) {
  Emcy e;
  e.node_id = 3;
  e.code = 0x2310;
  e.error_register = emcy::kRegGeneric | emcy::kRegCurrent;
  e.vendor = {1, 2, 3, 4, 5};
  const Frame f = encode_emcy(e);
  EXPECT_EQ(f.id, 0x083u);
  EXPECT_EQ(bytes(f), (std::vector<std::uint8_t>{0x10, 0x23, 0x03, 1, 2, 3, 4, 5}));
  const auto d = decode_emcy(f);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value.node_id, 3);
  EXPECT_EQ(d.value.code, 0x2310);
  EXPECT_EQ(d.value.error_register, 0x03);
  EXPECT_EQ(d.value.vendor, e.vendor);
  EXPECT_EQ(decode_emcy(frame(0x080, std::vector<std::uint8_t>(8))).error,
            CodecError::wrong_cob_id);  // that is SYNC
  EXPECT_EQ(decode_emcy(frame(0x083, {0x10, 0x23, 0x03})).error, CodecError::bad_length);
  EXPECT_EQ(emcy_code_name(0x0000), "error reset or no error");
  EXPECT_EQ(emcy_code_name(0x2310), "over-current");
  EXPECT_EQ(emcy_code_name(0x3210), "over-voltage");
  EXPECT_EQ(emcy_code_name(0x4310), "over-temperature");
  EXPECT_EQ(emcy_code_name(0x8110), "CAN overrun (objects lost)");
  EXPECT_EQ(emcy_code_name(0x8130), "heartbeat or life guard error");
  EXPECT_EQ(emcy_code_name(0x8140), "recovered from bus-off");
  EXPECT_EQ(emcy_code_name(0xFF00), "device specific (vendor)");
  EXPECT_EQ(emcy_code_name(0xFF42), "device specific (vendor)");
  EXPECT_EQ(emcy_code_name(0x2399), "current (class 0x2xxx)");
  EXPECT_EQ(emcy_code_name(0x0123), "unknown error code");
}

TEST(CanopenCodec, Sync) {
  EXPECT_EQ(encode_sync().id, 0x080u);
  EXPECT_EQ(encode_sync().len, 0);
  EXPECT_TRUE(decode_sync(encode_sync()).ok());
  const auto d = decode_sync(encode_sync(7));
  ASSERT_TRUE(d.ok());
  EXPECT_TRUE(d.value.has_counter);
  EXPECT_EQ(d.value.counter, 7);
  EXPECT_EQ(decode_sync(frame(0x080, {1, 2})).error, CodecError::bad_length);
  EXPECT_EQ(decode_sync(frame(0x081, {})).error, CodecError::wrong_cob_id);
}

TEST(CanopenCodec, PdoPackingIsLittleEndianAndBounded) {
  EXPECT_EQ(pdo_map_entry(0x6041, 0, 16), 0x60410010u);
  const PdoMapEntry e = decode_pdo_map_entry(0x60FF0020);
  EXPECT_EQ(e.index, 0x60FF);
  EXPECT_EQ(e.subindex, 0);
  EXPECT_EQ(e.bits, 32);
  Frame f;
  ASSERT_TRUE(pack_le(f, 2, 0x11223344, 4));
  EXPECT_EQ(f.len, 6);
  EXPECT_EQ(bytes(f), (std::vector<std::uint8_t>{0, 0, 0x44, 0x33, 0x22, 0x11}));
  EXPECT_FALSE(pack_le(f, 6, 1, 4));
  EXPECT_FALSE(pack_le(f, 0, 1, 0));
  EXPECT_FALSE(pack_le(f, 9, 1, 1));
  std::uint32_t v = 0;
  ASSERT_TRUE(unpack_le(f, 2, 4, v));
  EXPECT_EQ(v, 0x11223344u);
  EXPECT_FALSE(unpack_le(f, 4, 4, v));  // beyond len
  f.len = 200;
  EXPECT_FALSE(unpack_le(f, 0, 1, v));

  const Frame cmd = encode_drive_command(4, DriveCommandPdo{0x000F, -5000});
  EXPECT_EQ(cmd.id, 0x204u);
  EXPECT_EQ(bytes(cmd), (std::vector<std::uint8_t>{0x0F, 0x00, 0x78, 0xEC, 0xFF, 0xFF}));
  const auto c = decode_drive_command(cmd, 4);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c.value.target_velocity, -5000);
  EXPECT_EQ(decode_drive_command(cmd, 5).error, CodecError::wrong_cob_id);
  const auto s = decode_drive_status(encode_drive_status(4, {0x0237, -123456}), 4);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value.statusword, 0x0237);
  EXPECT_EQ(s.value.velocity_actual, -123456);
  Frame longer = encode_drive_position(4, {-2});
  longer.len = 8;  // a longer PDO is accepted, a shorter one is not
  EXPECT_EQ(decode_drive_position(longer, 4).value.position_actual, -2);
  Frame shorter = encode_drive_status(4, {1, 2});
  shorter.len = 5;
  EXPECT_EQ(decode_drive_status(shorter, 4).error, CodecError::bad_length);
}

TEST(Cia402, StatesDecodeByMaskAndEncodeBack) {
  EXPECT_EQ(decode_drive_state(0x0250), DriveState::switch_on_disabled);
  EXPECT_EQ(decode_drive_state(0x0231), DriveState::ready_to_switch_on);
  EXPECT_EQ(decode_drive_state(0x0233), DriveState::switched_on);
  EXPECT_EQ(decode_drive_state(0x0637), DriveState::operation_enabled);
  EXPECT_EQ(decode_drive_state(0x0217), DriveState::quick_stop_active);
  EXPECT_EQ(decode_drive_state(0x021F), DriveState::fault_reaction_active);
  EXPECT_EQ(decode_drive_state(0x0218), DriveState::fault);
  EXPECT_EQ(decode_drive_state(0x0238), DriveState::fault);  // bit 5 irrelevant
  EXPECT_EQ(decode_drive_state(0x0000), DriveState::not_ready_to_switch_on);
  EXPECT_EQ(decode_drive_state(0x0001), DriveState::unknown);
  for (int s = 0; s < static_cast<int>(DriveState::unknown); ++s) {
    const auto st = static_cast<DriveState>(s);
    EXPECT_EQ(decode_drive_state(state_bits(st) | sw::kRemote), st) << to_string(st);
  }
  EXPECT_EQ(decode_controlword(cw::kShutdown), ControlCommand::shutdown);
  EXPECT_EQ(decode_controlword(cw::kSwitchOnCmd), ControlCommand::switch_on);
  EXPECT_EQ(decode_controlword(cw::kEnableOperationCmd), ControlCommand::enable_operation);
  EXPECT_EQ(decode_controlword(cw::kQuickStopCmd), ControlCommand::quick_stop);
  EXPECT_EQ(decode_controlword(0x000B), ControlCommand::quick_stop);  // x01x
  EXPECT_EQ(decode_controlword(cw::kDisableVoltage), ControlCommand::disable_voltage);
  EXPECT_EQ(decode_controlword(0x000D), ControlCommand::disable_voltage);  // xx0x
  EXPECT_EQ(decode_controlword(0x000E), ControlCommand::shutdown);
  EXPECT_EQ(to_string(DriveState::quick_stop_active), "quick stop active");
}

// Every decoder on random frames (any id, any DLC up to 255, any flags) and on mutations of
// valid ones: no crash, no read beyond data (ASan), ok() only for well-formed input.
TEST(CanopenCodec, FuzzedFramesNeverReadOutOfBoundsNorDecodeWrongly) {
  std::mt19937 rng(402);
  std::vector<Frame> seeds = {
      encode_nmt(NmtCommand::start, 1),
      encode_heartbeat(1, NmtState::operational),
      encode_sdo_download_request(1, 0x6040, 0, 6, 2),
      encode_sdo_upload_response(1, 0x6041, 0, 0x237, 2),
      encode_sdo_abort(1, SdoDirection::to_client, 1, 2, SdoAbortCode::general),
      encode_emcy(Emcy{1, 0x2310, 3, {}}),
      encode_sync(),
      encode_drive_command(1, {0xF, 100}),
      encode_drive_status(1, {0x237, -1}),
      encode_drive_position(1, {42}),
  };
  long ok = 0;
  for (int i = 0; i < 200000; ++i) {
    Frame f;
    if (i % 2 == 0) {
      f.id = rng() % 0x800;
      f.len = static_cast<std::uint8_t>(rng() % 16 == 0 ? rng() % 256 : rng() % 9);
      for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
      f.rtr = rng() % 32 == 0;
      f.extended = rng() % 32 == 0;
      f.error = rng() % 32 == 0;
    } else {
      f = seeds[rng() % seeds.size()];
      switch (rng() % 4) {
        case 0:
          f.len = static_cast<std::uint8_t>(rng() % 256);
          break;
        case 1:
          f.data[rng() % 8] = static_cast<std::uint8_t>(rng());
          break;
        case 2:
          f.id ^= 1u << (rng() % 11);
          break;
        default:
          f.data[0] = static_cast<std::uint8_t>(rng());
          break;
      }
    }
    const bool data_frame = !f.rtr && !f.extended && !f.error && f.len <= 8;
    const auto n = decode_nmt(f);
    const auto h = decode_heartbeat(f);
    const auto q = decode_sdo_request(f);
    const auto r = decode_sdo_response(f);
    const auto e = decode_emcy(f);
    const auto s = decode_sync(f);
    const auto c = decode_drive_command(f, 1);
    const auto st = decode_drive_status(f, 1);
    const auto p = decode_drive_position(f, 1);
    std::uint32_t v = 0;
    const std::size_t off = rng() % 10, len = rng() % 6;
    if (unpack_le(f, off, len, v)) {
      EXPECT_LE(off + len, f.len);
      EXPECT_LE(f.len, 8);
    }
    for (bool good : {n.ok(), h.ok(), q.ok(), r.ok(), e.ok(), s.ok(), c.ok(), st.ok(), p.ok()}) {
      if (good) {
        ++ok;
        EXPECT_TRUE(data_frame);
      }
    }
    if (h.ok()) {
      EXPECT_EQ(f.len, 1);
    }
    if (q.ok() || r.ok() || e.ok()) {
      EXPECT_EQ(f.len, 8);
    }
    if (n.ok()) {
      EXPECT_LE(n.value.node_id, 127);
    }
  }
  EXPECT_GT(ok, 10000);  // the mutations do reach the decoders' accepting paths
}

TEST(CanopenCodec, DecodersDoNotAllocate) {
  ASSERT_EQ(probe_news(), 2);
  const Frame f = encode_sdo_upload_response(1, 0x6041, 0, 0x237, 2);
  const Allocations a = count_allocations([&] {
    for (int i = 0; i < 100; ++i) {
      volatile bool sink = decode_sdo_response(f).ok() && decode_emcy(f).ok() &&
                           decode_heartbeat(f).ok() && decode_drive_status(f, 1).ok();
      (void)sink;
      (void)emcy_code_name(static_cast<std::uint16_t>(i));
      (void)encode_drive_command(1, {0xF, i});
    }
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
}

}  // namespace
