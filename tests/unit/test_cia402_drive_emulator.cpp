// The CiA 402 drive emulator, driven frame by frame from a bare client endpoint on the
// in-process bus (the codec builds the requests), in simulated time advanced 1 ms per step.
#include "drivers/can/cia402_drive_emulator.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "drivers/can/canopen_codec.hpp"
#include "drivers/can/inproc_bus.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers::can;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint8_t kId = 5;

DriveEmulatorConfig config() {
  DriveEmulatorConfig c;
  c.node_id = kId;
  c.boot_time_ns = 100 * kMs;
  c.reset_time_ns = 5 * kMs;
  return c;
}

struct Client {
  std::int64_t now = 0;
  InprocBus bus{[this] { return now; }};
  InprocBus::Endpoint& me = bus.attach();
  InprocBus::Endpoint& drive_ep = bus.attach();
  DriveEmulator drive;
  std::vector<Frame> rx;  // what the drive sent

  explicit Client(const DriveEmulatorConfig& c = config()) : drive(drive_ep, c) {
    rx.reserve(100000);
  }
  void tick() {
    now += kMs;
    drive.step(now);
    Frame f;
    while (me.receive(f)) rx.push_back(f);
  }
  void run_ms(int ms) {
    for (int i = 0; i < ms; ++i) tick();
  }
  void boot() {
    while (!drive.booted()) tick();
  }
  void send(const Frame& f) { ASSERT_EQ(me.send(f), SendResult::sent); }
  // One request, one step, the drive's answer (command abort with code none if none came).
  SdoMessage sdo(const Frame& request) {
    const std::size_t from = rx.size();
    send(request);
    tick();
    for (std::size_t i = from; i < rx.size(); ++i) {
      const auto m = decode_sdo_response(rx[i]);
      if (m.ok()) return m.value;
    }
    return SdoMessage{};
  }
  SdoAbortCode write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                     std::uint8_t size) {
    const SdoMessage m = sdo(encode_sdo_download_request(kId, index, sub, value, size));
    if (m.command == SdoCommand::download) return SdoAbortCode::none;
    return m.command == SdoCommand::abort && m.abort != SdoAbortCode::none ? m.abort
                                                                           : SdoAbortCode::general;
  }
  std::uint32_t read(std::uint16_t index, std::uint8_t sub) {
    const SdoMessage m = sdo(encode_sdo_upload_request(kId, index, sub));
    EXPECT_EQ(m.command, SdoCommand::upload) << std::hex << index;
    return m.value;
  }
  void control(std::uint16_t word) { EXPECT_EQ(write(0x6040, 0, word, 2), SdoAbortCode::none); }
  void nmt(NmtCommand c) {
    send(encode_nmt(c, kId));
    tick();
  }
  // Profile velocity, ramps in counts/s^2, powered up to operation enabled by SDO.
  void enable(std::uint32_t accel = 1000, std::uint32_t decel = 2000, std::uint32_t qs = 4000) {
    boot();
    ASSERT_EQ(write(0x6060, 0, 3, 1), SdoAbortCode::none);
    ASSERT_EQ(write(0x6083, 0, accel, 4), SdoAbortCode::none);
    ASSERT_EQ(write(0x6084, 0, decel, 4), SdoAbortCode::none);
    ASSERT_EQ(write(0x6085, 0, qs, 4), SdoAbortCode::none);
    control(cw::kShutdown);
    control(cw::kSwitchOnCmd);
    control(cw::kEnableOperationCmd);
    ASSERT_EQ(drive.state(), DriveState::operation_enabled);
  }
  std::vector<Frame> sent_with_id(std::uint32_t id, std::size_t from = 0) const {
    std::vector<Frame> out;
    for (std::size_t i = from; i < rx.size(); ++i)
      if (rx[i].id == id) out.push_back(rx[i]);
    return out;
  }
};

TEST(DriveEmulator, BootsWithABootUpHeartbeatAfterItsBootTime) {
  Client c;
  c.run_ms(99);
  EXPECT_TRUE(c.rx.empty());
  EXPECT_FALSE(c.drive.booted());
  // An SDO before boot goes unanswered (the e-stop power-cut case).
  c.send(encode_sdo_upload_request(kId, 0x1000, 0));
  c.tick();
  ASSERT_EQ(c.rx.size(), 1u);
  const auto hb = decode_heartbeat(c.rx[0]);
  ASSERT_TRUE(hb.ok());
  EXPECT_EQ(hb.value.node_id, kId);
  EXPECT_EQ(hb.value.state, NmtState::boot_up);
  EXPECT_EQ(c.rx[0].stamp_ns, 100 * kMs);
  EXPECT_EQ(c.drive.nmt_state(), NmtState::pre_operational);
  EXPECT_EQ(c.drive.state(), DriveState::switch_on_disabled);
  EXPECT_EQ(decode_drive_state(c.drive.statusword()), DriveState::switch_on_disabled);
  EXPECT_EQ(c.read(0x1000, 0), 0x00020192u);
  c.run_ms(500);
  EXPECT_TRUE(c.sent_with_id(0x700 + kId, 1).empty());  // 0x1017 = 0: no heartbeat
}

TEST(DriveEmulator, SdoServerAnswersWithTheRightAbortCodes) {
  Client c;
  c.boot();
  EXPECT_EQ(c.write(0x2000, 0, 1, 1), SdoAbortCode::no_object);
  EXPECT_EQ(c.write(0x6083, 1, 1, 4), SdoAbortCode::no_subindex);
  EXPECT_EQ(c.write(0x6041, 0, 1, 2), SdoAbortCode::read_only);
  EXPECT_EQ(c.write(0x1000, 0, 1, 4), SdoAbortCode::read_only);
  EXPECT_EQ(c.write(0x6040, 0, 6, 4), SdoAbortCode::length_too_long);
  EXPECT_EQ(c.write(0x6083, 0, 6, 2), SdoAbortCode::length_too_short);
  EXPECT_EQ(c.write(0x6060, 0, 1, 1), SdoAbortCode::value_range);  // only profile velocity
  EXPECT_EQ(c.write(0x605A, 0, 3, 2), SdoAbortCode::value_range);
  EXPECT_EQ(c.write(0x6083, 0, 0, 4), SdoAbortCode::value_too_low);
  EXPECT_EQ(c.write(0x6083, 0, 200'000'000, 4), SdoAbortCode::value_too_high);
  EXPECT_EQ(c.write(0x1800, 2, 245, 1), SdoAbortCode::value_range);  // reserved type
  // Remap rules (CiA 301): mapping only while the PDO is invalid and sub 0 is 0.
  EXPECT_EQ(c.write(0x1A00, 0, 0, 1), SdoAbortCode::device_state);     // TPDO1 valid
  EXPECT_EQ(c.write(0x1800, 1, 0x190, 4), SdoAbortCode::value_range);  // valid -> other valid
  ASSERT_EQ(c.write(0x1800, 1, kPdoCobInvalid | 0x185, 4), SdoAbortCode::none);
  EXPECT_EQ(c.write(0x1A00, 1, 0x606C0020, 4), SdoAbortCode::device_state);  // sub 0 = 1
  ASSERT_EQ(c.write(0x1A00, 0, 0, 1), SdoAbortCode::none);
  EXPECT_EQ(c.write(0x1A00, 1, 0x60400010, 4), SdoAbortCode::not_mappable);  // an RPDO object
  EXPECT_EQ(c.write(0x1A00, 1, 0x60410020, 4), SdoAbortCode::not_mappable);  // wrong length
  EXPECT_EQ(c.write(0x1A00, 1, 0x20000008, 4), SdoAbortCode::no_object);
  for (std::uint8_t s = 1; s <= 3; ++s)
    ASSERT_EQ(c.write(0x1A00, s, 0x606C0020, 4), SdoAbortCode::none);
  EXPECT_EQ(c.write(0x1A00, 0, 3, 1), SdoAbortCode::pdo_too_long);  // 96 bits
  EXPECT_EQ(c.write(0x1A00, 0, 9, 1), SdoAbortCode::value_range);
  EXPECT_EQ(c.write(0x1A00, 0, 2, 1), SdoAbortCode::none);
  // In operational, PDO parameters are locked.
  c.nmt(NmtCommand::start);
  EXPECT_EQ(c.write(0x1800, 1, 0x185, 4), SdoAbortCode::device_state);
  EXPECT_EQ(c.write(0x1600, 0, 0, 1), SdoAbortCode::device_state);
  EXPECT_EQ(c.write(0x6083, 0, 500, 4), SdoAbortCode::none);  // others are not
  // Segmented and block transfers are not spoken.
  Frame seg = encode_sdo_download_request(kId, 0x6083, 0, 1, 4);
  seg.data[0] = 0x21;  // initiate, not expedited, size indicated
  const SdoMessage m = c.sdo(seg);
  EXPECT_EQ(m.command, SdoCommand::abort);
  EXPECT_EQ(m.abort, SdoAbortCode::bad_command);
  EXPECT_EQ(m.index, 0x6083);
  // A size-less expedited write takes the object's width.
  Frame unsized = encode_sdo_download_request(kId, 0x6084, 0, 777, 4);
  unsized.data[0] = 0x22;
  EXPECT_EQ(c.sdo(unsized).command, SdoCommand::download);
  EXPECT_EQ(c.read(0x6084, 0), 777u);
  EXPECT_EQ(c.drive.stats().sdo_aborts, 22u);
}

TEST(DriveEmulator, HeartbeatProducerFollows0x1017AndTheNmtState) {
  Client c;
  c.boot();
  ASSERT_EQ(c.write(0x1017, 0, 10, 2), SdoAbortCode::none);
  const std::size_t from = c.rx.size();
  c.run_ms(100);
  auto beats = c.sent_with_id(0x700 + kId, from);
  ASSERT_EQ(beats.size(), 10u);
  for (std::size_t i = 1; i < beats.size(); ++i)
    EXPECT_EQ(beats[i].stamp_ns - beats[i - 1].stamp_ns, 10 * kMs);
  EXPECT_EQ(beats.back().data[0], 0x7F);
  c.nmt(NmtCommand::start);
  c.run_ms(20);
  EXPECT_EQ(c.sent_with_id(0x700 + kId).back().data[0], 0x05);
  c.nmt(NmtCommand::stop);
  c.run_ms(20);
  EXPECT_EQ(c.sent_with_id(0x700 + kId).back().data[0], 0x04);
  // Stopped: SDOs are not served.
  const std::size_t n = c.rx.size();
  c.send(encode_sdo_upload_request(kId, 0x1000, 0));
  c.tick();
  EXPECT_TRUE(c.sent_with_id(0x580 + kId, n).empty());
  c.nmt(NmtCommand::enter_pre_operational);
  EXPECT_EQ(c.read(0x1017, 0), 10u);
}

TEST(DriveEmulator, ResetCommunicationAndResetNode) {
  Client c;
  c.boot();
  ASSERT_EQ(c.write(0x1017, 0, 10, 2), SdoAbortCode::none);
  ASSERT_EQ(c.write(0x6083, 0, 1234, 4), SdoAbortCode::none);
  c.control(cw::kShutdown);
  const std::size_t from = c.rx.size();
  c.nmt(NmtCommand::reset_communication);
  c.run_ms(10);
  const auto boots = c.sent_with_id(0x700 + kId, from);
  ASSERT_FALSE(boots.empty());
  EXPECT_EQ(boots[0].data[0], 0x00);
  EXPECT_EQ(c.read(0x1017, 0), 0u);     // communication objects back to defaults
  EXPECT_EQ(c.read(0x6083, 0), 1234u);  // application objects kept
  EXPECT_EQ(c.drive.state(), DriveState::ready_to_switch_on);
  c.nmt(NmtCommand::reset_node);
  c.run_ms(10);
  EXPECT_EQ(c.read(0x6083, 0), 1000u);
  EXPECT_EQ(c.drive.state(), DriveState::switch_on_disabled);
}

TEST(DriveEmulator, PowerStateMachineFollowsTheTransitionTable) {
  Client c;
  c.boot();
  auto state = [&] { return decode_drive_state(static_cast<std::uint16_t>(c.read(0x6041, 0))); };
  c.control(cw::kEnableOperationCmd);  // not a transition from switch on disabled
  EXPECT_EQ(state(), DriveState::switch_on_disabled);
  c.control(cw::kShutdown);  // 2
  EXPECT_EQ(state(), DriveState::ready_to_switch_on);
  c.control(cw::kDisableVoltage);  // 7
  EXPECT_EQ(state(), DriveState::switch_on_disabled);
  c.control(cw::kShutdown);
  c.control(cw::kSwitchOnCmd);  // 3
  EXPECT_EQ(state(), DriveState::switched_on);
  EXPECT_TRUE(c.drive.statusword() & sw::kVoltageEnabled);
  c.control(cw::kEnableOperationCmd);  // 4
  EXPECT_EQ(state(), DriveState::operation_enabled);
  c.control(cw::kDisableOperation);  // 5
  EXPECT_EQ(state(), DriveState::switched_on);
  c.control(cw::kShutdown);  // 6
  EXPECT_EQ(state(), DriveState::ready_to_switch_on);
  c.control(cw::kEnableOperationCmd);  // 3 + 4
  EXPECT_EQ(state(), DriveState::operation_enabled);
  c.control(cw::kShutdown);  // 8
  EXPECT_EQ(state(), DriveState::ready_to_switch_on);
  c.control(cw::kEnableOperationCmd);
  c.control(cw::kDisableVoltage);  // 9
  EXPECT_EQ(state(), DriveState::switch_on_disabled);
  c.control(cw::kShutdown);
  c.control(cw::kSwitchOnCmd);
  c.control(cw::kQuickStopCmd);  // 10
  EXPECT_EQ(state(), DriveState::switch_on_disabled);
  // Quick stop, option 2 (default): to switch on disabled once stopped (here at once).
  c.control(cw::kShutdown);
  c.control(cw::kEnableOperationCmd);
  c.control(cw::kQuickStopCmd);  // 11
  EXPECT_EQ(c.drive.state(), DriveState::quick_stop_active);
  c.tick();
  EXPECT_EQ(state(), DriveState::switch_on_disabled);  // 12, automatic
  // Option 6: stays in quick stop active, 16 back to enabled, 12 by disable voltage.
  ASSERT_EQ(c.write(0x605A, 0, 6, 2), SdoAbortCode::none);
  c.control(cw::kShutdown);
  c.control(cw::kEnableOperationCmd);
  c.control(cw::kQuickStopCmd);
  c.run_ms(5);
  EXPECT_EQ(state(), DriveState::quick_stop_active);
  EXPECT_FALSE(c.drive.statusword() & sw::kQuickStop);  // bit 5 low while quick stopping
  c.control(cw::kEnableOperationCmd);                   // 16
  EXPECT_EQ(state(), DriveState::operation_enabled);
  c.control(cw::kQuickStopCmd);
  c.control(cw::kDisableVoltage);  // 12
  EXPECT_EQ(state(), DriveState::switch_on_disabled);
  // A refused transition is just not made.
  c.drive.refuse_transition(2);
  c.control(cw::kShutdown);
  EXPECT_EQ(state(), DriveState::switch_on_disabled);
  c.drive.refuse_transition(0);
  c.control(cw::kShutdown);
  EXPECT_EQ(state(), DriveState::ready_to_switch_on);
}

TEST(DriveEmulator, ProfileVelocityRampsAndIntegratesPosition) {
  Client c;
  c.enable(1000, 2000);
  const std::int32_t p0 = c.drive.position_actual();
  const std::int64_t t0 = c.now;
  ASSERT_EQ(c.write(0x60FF, 0, 500, 4), SdoAbortCode::none);
  c.run_ms(249);  // the write acts from the step after its own
  EXPECT_EQ(c.now - t0, 250 * kMs);
  EXPECT_NEAR(c.drive.velocity_actual(), 250, 1);
  EXPECT_FALSE(c.drive.statusword() & sw::kTargetReached);
  c.run_ms(750);
  EXPECT_EQ(c.drive.velocity_actual(), 500);
  EXPECT_TRUE(c.drive.statusword() & sw::kTargetReached);
  // 0.5 s ramp (125 counts) + 0.5 s at 500 counts/s.
  EXPECT_NEAR(c.drive.position_actual() - p0, 125 + 250, 2);
  EXPECT_EQ(static_cast<std::int32_t>(c.read(0x606C, 0)), 500);
  // Reversal: down at the deceleration, then up at the acceleration.
  ASSERT_EQ(c.write(0x60FF, 0, static_cast<std::uint32_t>(-500), 4), SdoAbortCode::none);
  c.run_ms(249);  // 500 / 2000 s
  EXPECT_NEAR(c.drive.velocity_actual(), 0, 3);
  c.run_ms(250);
  EXPECT_NEAR(c.drive.velocity_actual(), -250, 3);
  c.run_ms(260);
  EXPECT_EQ(c.drive.velocity_actual(), -500);
  // Halt: to 0 at the deceleration, target kept.
  c.control(cw::kEnableOperationCmd | cw::kHalt);
  c.run_ms(250);
  EXPECT_EQ(c.drive.velocity_actual(), 0);
  EXPECT_EQ(c.drive.target_velocity(), -500);
  EXPECT_EQ(c.drive.state(), DriveState::operation_enabled);
  // No mode, no motion.
  ASSERT_EQ(c.write(0x6060, 0, 0, 1), SdoAbortCode::none);
  c.control(cw::kEnableOperationCmd);
  c.run_ms(100);
  EXPECT_EQ(c.drive.velocity_actual(), 0);
  EXPECT_EQ(static_cast<std::int8_t>(c.read(0x6061, 0)), 0);
}

TEST(DriveEmulator, QuickStopUsesTheQuickStopDeceleration) {
  Client c;
  c.enable(100000, 2000, 4000);
  ASSERT_EQ(c.write(0x60FF, 0, 1000, 4), SdoAbortCode::none);
  c.run_ms(20);
  ASSERT_EQ(c.drive.velocity_actual(), 1000);
  c.control(cw::kQuickStopCmd);
  c.run_ms(124);  // 1000 / 4000 = 250 ms in all
  EXPECT_NEAR(c.drive.velocity_actual(), 500, 5);
  EXPECT_EQ(c.drive.state(), DriveState::quick_stop_active);
  c.run_ms(130);
  EXPECT_EQ(c.drive.velocity_actual(), 0);
  EXPECT_EQ(c.drive.state(), DriveState::switch_on_disabled);
}

TEST(DriveEmulator, PdoMappingIsHonouredAndTpdosComeOnSync) {
  Client c;
  c.enable();
  // TPDO1 = velocity actual + statusword, every 2nd SYNC; RPDO1 = target velocity, at SYNC.
  const std::uint32_t tcob = 0x180 + kId, rcob = 0x200 + kId;
  for (auto [i, s, v, n] :
       std::vector<std::tuple<std::uint16_t, std::uint8_t, std::uint32_t, std::uint8_t>>{
           {0x1800, 1, kPdoCobInvalid | tcob, 4},
           {0x1800, 2, 2, 1},
           {0x1A00, 0, 0, 1},
           {0x1A00, 1, 0x606C0020, 4},
           {0x1A00, 2, 0x60410010, 4},
           {0x1A00, 0, 2, 1},
           {0x1800, 1, tcob, 4},
           {0x1400, 1, kPdoCobInvalid | rcob, 4},
           {0x1400, 2, 1, 1},
           {0x1600, 0, 0, 1},
           {0x1600, 1, 0x60FF0020, 4},
           {0x1600, 0, 1, 1},
           {0x1400, 1, rcob, 4}})
    ASSERT_EQ(c.write(i, s, v, n), SdoAbortCode::none) << std::hex << i << ":" << int(s);
  c.nmt(NmtCommand::start);
  const std::size_t from = c.rx.size();
  Frame rpdo;
  rpdo.id = rcob;
  ASSERT_TRUE(pack_le(rpdo, 0, 300, 4));
  c.send(rpdo);
  c.tick();
  EXPECT_EQ(c.drive.target_velocity(), 0);  // synchronous: waits for the SYNC
  for (int i = 0; i < 6; ++i) {
    c.send(encode_sync());
    c.tick();
  }
  EXPECT_EQ(c.drive.target_velocity(), 300);
  const auto tpdos = c.sent_with_id(tcob, from);
  ASSERT_EQ(tpdos.size(), 3u);
  std::uint32_t vel = 0, status = 0;
  ASSERT_EQ(tpdos.back().len, 6);
  ASSERT_TRUE(unpack_le(tpdos.back(), 0, 4, vel));
  ASSERT_TRUE(unpack_le(tpdos.back(), 4, 2, status));
  EXPECT_GT(static_cast<std::int32_t>(vel), 0);
  EXPECT_EQ(decode_drive_state(static_cast<std::uint16_t>(status)), DriveState::operation_enabled);
  EXPECT_TRUE(c.sent_with_id(0x280 + kId, from).empty());  // TPDO2 invalid by default
  // An RPDO shorter than its mapping is dropped and reported.
  Frame shortp;
  shortp.id = rcob;
  shortp.len = 2;
  c.send(shortp);
  c.send(encode_sync());
  c.tick();
  EXPECT_EQ(c.drive.target_velocity(), 300);
  EXPECT_EQ(c.drive.stats().pdo_length_errors, 1u);
  const auto emcys = c.sent_with_id(0x080 + kId, from);
  ASSERT_EQ(emcys.size(), 1u);
  EXPECT_EQ(decode_emcy(emcys[0]).value.code, emcy::kPdoLength);
}

TEST(DriveEmulator, InjectedFaultStaysUntilTheCauseIsClearedAndAResetEdgeComes) {
  Client c;
  c.enable(1000, 2000, 4000);
  ASSERT_EQ(c.write(0x60FF, 0, 400, 4), SdoAbortCode::none);
  c.run_ms(500);
  const std::size_t from = c.rx.size();
  c.drive.inject_fault(0x2310);
  c.tick();
  const auto emcys = c.sent_with_id(0x080 + kId, from);
  ASSERT_EQ(emcys.size(), 1u);
  const auto e = decode_emcy(emcys[0]);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e.value.code, 0x2310);
  EXPECT_EQ(e.value.error_register, emcy::kRegGeneric | emcy::kRegCurrent);
  EXPECT_EQ(c.drive.state(), DriveState::fault_reaction_active);
  c.run_ms(100);  // 400 / 4000 s on the quick-stop ramp
  EXPECT_EQ(c.drive.velocity_actual(), 0);
  EXPECT_EQ(c.drive.state(), DriveState::fault);
  EXPECT_EQ(c.read(0x603F, 0), 0x2310u);
  EXPECT_EQ(c.read(0x1001, 0), 0x03u);
  c.control(cw::kDisableVoltage);
  c.control(cw::kFaultResetCmd);
  EXPECT_EQ(c.drive.state(), DriveState::fault);  // the cause persists
  c.drive.clear_fault_cause();
  c.control(cw::kFaultResetCmd);
  EXPECT_EQ(c.drive.state(), DriveState::fault);  // no edge: bit 7 was already high
  c.control(cw::kDisableVoltage);
  const std::size_t before_reset = c.rx.size();
  c.control(cw::kFaultResetCmd);
  EXPECT_EQ(c.drive.state(), DriveState::switch_on_disabled);
  EXPECT_EQ(c.read(0x603F, 0), 0u);
  const auto reset = c.sent_with_id(0x080 + kId, before_reset);
  ASSERT_EQ(reset.size(), 1u);
  EXPECT_EQ(decode_emcy(reset[0]).value.code, emcy::kErrorReset);
}

TEST(DriveEmulator, HeartbeatConsumerFaultsAndStopsWhenTheMasterGoesSilent) {
  Client c;
  c.enable(1000, 2000, 4000);
  ASSERT_EQ(c.write(0x1016, 1, consumer_heartbeat_entry(127, 50), 4), SdoAbortCode::none);
  c.nmt(NmtCommand::start);
  ASSERT_EQ(c.write(0x60FF, 0, 400, 4), SdoAbortCode::none);
  c.run_ms(300);  // no master heartbeat yet: monitoring is not armed
  EXPECT_EQ(c.drive.state(), DriveState::operation_enabled);
  std::int64_t last = 0;
  for (int i = 0; i < 10; ++i) {
    c.send(encode_heartbeat(127, NmtState::operational));
    last = c.now;
    c.run_ms(20);
  }
  EXPECT_EQ(c.drive.state(), DriveState::operation_enabled);
  const std::size_t from = c.rx.size();
  c.run_ms(60);
  const auto emcys = c.sent_with_id(0x080 + kId, from);
  ASSERT_EQ(emcys.size(), 1u);
  EXPECT_EQ(decode_emcy(emcys[0]).value.code, emcy::kHeartbeat);
  EXPECT_GT(emcys[0].stamp_ns - last, 50 * kMs);
  EXPECT_LE(emcys[0].stamp_ns - last, 52 * kMs);
  EXPECT_EQ(c.drive.nmt_state(), NmtState::pre_operational);
  EXPECT_TRUE(is_fault(c.drive.state()));
  EXPECT_EQ(c.drive.stats().consumer_timeouts, 1u);
  c.run_ms(100);
  EXPECT_EQ(c.drive.velocity_actual(), 0);
  // Heartbeats back: the cause is gone, a fault reset clears the fault.
  c.send(encode_heartbeat(127, NmtState::operational));
  c.tick();
  EXPECT_FALSE(c.drive.fault_cause_active());
  c.control(cw::kDisableVoltage);
  c.control(cw::kFaultResetCmd);
  EXPECT_EQ(c.drive.state(), DriveState::switch_on_disabled);
}

TEST(DriveEmulator, SilencePowerCycleAndStall) {
  Client c;
  c.enable();
  ASSERT_EQ(c.write(0x1017, 0, 10, 2), SdoAbortCode::none);
  ASSERT_EQ(c.write(0x60FF, 0, 300, 4), SdoAbortCode::none);
  c.run_ms(400);
  c.drive.go_silent(true);
  std::size_t from = c.rx.size();
  c.send(encode_sdo_upload_request(kId, 0x1000, 0));
  c.run_ms(100);
  EXPECT_EQ(c.rx.size(), from);               // nothing out
  EXPECT_EQ(c.drive.velocity_actual(), 300);  // the power stage runs on
  c.drive.go_silent(false);
  c.run_ms(20);
  EXPECT_FALSE(c.sent_with_id(0x700 + kId, from).empty());
  EXPECT_TRUE(c.sent_with_id(0x580 + kId, from).empty());  // the request was not queued
  // Power cycle: silence for the boot time, then a fresh drive.
  c.drive.power_cycle(c.now);
  EXPECT_EQ(c.drive.velocity_actual(), 0);
  from = c.rx.size();
  c.run_ms(99);
  EXPECT_EQ(c.rx.size(), from);
  c.tick();
  const auto boots = c.sent_with_id(0x700 + kId, from);
  ASSERT_EQ(boots.size(), 1u);
  EXPECT_EQ(boots[0].data[0], 0x00);
  EXPECT_EQ(c.read(0x1017, 0), 0u);
  EXPECT_EQ(c.read(0x60FF, 0), 0u);
  EXPECT_EQ(c.drive.position_actual(), 0);
  // Stall: requests are dropped until the given time.
  c.drive.stall_sdo_until(c.now + 30 * kMs);
  from = c.rx.size();
  c.send(encode_sdo_upload_request(kId, 0x1000, 0));
  c.run_ms(40);
  EXPECT_TRUE(c.sent_with_id(0x580 + kId, from).empty());
  EXPECT_EQ(c.read(0x1000, 0), 0x00020192u);
}

TEST(DriveEmulator, BadConfigThrows) {
  InprocBus bus;
  auto& ep = bus.attach();
  DriveEmulatorConfig bad = config();
  bad.node_id = 0;
  EXPECT_THROW(DriveEmulator(ep, bad), std::invalid_argument);
  bad = config();
  bad.max_acceleration = 0;
  EXPECT_THROW(DriveEmulator(ep, bad), std::invalid_argument);
}

TEST(DriveEmulator, NoHeapAllocationInStep) {
  ASSERT_EQ(probe_news(), 2);
  Client c;
  c.enable();
  ASSERT_EQ(c.write(0x1017, 0, 10, 2), SdoAbortCode::none);
  c.nmt(NmtCommand::start);
  const Frame sync = encode_sync();
  const Frame rpdo = encode_drive_command(kId, DriveCommandPdo{cw::kEnableOperationCmd, 200});
  const Allocations a = count_allocations([&] {
    for (int i = 0; i < 300; ++i) {
      c.me.send(rpdo);
      c.me.send(sync);
      c.now += kMs;
      c.drive.step(c.now);
      Frame f;
      while (c.me.receive(f)) {
      }
    }
    c.drive.inject_fault(0x4310);
    c.drive.step(c.now + kMs);
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
}

}  // namespace
