// CanDriveBase (hal/linux) on the in-process CAN bus with two CiA 402 drive emulators, in
// simulated time advanced 2 ms per tick (the drives step, then the HAL's I/O pump, as the
// device thread runs them); the test plays the control loop and the supervisor.
#include "hal/linux/can_drive_base.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "drivers/can/cia402_drive_emulator.hpp"
#include "drivers/can/inproc_bus.hpp"
#include "hal/linux/odometry_pose.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar;
using drivers::can::DriveEmulator;
using drivers::can::DriveEmulatorConfig;
using drivers::can::InprocBus;
using hal::DriveState;
using hal::Health;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kTick = 2 * kMs;
constexpr double kCountsPerM = 10000;
constexpr std::uint8_t kLeftNode = 4, kRightNode = 7;  // not the master's defaults

linux_hal::CanDriveParams params(std::int64_t command_timeout_ns = 200 * kMs) {
  linux_hal::CanDriveParams p;
  p.master.left = {kLeftNode, false};
  p.master.right = {kRightNode, true};
  p.master.counts_per_m = kCountsPerM;
  p.command_timeout_ns = command_timeout_ns;
  return p;
}

DriveEmulatorConfig drive(std::uint8_t node) {
  DriveEmulatorConfig c;
  c.node_id = node;
  c.boot_time_ns = 100 * kMs;
  return c;
}

struct Rig {
  std::int64_t now = 0;
  InprocBus bus{[this] { return now; }};
  InprocBus::Endpoint& base_ep = bus.attach();
  InprocBus::Endpoint& left_ep = bus.attach();
  InprocBus::Endpoint& right_ep = bus.attach();
  DriveEmulator left{left_ep, drive(kLeftNode)};
  DriveEmulator right{right_ep, drive(kRightNode)};
  linux_hal::CanDriveBase base;
  // The loop: commands these speeds every tick with a fresh stamp while `commanding`.
  bool commanding = false;
  double left_mps = 0, right_mps = 0;
  std::int64_t last_stamp = -1;

  explicit Rig(const linux_hal::CanDriveParams& p = params()) : base(base_ep, p) {}
  void tick() {
    now += kTick;
    left.step(now);
    right.step(now);
    if (commanding) send(left_mps, right_mps);
    base.pump(now);
  }
  void send(double l, double r) {
    base.command({l, r, now});
    last_stamp = now;
  }
  void drive_at(double l, double r) {
    commanding = true;
    left_mps = l;
    right_mps = r;
  }
  void run_ms(int ms) {
    for (int i = 0; i < ms * kMs / kTick; ++i) tick();
  }
  bool run_until(const std::function<bool()>& done, int max_ms) {
    for (int i = 0; i < max_ms * kMs / kTick; ++i) {
      if (done()) return true;
      tick();
    }
    return done();
  }
  bool enable(int max_ms = 2000) {
    if (!base.activate()) return false;
    return run_until([&] { return base.drive_state() == DriveState::enabled; }, max_ms);
  }
  std::string detail() const { return std::string(base.status().detail_view()); }
};

TEST(CanDriveBase, DisabledUntilActivatedAndCommandsMeanwhileAreIgnored) {
  Rig rig;
  EXPECT_EQ(rig.base.name(), "drive");
  EXPECT_EQ(rig.base.drive_state(), DriveState::disabled);
  EXPECT_EQ(rig.base.status().health, Health::inactive);
  rig.drive_at(0.5, 0.5);
  rig.run_ms(400);
  EXPECT_EQ(rig.base.drive_state(), DriveState::disabled) << "configure is not activate";
  EXPECT_EQ(rig.base.commands_ignored(), 200u) << "every command of the 400 ms";
  EXPECT_NE(rig.left.nmt_state(), drivers::can::NmtState::operational);
  EXPECT_EQ(rig.left.position_actual(), 0);
  EXPECT_EQ(rig.right.position_actual(), 0);
  hal::WheelOdometry odo;
  EXPECT_FALSE(rig.base.read_latest(odo));

  rig.commanding = false;
  rig.run_ms(300);  // past the command timeout (see the disabled test below for why)
  ASSERT_TRUE(rig.enable()) << rig.detail();
  EXPECT_EQ(rig.base.status().health, Health::active);
  EXPECT_EQ(rig.left.state(), drivers::can::DriveState::operation_enabled);
  EXPECT_EQ(rig.right.state(), drivers::can::DriveState::operation_enabled);
  rig.run_ms(100);
  EXPECT_EQ(rig.left.target_velocity(), 0);
  EXPECT_EQ(rig.right.target_velocity(), 0);
  EXPECT_EQ(rig.left.position_actual(), 0) << "nothing moved";
  EXPECT_EQ(rig.right.position_actual(), 0);
  EXPECT_EQ(rig.base.status().errors, 0u);
}

// An ignored command must not act later: here the bring-up takes less than the command
// timeout, and the one command sent before activate() is still "fresh" when the drives come up.
// Fails today: CanDriveBase::command() stores the command even when it counts it as ignored,
// and pump() applies any stored command with a new stamp once the master is operational.
TEST(CanDriveBase, ACommandIgnoredWhileNotEnabledDoesNotActAfterwards) {
  Rig rig(params(800 * kMs));
  rig.send(0.5, 0.5);
  EXPECT_EQ(rig.base.commands_ignored(), 1u);
  ASSERT_TRUE(rig.enable()) << rig.detail();
  ASSERT_LT(rig.now - rig.last_stamp, 800 * kMs) << "the scenario needs a quick bring-up";
  rig.run_ms(50);
  EXPECT_EQ(rig.left.target_velocity(), 0) << "the command ignored before activate()";
  EXPECT_EQ(rig.right.target_velocity(), 0);

  // The same after a quick stop: a command sent (and ignored) while stopped.
  rig.run_ms(800);
  rig.base.quick_stop();
  rig.run_ms(10);
  rig.send(0.3, 0.3);
  EXPECT_EQ(rig.base.commands_ignored(), 2u);
  ASSERT_TRUE(rig.enable()) << rig.detail();
  rig.run_ms(50);
  EXPECT_EQ(rig.left.target_velocity(), 0) << "the command ignored during the quick stop";
}

TEST(CanDriveBase, DrivesAtTheCommandedSpeedAndReportsOdometry) {
  Rig rig;
  ASSERT_TRUE(rig.enable()) << rig.detail();
  hal::WheelOdometry odo;
  while (rig.base.read_latest(odo)) {
  }
  rig.drive_at(0.5, 0.5);
  rig.run_ms(1000);  // 1 m/s^2 profile acceleration: at speed after 0.5 s
  EXPECT_EQ(rig.base.commands_ignored(), 0u);
  EXPECT_EQ(rig.left.target_velocity(), static_cast<std::int32_t>(0.5 * kCountsPerM));
  EXPECT_EQ(rig.right.target_velocity(), -static_cast<std::int32_t>(0.5 * kCountsPerM))
      << "mounted mirrored";
  EXPECT_EQ(rig.left.velocity_actual(), 5000);
  EXPECT_EQ(rig.right.velocity_actual(), -5000);

  ASSERT_TRUE(rig.base.read_latest(odo));
  hal::WheelOdometry prev = odo;
  int samples = 0;
  for (int i = 0; i < 100; ++i) {  // 200 ms: a sample per 10 ms cycle
    rig.tick();
    if (!rig.base.read_latest(odo)) continue;
    ++samples;
    EXPECT_GT(odo.seq, prev.seq);
    EXPECT_GT(odo.stamp_ns, prev.stamp_ns);
    EXPECT_LE(odo.stamp_ns, rig.now);
    EXPECT_GT(odo.left_m, prev.left_m);
    EXPECT_GT(odo.right_m, prev.right_m) << "forward on both sides, whatever the mounting";
    EXPECT_NEAR(odo.left_mps, 0.5, 1e-3);
    EXPECT_NEAR(odo.right_mps, 0.5, 1e-3);
    // Travel between samples = speed x time between them.
    const double dt = static_cast<double>(odo.stamp_ns - prev.stamp_ns) * 1e-9;
    EXPECT_NEAR(odo.left_m - prev.left_m, 0.5 * dt, 1e-3);
    EXPECT_NEAR(odo.right_m - prev.right_m, 0.5 * dt, 1e-3);
    prev = odo;
  }
  EXPECT_GE(samples, 18);
  EXPECT_LE(samples, 21);
  EXPECT_NEAR(odo.right_m, -rig.right.position_actual() / kCountsPerM, 0.01);
  EXPECT_EQ(rig.base.command_timeouts(), 0u);
  EXPECT_EQ(rig.base.status().errors, 0u);
}

TEST(CanDriveBase, AStaleCommandIsReplacedByZeroOnceItIsOlderThanTheTimeout) {
  const std::int64_t timeout = 200 * kMs;
  Rig rig(params(timeout));
  ASSERT_TRUE(rig.enable());
  rig.drive_at(0.5, 0.5);
  rig.run_ms(800);
  ASSERT_EQ(rig.left.velocity_actual(), 5000);
  rig.commanding = false;  // the loop stops commanding without stalling
  const std::int64_t stamp = rig.last_stamp;
  ASSERT_TRUE(rig.run_until([&] { return rig.now - stamp >= timeout; }, 1000));
  EXPECT_EQ(rig.base.command_timeouts(), 0u) << "not before the timeout";
  EXPECT_EQ(rig.left.target_velocity(), 5000);
  rig.tick();
  EXPECT_EQ(rig.base.command_timeouts(), 1u) << "just after it";
  rig.run_ms(12);  // the next 10 ms cycle carries it
  EXPECT_EQ(rig.left.target_velocity(), 0);
  EXPECT_EQ(rig.right.target_velocity(), 0);
  rig.run_ms(500);  // 1.5 m/s^2 profile deceleration
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.right.velocity_actual(), 0);
  EXPECT_EQ(rig.base.command_timeouts(), 1u) << "one timeout, counted once";
  EXPECT_EQ(rig.base.drive_state(), DriveState::enabled) << "a stop, not a fault";

  rig.drive_at(0.3, 0.3);  // commanding again resumes
  rig.run_ms(20);
  EXPECT_EQ(rig.left.target_velocity(), 3000);
  rig.commanding = false;
  rig.run_ms(250);
  EXPECT_EQ(rig.base.command_timeouts(), 2u);
  EXPECT_EQ(rig.left.target_velocity(), 0);
}

TEST(CanDriveBase, QuickStopStopsBothWheelsAndActivateReEnablesWithoutTheOldSpeed) {
  Rig rig(params(2000 * kMs));  // the last set-point stays fresh: the watchdog does not help
  ASSERT_TRUE(rig.enable());
  rig.drive_at(0.5, 0.5);
  rig.run_ms(800);
  rig.commanding = false;
  rig.base.quick_stop();
  rig.tick();
  EXPECT_EQ(rig.base.drive_state(), DriveState::quick_stop);
  EXPECT_EQ(rig.base.status().health, Health::active);
  rig.tick();
  EXPECT_EQ(rig.left.state(), drivers::can::DriveState::quick_stop_active);
  EXPECT_EQ(rig.right.state(), drivers::can::DriveState::quick_stop_active);
  rig.run_ms(200);  // 3 m/s^2 quick-stop ramp: 0.5 m/s gone in ~167 ms
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.right.velocity_actual(), 0);
  EXPECT_EQ(rig.base.drive_state(), DriveState::quick_stop) << "held";

  ASSERT_TRUE(rig.enable()) << rig.detail();
  rig.run_ms(100);
  EXPECT_EQ(rig.left.target_velocity(), 0) << "the old set-point is not resumed";
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  rig.drive_at(0.2, 0.2);
  rig.run_ms(400);
  EXPECT_EQ(rig.left.velocity_actual(), 2000);

  rig.commanding = false;
  rig.base.deactivate();
  rig.run_ms(20);
  EXPECT_EQ(rig.base.drive_state(), DriveState::disabled);
  EXPECT_EQ(rig.base.status().health, Health::inactive);
  ASSERT_TRUE(rig.enable()) << rig.detail();
}

TEST(CanDriveBase, ADriveFaultIsReportedAndResetOnceItsCauseIsCleared) {
  Rig rig;
  ASSERT_TRUE(rig.enable());
  rig.drive_at(0.5, 0.5);
  rig.run_ms(800);
  rig.left.inject_fault(drivers::can::emcy::kOverCurrent);
  ASSERT_TRUE(rig.run_until([&] { return rig.base.drive_state() == DriveState::fault; }, 20));
  hal::DeviceStatus s = rig.base.status();
  EXPECT_EQ(s.health, Health::fault);
  EXPECT_EQ(s.fault_code, 0x2310u);
  EXPECT_NE(rig.detail().find("node 4 (left)"), std::string::npos) << rig.detail();
  EXPECT_GE(s.errors, 1u) << "the EMCY";
  rig.run_ms(300);
  EXPECT_EQ(rig.left.velocity_actual(), 0);
  EXPECT_EQ(rig.right.velocity_actual(), 0) << "the healthy drive is stopped too";
  EXPECT_FALSE(rig.base.activate()) << "a fault is left by reset_fault, not activate";
  const std::uint64_t ignored = rig.base.commands_ignored();
  rig.run_ms(10);  // the loop keeps commanding: ignored
  EXPECT_GT(rig.base.commands_ignored(), ignored);
  rig.commanding = false;

  // The cause persists: the reset is tried and the drive faults again.
  ASSERT_TRUE(rig.base.reset_fault());
  rig.run_ms(10);
  EXPECT_NE(rig.base.drive_state(), DriveState::enabled);
  ASSERT_TRUE(rig.run_until([&] { return rig.base.drive_state() == DriveState::fault; }, 2000));
  EXPECT_NE(rig.detail().find("'fault reset'"), std::string::npos) << rig.detail();
  EXPECT_NE(rig.detail().find("node 4 (left)"), std::string::npos) << rig.detail();
  rig.run_ms(100);
  EXPECT_EQ(rig.base.drive_state(), DriveState::fault) << "stays";

  rig.left.clear_fault_cause();
  ASSERT_TRUE(rig.base.recover());
  ASSERT_TRUE(rig.run_until([&] { return rig.base.drive_state() == DriveState::enabled; }, 2000))
      << rig.detail();
  EXPECT_EQ(rig.base.status().health, Health::active);
  EXPECT_EQ(rig.base.status().fault_code, 0u);
  EXPECT_FALSE(rig.base.reset_fault()) << "not in fault";
  rig.drive_at(0.2, 0.2);
  rig.run_ms(400);
  EXPECT_EQ(rig.left.velocity_actual(), 2000);
}

TEST(CanDriveBase, FeedsEveryOdometrySampleToTheDeadReckoningPose) {
  Rig rig;
  linux_hal::OdometryPose pose(rig.base.limits().track_m);
  rig.base.feed_pose(&pose);
  ASSERT_TRUE(pose.activate());
  ASSERT_TRUE(rig.enable());
  hal::PoseEstimate e;
  hal::WheelOdometry odo0, odo;
  ASSERT_TRUE(pose.read_latest(e));
  ASSERT_TRUE(rig.base.read_latest(odo0));
  ASSERT_EQ(e.seq, odo0.seq);
  const Pose2 start = e.pose;
  rig.drive_at(0.5, 0.5);
  rig.run_ms(1000);
  rig.commanding = false;
  rig.run_ms(600);
  ASSERT_TRUE(pose.read_latest(e));
  ASSERT_TRUE(rig.base.read_latest(odo));
  EXPECT_EQ(e.stamp_ns, odo.stamp_ns) << "the same sample";
  EXPECT_EQ(e.seq, odo.seq) << "every sample, none skipped";
  const double travel = 0.5 * ((odo.left_m - odo0.left_m) + (odo.right_m - odo0.right_m));
  // 0.125 m ramping up at 1 m/s^2, 0.5 s at 0.5 m/s, 0.2 s more until the command watchdog,
  // 0.083 m ramping down at 1.5 m/s^2; each command reaches the drives <= 10 ms late.
  EXPECT_NEAR(travel, 0.125 + 0.25 + 0.1 + 0.25 / 3.0, 0.015);
  EXPECT_NEAR(e.pose.x - start.x, travel, 1e-6) << "forward, by the wheels' travel";
  EXPECT_NEAR(e.pose.y, start.y, 1e-6);
  EXPECT_NEAR(e.pose.yaw, start.yaw, 1e-6);

  // Left wheel back, right wheel forward: a turn to the left (CCW), whichever drive is mirrored.
  const hal::PoseEstimate before = e;
  rig.drive_at(-0.2, 0.2);
  rig.run_ms(1000);
  rig.commanding = false;
  rig.run_ms(600);
  ASSERT_TRUE(pose.read_latest(e));
  EXPECT_GT(e.pose.yaw - before.pose.yaw, 0.3);
  EXPECT_NEAR(e.pose.x, before.pose.x, 0.01) << "on the spot";
}

TEST(CanDriveBase, NoHeapAllocationOnceEnabled) {
  ASSERT_EQ(probe_news(), 2) << "the allocation probe counts";
  Rig rig;
  linux_hal::OdometryPose pose(rig.base.limits().track_m);
  rig.base.feed_pose(&pose);
  ASSERT_TRUE(pose.activate());
  ASSERT_TRUE(rig.enable());
  hal::WheelOdometry odo;
  hal::PoseEstimate e;
  rig.drive_at(0.4, -0.1);
  const Allocations a = count_allocations([&] {
    for (int i = 0; i < 500; ++i) {  // 1 s driving
      rig.tick();
      rig.base.read_latest(odo);
      pose.read_latest(e);
      rig.base.status();
    }
    rig.commanding = false;
    rig.base.quick_stop();
    for (int i = 0; i < 100; ++i) rig.tick();
    rig.base.activate();
    for (int i = 0; i < 300; ++i) rig.tick();
    rig.commanding = true;
    for (int i = 0; i < 50; ++i) rig.tick();
    rig.commanding = false;
    for (int i = 0; i < 300; ++i) rig.tick();  // a stale-command timeout
  });
  EXPECT_EQ(rig.base.drive_state(), DriveState::enabled) << rig.detail();
  EXPECT_EQ(rig.base.command_timeouts(), 1u)
      << "once: the set-point from before the quick stop was never in force again";
  EXPECT_EQ(a.news, 0);
  EXPECT_LE(a.mallocs, 0);
}

}  // namespace
