// Cia402Master against two DriveEmulators on the in-process bus, in simulated time advanced
// 1 ms per step (master, then left, then right, as the simulator will pump them). A third
// endpoint sniffs every frame with the bus clock's stamp, so that tests assert on the wire.
#include "drivers/can/cia402_master.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "drivers/can/canopen_codec.hpp"
#include "drivers/can/cia402_drive_emulator.hpp"
#include "drivers/can/inproc_bus.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers::can;

constexpr std::int64_t kMs = 1'000'000;
constexpr double kCountsPerM = 10000;

MasterConfig test_config() {
  MasterConfig c;
  c.counts_per_m = kCountsPerM;
  return c;
}

DriveEmulatorConfig emu_config(std::uint8_t id) {
  DriveEmulatorConfig c;
  c.node_id = id;
  c.boot_time_ns = 100 * kMs;
  return c;
}

// Drops the sends it is told to, as a full SocketCAN tx queue does (ENOBUFS).
class DroppingTransport final : public Transport {
 public:
  explicit DroppingTransport(Transport& inner) : inner_(inner) {}
  SendResult send(const Frame& f) override {
    if (drop_every_ > 0 && ++n_ % drop_every_ == 0) return SendResult::queue_full;
    if (drop_next_ > 0) {
      --drop_next_;
      return SendResult::queue_full;
    }
    return inner_.send(f);
  }
  bool receive(Frame& out) override { return inner_.receive(out); }
  TransportStats stats() const override { return inner_.stats(); }
  int drop_every_ = 0, drop_next_ = 0;

 private:
  Transport& inner_;
  long n_ = 0;
};

struct Rig {
  std::int64_t now = 0;
  InprocBus bus{[this] { return now; }};
  InprocBus::Endpoint& master_ep = bus.attach();
  InprocBus::Endpoint& left_ep = bus.attach();
  InprocBus::Endpoint& right_ep = bus.attach();
  InprocBus::Endpoint& sniff_ep = bus.attach(1024);
  DroppingTransport master_tx{master_ep};
  DriveEmulator left;
  DriveEmulator right;
  Cia402Master master;
  std::vector<Frame> wire;
  bool sniff = true, step_master = true;

  explicit Rig(const MasterConfig& mc = test_config(),
               const DriveEmulatorConfig& lc = emu_config(1),
               const DriveEmulatorConfig& rc = emu_config(2))
      : left(left_ep, lc), right(right_ep, rc), master(master_tx, mc) {
    wire.reserve(200000);
  }
  void tick() {
    now += kMs;
    if (step_master) master.step(now);
    left.step(now);
    right.step(now);
    Frame f;
    while (sniff_ep.receive(f))
      if (sniff) wire.push_back(f);
  }
  void run_ms(int ms) {
    for (int i = 0; i < ms; ++i) tick();
  }
  bool run_until(const std::function<bool()>& done, int max_ms) {
    for (int i = 0; i < max_ms; ++i) {
      if (done()) return true;
      tick();
    }
    return done();
  }
  bool bring_up(int max_ms = 2000) {
    master.start(now);
    return run_until([&] { return master.state() == MasterState::operational; }, max_ms);
  }
  std::string detail() const { return std::string(master.fault_detail()); }
};

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// The SDO download requests seen for (node, index, sub), in order.
std::vector<std::uint32_t> writes(const std::vector<Frame>& wire, std::uint8_t node,
                                  std::uint16_t index, std::uint8_t sub) {
  std::vector<std::uint32_t> out;
  for (const Frame& f : wire) {
    if (f.id != kCobSdoRequest + node) continue;
    const auto m = decode_sdo_request(f);
    if (m.ok() && m.value.command == SdoCommand::download && m.value.index == index &&
        m.value.subindex == sub)
      out.push_back(m.value.value);
  }
  return out;
}

std::size_t first_index(const std::vector<Frame>& wire, const std::function<bool(const Frame&)>& p,
                        std::size_t from = 0) {
  for (std::size_t i = from; i < wire.size(); ++i)
    if (p(wire[i])) return i;
  return wire.size();
}

TEST(Cia402MasterConfig, BadFieldsThrowNamingTheField) {
  auto expect_throw = [](const std::function<void(MasterConfig&)>& edit, const std::string& field) {
    MasterConfig c = test_config();
    edit(c);
    try {
      validate(c);
      ADD_FAILURE() << "no throw for " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_TRUE(contains(e.what(), field)) << e.what();
    }
  };
  expect_throw([](MasterConfig& c) { c.counts_per_m = 0; }, "counts_per_m");
  expect_throw([](MasterConfig& c) { c.right.node_id = c.left.node_id; }, "right.node_id");
  expect_throw([](MasterConfig& c) { c.master_node_id = 128; }, "master_node_id");
  expect_throw([](MasterConfig& c) { c.drive_heartbeat_period_ns = 20'500'000; },
               "drive_heartbeat_period_ns");
  expect_throw([](MasterConfig& c) { c.drive_heartbeat_timeout_ns = c.drive_heartbeat_period_ns; },
               "drive_heartbeat_timeout_ns");
  expect_throw([](MasterConfig& c) { c.drive_consumer_time_ns = 10 * kMs; },
               "drive_consumer_time_ns");
  expect_throw([](MasterConfig& c) { c.acceleration_mps2 = -1; }, "acceleration_mps2");
  expect_throw([](MasterConfig& c) { c.sdo_retries = -1; }, "sdo_retries");
  expect_throw([](MasterConfig& c) { c.step_timeout_ns = c.cycle_period_ns; }, "step_timeout_ns");
  EXPECT_NO_THROW(validate(test_config()));
  InprocBus bus;
  EXPECT_THROW(Cia402Master(bus.attach(), MasterConfig{}), std::invalid_argument);  // no counts
}

TEST(Cia402Master, BringUpReachesOperationalWithTheExpectedFrames) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up()) << to_string(rig.master.state()) << ": " << rig.detail();
  EXPECT_LT(rig.now, 300 * kMs);  // 100 ms boot, ~35 SDO round trips, 3 enable steps
  rig.run_ms(50);
  const auto& w = rig.wire;
  // NMT reset communication to each drive first.
  ASSERT_GE(w.size(), 2u);
  std::size_t nmt_resets = 0;
  for (const Frame& f : w) {
    const auto m = decode_nmt(f);
    if (m.ok() && m.value.command == NmtCommand::reset_communication) ++nmt_resets;
  }
  EXPECT_EQ(nmt_resets, 2u);
  for (std::uint8_t node : {1, 2}) {
    const std::size_t boot = first_index(w, [&](const Frame& f) {
      const auto h = decode_heartbeat(f);
      return h.ok() && h.value.node_id == node && h.value.state == NmtState::boot_up;
    });
    ASSERT_LT(boot, w.size()) << "no boot-up from node " << int(node);
    // Every SDO request is answered, none with an abort.
    std::size_t requests = 0, answers = 0;
    for (const Frame& f : w) {
      if (f.id == kCobSdoRequest + node) ++requests;
      if (f.id == kCobSdoResponse + node) {
        const auto m = decode_sdo_response(f);
        ASSERT_TRUE(m.ok());
        EXPECT_NE(m.value.command, SdoCommand::abort) << std::hex << m.value.index;
        ++answers;
      }
    }
    EXPECT_GE(requests, 30u);
    EXPECT_EQ(requests, answers);
    EXPECT_EQ(writes(w, node, 0x1017, 0), std::vector<std::uint32_t>{20});
    EXPECT_EQ(writes(w, node, 0x1016, 1), std::vector<std::uint32_t>{(127u << 16) | 60u});
    EXPECT_EQ(writes(w, node, 0x6060, 0), std::vector<std::uint32_t>{3});
    EXPECT_EQ(writes(w, node, 0x6083, 0), std::vector<std::uint32_t>{10000});
    EXPECT_EQ(writes(w, node, 0x6084, 0), std::vector<std::uint32_t>{15000});
    EXPECT_EQ(writes(w, node, 0x6085, 0), std::vector<std::uint32_t>{30000});
    // The remap sequence: invalidate, sub 0 = 0, entries, sub 0 = N, validate.
    const std::uint32_t rpdo = 0x200u + node, tpdo1 = 0x180u + node, tpdo2 = 0x280u + node;
    EXPECT_EQ(writes(w, node, 0x1400, 1),
              (std::vector<std::uint32_t>{rpdo | kPdoCobInvalid, rpdo}));
    EXPECT_EQ(writes(w, node, 0x1600, 0), (std::vector<std::uint32_t>{0, 2}));
    EXPECT_EQ(writes(w, node, 0x1600, 1), std::vector<std::uint32_t>{0x60400010});
    EXPECT_EQ(writes(w, node, 0x1600, 2), std::vector<std::uint32_t>{0x60FF0020});
    EXPECT_EQ(writes(w, node, 0x1800, 1),
              (std::vector<std::uint32_t>{tpdo1 | kPdoCobInvalid, tpdo1}));
    EXPECT_EQ(writes(w, node, 0x1800, 2), std::vector<std::uint32_t>{1});
    EXPECT_EQ(writes(w, node, 0x1A00, 1), std::vector<std::uint32_t>{0x60410010});
    EXPECT_EQ(writes(w, node, 0x1A00, 2), std::vector<std::uint32_t>{0x606C0020});
    EXPECT_EQ(writes(w, node, 0x1A01, 1), std::vector<std::uint32_t>{0x60640020});
    EXPECT_EQ(writes(w, node, 0x1801, 1),
              (std::vector<std::uint32_t>{tpdo2 | kPdoCobInvalid, tpdo2}));
    // NMT start only after the last SDO answer.
    std::size_t last_sdo = 0;
    for (std::size_t i = 0; i < w.size(); ++i)
      if (w[i].id == kCobSdoResponse + node) last_sdo = i;
    const std::size_t start = first_index(w, [&](const Frame& f) {
      const auto m = decode_nmt(f);
      return m.ok() && m.value.command == NmtCommand::start && m.value.node_id == node;
    });
    EXPECT_LT(boot, last_sdo);
    EXPECT_LT(last_sdo, start);
  }
  // The drives hold the configuration.
  std::uint32_t v = 0;
  ASSERT_TRUE(rig.right.read_object(0x1A00, 2, v));
  EXPECT_EQ(v, 0x606C0020u);
  EXPECT_EQ(rig.left.nmt_state(), NmtState::operational);
  EXPECT_EQ(rig.left.state(), DriveState::operation_enabled);
  EXPECT_EQ(rig.right.state(), DriveState::operation_enabled);
  // The cycle: RPDO1 to both, then SYNC, every 10 ms; both drives answer TPDO1 and TPDO2.
  std::vector<std::int64_t> syncs;
  for (std::size_t i = 0; i < w.size(); ++i) {
    if (w[i].id != kCobSync) continue;
    syncs.push_back(w[i].stamp_ns);
    ASSERT_GE(i, 2u);
    EXPECT_TRUE((w[i - 1].id == 0x202 && w[i - 2].id == 0x201)) << i;
    const Frame& rpdo = w[i - 2];
    ASSERT_EQ(rpdo.len, 6);
  }
  ASSERT_GE(syncs.size(), 5u);
  for (std::size_t i = 1; i < syncs.size(); ++i) EXPECT_EQ(syncs[i] - syncs[i - 1], 10 * kMs);
  std::vector<std::size_t> sync_at;
  for (std::size_t i = 0; i < w.size(); ++i)
    if (w[i].id == kCobSync) sync_at.push_back(i);
  int tpdos = 0;  // between the last two SYNCs: the answers to the first of them
  for (std::size_t i = sync_at[sync_at.size() - 2]; i < sync_at.back(); ++i)
    if (w[i].id == 0x181 || w[i].id == 0x182 || w[i].id == 0x281 || w[i].id == 0x282) ++tpdos;
  EXPECT_EQ(tpdos, 4);
  EXPECT_GT(rig.master.newest_tpdo_ns(), rig.now - 11 * kMs);
  EXPECT_EQ(rig.master.drive(Side::left).state, DriveState::operation_enabled);
  EXPECT_TRUE(rig.master.drive(Side::right).heartbeat_seen);
  EXPECT_EQ(rig.master.drive(Side::right).nmt_state, NmtState::operational);
  EXPECT_EQ(rig.master.stats().sdo_timeouts, 0u);
}

TEST(Cia402Master, CommandedSpeedFollowsTheRampAndOdometryMatches) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  const double travel0_l = rig.master.travel_m(Side::left);
  const double travel0_r = rig.master.travel_m(Side::right);
  ASSERT_TRUE(rig.master.command(0.5, 0.5));
  const std::int64_t t0 = rig.now;
  // Profile acceleration 1 m/s^2: 0.25 m/s after 250 ms (+ one cycle of latency at most).
  rig.run_ms(250);
  EXPECT_NEAR(rig.master.speed_mps(Side::left), 0.25, 0.015);
  EXPECT_NEAR(rig.master.speed_mps(Side::right), 0.25, 0.015);
  EXPECT_GT(rig.left.velocity_actual(), 0);
  EXPECT_LT(rig.right.velocity_actual(), 0);  // mirrored: forward is negative counts
  rig.run_ms(450);
  EXPECT_NEAR(rig.master.speed_mps(Side::left), 0.5, 1e-4);
  EXPECT_NEAR(rig.master.speed_mps(Side::right), 0.5, 1e-4);
  EXPECT_EQ(rig.right.velocity_actual(), -5000);
  // Odometry: 0.5 a t^2 up to 0.5 s, then 0.5 m/s; the command reached the drives <= 10 ms
  // late and the last TPDO2 is <= 10 ms old.
  const double t = static_cast<double>(rig.now - t0) * 1e-9;
  const double expected = 0.125 + 0.5 * (t - 0.5);
  for (Side side : {Side::left, Side::right}) {
    const double travel = rig.master.travel_m(side) - (side == Side::left ? travel0_l : travel0_r);
    EXPECT_NEAR(travel, expected, 0.5 * 0.010 + 0.5 * 0.010 + 1e-3) << int(side);
  }
  // The master's travel is the drives' own position, sign-corrected.
  EXPECT_NEAR(rig.master.travel_m(Side::right) - travel0_r,
              -rig.right.position_actual() / kCountsPerM, 0.5 * 0.010 + 1e-3);
  EXPECT_EQ(rig.master.drive(Side::left).position_actual,
            rig.master.drive(Side::left).position_actual);
  // Turning on the spot, and clamping to max_speed_mps (1.5).
  ASSERT_TRUE(rig.master.command(-0.3, 0.3));
  rig.run_ms(1000);
  EXPECT_NEAR(rig.master.speed_mps(Side::left), -0.3, 1e-4);
  EXPECT_NEAR(rig.master.speed_mps(Side::right), 0.3, 1e-4);
  EXPECT_EQ(rig.right.velocity_actual(), -3000);
  ASSERT_TRUE(rig.master.command(7.0, -7.0));
  rig.run_ms(20);
  EXPECT_EQ(rig.left.target_velocity(), 15000);
  EXPECT_EQ(rig.right.target_velocity(), 15000);  // -1.5 m/s, mirrored
}

TEST(Cia402Master, CommandBeforeOperationalIsIgnoredAndCounted) {
  Rig rig;
  EXPECT_FALSE(rig.master.command(0.5, 0.5));  // idle
  rig.master.start(rig.now);
  int ignored = 1;
  while (rig.master.state() != MasterState::operational && rig.now < 2000 * kMs) {
    EXPECT_FALSE(rig.master.command(0.5, 0.5)) << to_string(rig.master.state());
    ++ignored;
    rig.tick();
  }
  ASSERT_EQ(rig.master.state(), MasterState::operational);
  EXPECT_EQ(rig.master.stats().commands_ignored, static_cast<std::uint64_t>(ignored));
  rig.run_ms(100);
  EXPECT_EQ(rig.left.target_velocity(), 0);
  EXPECT_EQ(rig.right.target_velocity(), 0);
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.left.position_actual(), 0);
  EXPECT_EQ(rig.right.position_actual(), 0);
}

TEST(Cia402Master, BootTimeoutNamesTheNode) {
  MasterConfig mc = test_config();
  mc.boot_timeout_ns = 300 * kMs;
  DriveEmulatorConfig rc = emu_config(2);
  rc.boot_time_ns = 5000 * kMs;  // still booting when the master gives up
  Rig rig(mc, emu_config(1), rc);
  rig.master.start(rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 1000));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::boot_timeout);
  EXPECT_TRUE(contains(rig.detail(), "node 2 (right)")) << rig.detail();
  EXPECT_GE(rig.now, 300 * kMs);
  EXPECT_LE(rig.now, 302 * kMs);
}

TEST(Cia402Master, EnableStepTimeoutNamesTheStepTheDriveAndItsState) {
  Rig rig;
  rig.left.refuse_transition(3);  // ready to switch on -> switched on
  rig.master.start(rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 3000));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::enable_timeout);
  const std::string d = rig.detail();
  EXPECT_TRUE(contains(d, "'switch on'")) << d;
  EXPECT_TRUE(contains(d, "node 1 (left)")) << d;
  EXPECT_TRUE(contains(d, "'ready to switch on'")) << d;
  EXPECT_EQ(decode_drive_state(static_cast<std::uint16_t>(rig.master.fault_code())),
            DriveState::ready_to_switch_on);
  // The right drive reached operation enabled meanwhile and is quick-stopped now.
  rig.run_ms(30);
  EXPECT_NE(rig.right.state(), DriveState::operation_enabled);
}

TEST(Cia402Master, DriveFaultQuickStopsBothAndResetRecoversOnlyOnceTheCauseIsCleared) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  ASSERT_TRUE(rig.master.command(0.5, 0.5));
  rig.run_ms(700);
  rig.left.inject_fault(emcy::kOverCurrent);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 20));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::drive_fault);
  EXPECT_EQ(rig.master.fault_code(), 0x2310u);
  EXPECT_TRUE(contains(rig.detail(), "node 1 (left)")) << rig.detail();
  EXPECT_TRUE(contains(rig.detail(), "over-current")) << rig.detail();
  EXPECT_EQ(rig.master.drive(Side::left).last_emcy_code, 0x2310);
  EXPECT_EQ(rig.master.stats().emcys, 1u);
  rig.run_ms(2);
  EXPECT_EQ(rig.right.controlword(), cw::kQuickStopCmd);
  EXPECT_EQ(rig.right.state(), DriveState::quick_stop_active);
  // Quick-stop deceleration 3 m/s^2: 0.5 m/s is gone in ~167 ms.
  rig.run_ms(200);
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.right.velocity_actual(), 0);
  EXPECT_EQ(rig.left.state(), DriveState::fault);
  EXPECT_FALSE(rig.master.command(0.5, 0.5));
  // A reset while the cause persists fails at the fault-reset step.
  ASSERT_TRUE(rig.master.reset_fault(rig.now));
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 1000));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::enable_timeout);
  EXPECT_TRUE(contains(rig.detail(), "'fault reset'")) << rig.detail();
  EXPECT_TRUE(contains(rig.detail(), "'fault'")) << rig.detail();
  EXPECT_EQ(rig.left.state(), DriveState::fault);
  // Cause cleared: the reset goes through and both drives are enabled again, at standstill.
  rig.left.clear_fault_cause();
  ASSERT_TRUE(rig.master.reset_fault(rig.now));
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 1000))
      << rig.detail();
  EXPECT_EQ(rig.left.state(), DriveState::operation_enabled);
  EXPECT_EQ(rig.right.state(), DriveState::operation_enabled);
  EXPECT_EQ(rig.left.target_velocity(), 0);
  EXPECT_EQ(rig.master.drive(Side::left).last_emcy_code, 0);  // the drive's error reset
  ASSERT_TRUE(rig.master.command(0.2, 0.2));
  rig.run_ms(400);
  EXPECT_NEAR(rig.master.speed_mps(Side::left), 0.2, 1e-4);
}

TEST(Cia402Master, StatuswordFaultWithoutEmcyFaultsToo) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  rig.left.inject_fault(0x4310);
  rig.left.go_silent(true);  // the EMCY is lost...
  rig.run_ms(1);
  rig.left.go_silent(false);  // ...the statusword tells
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 30));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::drive_fault);
  EXPECT_EQ(rig.master.fault_code(), 0u);
  EXPECT_TRUE(contains(rig.detail(), "shows fault")) << rig.detail();
  EXPECT_TRUE(contains(rig.detail(), "node 1 (left)")) << rig.detail();
}

TEST(Cia402Master, LostDriveHeartbeatStopsTheOtherDriveWithin100ms) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  ASSERT_TRUE(rig.master.command(0.5, 0.5));
  rig.run_ms(700);
  const std::size_t from = rig.wire.size();
  rig.left.go_silent(true);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 200));
  rig.run_ms(5);
  std::int64_t last_beat = -1, stop_sent = -1;
  for (std::size_t i = 0; i < rig.wire.size(); ++i) {
    const Frame& f = rig.wire[i];
    if (f.id == kCobHeartbeat + 1) last_beat = f.stamp_ns;
    if (i >= from && f.id == kCobRpdo1 + 2 && stop_sent < 0) {
      const auto m = decode_drive_command(f, 2);
      if (m.ok() && m.value.controlword == cw::kQuickStopCmd) stop_sent = f.stamp_ns;
    }
  }
  ASSERT_GT(last_beat, 0);
  ASSERT_GT(stop_sent, last_beat);
  EXPECT_LE(stop_sent - last_beat, 100 * kMs);
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::heartbeat_lost);
  EXPECT_EQ(rig.master.fault_code(), 0x8130u);
  EXPECT_TRUE(contains(rig.detail(), "node 1 (left)")) << rig.detail();
  EXPECT_FALSE(rig.master.drive(Side::left).heartbeat_seen);
  EXPECT_EQ(rig.master.stats().heartbeat_losses, 1u);
  rig.run_ms(300);
  EXPECT_EQ(rig.right.velocity_actual(), 0);
  // Back on the bus: reset_fault runs the whole bring-up again.
  rig.left.go_silent(false);
  ASSERT_TRUE(rig.master.reset_fault(rig.now));
  EXPECT_EQ(rig.master.state(), MasterState::booting);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 2000))
      << rig.detail();
}

TEST(Cia402Master, SilentMasterMakesTheDrivesStopThemselves) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  ASSERT_TRUE(rig.master.command(0.5, 0.5));
  rig.run_ms(700);
  rig.step_master = false;  // the firmware hangs
  std::int64_t last_master_beat = 0;
  for (const Frame& f : rig.wire)
    if (f.id == kCobHeartbeat + 127) last_master_beat = f.stamp_ns;
  rig.run_ms(70);
  for (DriveEmulator* e : {&rig.left, &rig.right}) {
    EXPECT_TRUE(is_fault(e->state())) << to_string(e->state());
    EXPECT_EQ(e->error_code(), emcy::kHeartbeat);
    EXPECT_EQ(e->nmt_state(), NmtState::pre_operational);
  }
  bool emcy_seen = false;
  for (const Frame& f : rig.wire) {
    const auto e = decode_emcy(f);
    if (e.ok() && e.value.code == emcy::kHeartbeat) {
      emcy_seen = true;
      EXPECT_LE(f.stamp_ns - last_master_beat, 62 * kMs);
    }
  }
  EXPECT_TRUE(emcy_seen);
  rig.run_ms(200);
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.right.velocity_actual(), 0);
  // The firmware comes back: it sees the EMCYs, and a reset brings everything up again.
  rig.step_master = true;
  rig.run_ms(5);
  EXPECT_EQ(rig.master.state(), MasterState::fault);
  ASSERT_TRUE(rig.master.reset_fault(rig.now));
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 2000))
      << rig.detail();
}

TEST(Cia402Master, BusOffFaultsAndRestartRecoversToOperational) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  ASSERT_TRUE(rig.master.command(0.3, 0.3));
  rig.run_ms(100);
  rig.bus.bus_off();
  rig.run_ms(200);
  EXPECT_EQ(rig.master.state(), MasterState::fault);
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::bus_off);
  EXPECT_EQ(rig.detail(), "bus-off");
  EXPECT_EQ(rig.master.stats().bus_offs, 1u);
  EXPECT_GE(rig.master.stats().error_frames, 1u);
  // The drives lost the master's heartbeat meanwhile and stopped.
  EXPECT_TRUE(is_fault(rig.left.state()));
  rig.bus.restart();
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 2000))
      << to_string(rig.master.state()) << ": " << rig.detail();
  EXPECT_EQ(rig.master.stats().bus_recoveries, 1u);
  EXPECT_EQ(rig.left.state(), DriveState::operation_enabled);
  EXPECT_EQ(rig.left.target_velocity(), 0);  // no old speed after recovery
}

// The in-process bus makes no controller frames but bus-off ones: a transport that hands the
// master one kErrCrtl frame stands in for SocketCAN.
TEST(Cia402Master, ControllerOverflowIsCountedNotFatal) {
  struct Feed final : Transport {
    Frame f;
    bool pending = true;
    SendResult send(const Frame&) override { return SendResult::sent; }
    bool receive(Frame& out) override {
      if (!pending) return false;
      pending = false;
      out = f;
      return true;
    }
    TransportStats stats() const override { return {}; }
  } feed;
  feed.f.error = true;
  feed.f.id = kErrCrtl;
  feed.f.len = 8;
  feed.f.data[1] = kCrtlRxOverflow;
  Cia402Master m(feed, test_config());
  m.start(0);
  m.step(kMs);
  EXPECT_EQ(m.stats().error_frames, 1u);
  EXPECT_EQ(m.stats().crtl_overflows, 1u);
  EXPECT_EQ(m.state(), MasterState::booting);
}

TEST(Cia402Master, SdoAbortIsSurfacedWithCodeAndName) {
  DriveEmulatorConfig lc = emu_config(1);
  lc.max_acceleration = 5000;  // the master writes 10000 counts/s^2
  Rig rig(test_config(), lc);
  rig.master.start(rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 1000));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::sdo_abort);
  EXPECT_EQ(rig.master.fault_code(), 0x06090031u);
  const std::string d = rig.detail();
  EXPECT_TRUE(contains(d, "0x06090031")) << d;
  EXPECT_TRUE(contains(d, "value of parameter written too high")) << d;
  EXPECT_TRUE(contains(d, "writing 0x6083:0x00 on node 1 (left)")) << d;
  EXPECT_EQ(rig.master.stats().sdo_aborts, 1u);
}

TEST(Cia402Master, SdoTimeoutIsRetriedThenFaults) {
  {
    Rig rig;
    rig.left.stall_sdo_until(140 * kMs);  // the first request (at boot, ~100 ms) is lost
    ASSERT_TRUE(rig.bring_up()) << rig.detail();
    EXPECT_EQ(rig.master.stats().sdo_timeouts, 1u);
  }
  Rig rig;
  rig.left.stall_sdo_until(10'000 * kMs);
  rig.master.start(rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 1000));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::sdo_timeout);
  EXPECT_EQ(rig.master.stats().sdo_timeouts, 3u);  // first try + 2 retries
  EXPECT_TRUE(
      contains(rig.detail(), "SDO timeout reading 0x1000:0x00 on node 1 (left) after 3 tries"))
      << rig.detail();
  // The client aborted each timed-out transfer with 0x05040000.
  int aborts = 0;
  for (const Frame& f : rig.wire) {
    const auto m = decode_sdo_request(f);
    if (m.ok() && m.value.command == SdoCommand::abort && m.value.abort == SdoAbortCode::timeout)
      ++aborts;
  }
  EXPECT_EQ(aborts, 3);
}

TEST(Cia402Master, QueueFullIsCountedNotFatal) {
  Rig rig;
  rig.master_tx.drop_every_ = 7;  // during the whole bring-up
  ASSERT_TRUE(rig.bring_up(4000)) << rig.detail();
  rig.master_tx.drop_every_ = 0;
  const auto dropped = rig.master.stats().tx_queue_full;
  EXPECT_GT(dropped, 5u);
  ASSERT_TRUE(rig.master.command(0.4, 0.4));
  rig.master_tx.drop_next_ = 4;  // an RPDO/SYNC burst lost while driving
  rig.run_ms(700);
  EXPECT_EQ(rig.master.state(), MasterState::operational);
  EXPECT_EQ(rig.master.stats().tx_queue_full, dropped + 4);
  EXPECT_NEAR(rig.master.speed_mps(Side::left), 0.4, 1e-4);
}

TEST(Cia402Master, QuickStopDisableAndEnable) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  ASSERT_TRUE(rig.master.command(0.5, 0.5));
  rig.run_ms(700);
  rig.master.quick_stop();
  EXPECT_EQ(rig.master.state(), MasterState::quick_stopped);
  rig.run_ms(1);
  EXPECT_EQ(rig.left.state(), DriveState::quick_stop_active);  // sent at once, not next cycle
  EXPECT_FALSE(rig.master.command(0.5, 0.5));
  rig.run_ms(200);
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.right.velocity_actual(), 0);
  ASSERT_TRUE(rig.master.enable(rig.now));
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 1000))
      << rig.detail();
  EXPECT_EQ(rig.left.target_velocity(), 0);  // the old speed is not resumed
  rig.master.disable();
  rig.run_ms(20);
  EXPECT_EQ(rig.master.state(), MasterState::disabled);
  EXPECT_EQ(rig.left.state(), DriveState::switch_on_disabled);
  ASSERT_TRUE(rig.master.enable(rig.now));
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 1000));
  EXPECT_FALSE(rig.master.reset_fault(rig.now));  // not in fault
}

TEST(Cia402Master, PowerCutOfBothDrivesIsRecoveredByResetFault) {
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  ASSERT_TRUE(rig.master.command(0.3, 0.3));
  rig.run_ms(300);
  const double travel = rig.master.travel_m(Side::left);
  rig.left.power_cycle(rig.now);
  rig.right.power_cycle(rig.now);
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::fault; }, 100));
  EXPECT_EQ(rig.master.fault_kind(), FaultKind::heartbeat_lost);
  ASSERT_TRUE(rig.master.reset_fault(rig.now));  // while the drives still boot
  ASSERT_TRUE(rig.run_until([&] { return rig.master.state() == MasterState::operational; }, 2000))
      << rig.detail();
  // Odometry does not jump when the drives' counters restart at 0.
  EXPECT_NEAR(rig.master.travel_m(Side::left), travel, 0.01);
}

TEST(Cia402Master, NoHeapAllocationOnceOperational) {
  ASSERT_EQ(probe_news(), 2);
  Rig rig;
  ASSERT_TRUE(rig.bring_up());
  rig.sniff = false;
  const Allocations a = count_allocations([&] {
    rig.master.command(0.5, -0.2);
    rig.run_ms(500);
    rig.master.quick_stop();
    rig.run_ms(200);
    rig.master.enable(rig.now);
    rig.run_ms(200);
    rig.left.inject_fault(0x2310);
    rig.run_ms(50);
    rig.left.clear_fault_cause();
    rig.master.reset_fault(rig.now);
    rig.run_ms(200);
  });
  EXPECT_EQ(rig.master.state(), MasterState::operational) << rig.detail();
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
}

}  // namespace
