// The simulated robot through the HAL, as the firmware sees it: lockstep time, determinism,
// the drive, and fault injection on every device.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "hal/sim/faults.hpp"
#include "hal/sim/sim_robot.hpp"
#include "sim_test_world.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

constexpr std::int64_t kMs = 1'000'000;

SimRobotParams small_params(std::uint64_t seed = 1) {
  SimRobotParams p;
  p.camera.width = 160;
  p.camera.height = 120;
  p.seed = seed;
  return p;
}

void activate_all(SimRobot& r) {
  for (hal::Device* d : std::initializer_list<hal::Device*>{&r.camera(), &r.laser(), &r.drive(),
                                                            &r.pose(), &r.bumper()})
    ASSERT_TRUE(d->activate()) << d->name();
}

// Drives straight at `speed` for `seconds` of simulated time; returns a digest of every frame.
std::uint64_t drive_and_digest(SimRobot& r, double speed, double seconds, int* frames = nullptr) {
  hal::StereoFrame f;
  r.camera().prepare(f);
  hal::RangeScan scan;
  std::uint64_t digest = 1469598103934665603ull;
  auto mix = [&](const cv::Mat& m) {
    for (int y = 0; y < m.rows; ++y) {
      const std::uint8_t* p = m.ptr<std::uint8_t>(y);
      for (std::size_t i = 0; i < m.cols * m.elemSize(); ++i)
        digest = (digest ^ p[i]) * 1099511628211ull;
    }
  };
  int n = 0;
  for (std::int64_t t = 50 * kMs; t <= static_cast<std::int64_t>(seconds * 1e9); t += 50 * kMs) {
    r.clock().sleep_until(t);
    if (r.camera().read_latest(f)) {
      mix(f.left);
      mix(f.right);
      ++n;
    }
    if (r.laser().read_latest(scan))
      for (int i = 0; i < scan.count; ++i)
        digest = (digest ^ static_cast<std::uint64_t>(scan.ranges[i] * 1000)) * 1099511628211ull;
    r.drive().command({speed, speed, t});
  }
  if (frames) *frames = n;
  return digest;
}

}  // namespace

TEST(SimRobot, LockstepClockAdvancesOnlyWhenAsked) {
  auto r = make_sim_robot(worlds_for_tests::textured_field(), small_params());
  hal::Clock& c = r->clock();
  EXPECT_TRUE(c.lockstep());
  EXPECT_EQ(c.now_ns(), 0);
  c.sleep_until(120 * kMs);
  EXPECT_EQ(c.now_ns(), 120 * kMs);
  EXPECT_EQ(r->truth().time_s, 0.12);
  // Charged compute is rounded up to the quantum (10 ms): 1 ns of work costs 10 ms.
  c.charge(1);
  EXPECT_EQ(c.now_ns(), 130 * kMs);
  c.charge(25 * kMs);
  EXPECT_EQ(c.now_ns(), 160 * kMs);
}

TEST(SimRobot, ACommandTakesEffectOnlyAfterItsComputeTime) {
  auto r = make_sim_robot(worlds_for_tests::textured_field(), small_params());
  activate_all(*r);
  r->clock().sleep_until(20 * kMs);  // the drive processes its enable request
  const double x0 = r->truth().pose.x;
  {
    hal::ComputeScope scope(r->clock());
    // 30 ms of "planning", in this thread's CPU time (what lockstep charges), so that a busy
    // host that preempts the test does not make it fail.
    const std::int64_t until = hal::thread_cpu_ns() + 30 * kMs;
    while (hal::thread_cpu_ns() < until) {
    }
  }
  // The world moved on by at least the compute time while the old (zero) command held.
  EXPECT_GE(r->clock().now_ns(), 50 * kMs);
  EXPECT_EQ(r->truth().pose.x, x0);
  r->drive().command({1.0, 1.0, r->clock().now_ns()});
  r->clock().sleep_until(r->clock().now_ns() + 500 * kMs);
  EXPECT_GT(r->truth().pose.x, x0 + 0.05);
}

TEST(SimRobot, SameSeedSameFramesAndScansBitForBit) {
  auto a = make_sim_robot(worlds_for_tests::textured_field(), small_params(5));
  auto b = make_sim_robot(worlds_for_tests::textured_field(), small_params(5));
  auto c = make_sim_robot(worlds_for_tests::textured_field(), small_params(6));
  for (SimRobot* r : {a.get(), b.get(), c.get()}) activate_all(*r);
  int frames = 0;
  const std::uint64_t da = drive_and_digest(*a, 0.8, 2.0, &frames);
  EXPECT_GE(frames, 25);
  EXPECT_EQ(da, drive_and_digest(*b, 0.8, 2.0));
  EXPECT_NE(da, drive_and_digest(*c, 0.8, 2.0));  // another seed: other sensor noise
  EXPECT_EQ(a->truth().pose.x, b->truth().pose.x);
}

TEST(SimRobot, DriveKinematicsThroughTheHal) {
  auto r = make_sim_robot(worlds_for_tests::textured_field(), small_params());
  activate_all(*r);
  hal::WheelOdometry odo;
  for (std::int64_t t = 50 * kMs; t <= 3000 * kMs; t += 50 * kMs) {
    r->clock().sleep_until(t);
    r->drive().command({0.5, 0.5, t});
  }
  ASSERT_TRUE(r->drive().read_latest(odo));
  // 1.0 m/s^2 ramp to 0.5 m/s (0.125 m in 0.5 s) then cruising; the first command lands at 50 ms.
  const double expected = 0.125 + 0.5 * (3.0 - 0.05 - 0.5);
  EXPECT_NEAR(odo.left_m, expected, 0.03);
  EXPECT_NEAR(odo.right_m, odo.left_m, 0.01);
  EXPECT_NEAR(r->truth().pose.y, 0.0, 0.02);
  // Gravel slips: the robot went a little less far than the encoders say.
  EXPECT_LT(r->truth().distance_m, odo.left_m);
  EXPECT_GT(r->truth().distance_m, 0.85 * odo.left_m);
}

TEST(SimRobot, CollisionStopsTheRobotAndCountsOneBump) {
  auto r = make_sim_robot(worlds_for_tests::textured_field(), small_params());
  activate_all(*r);
  // Turn towards the box at (8, 2.5) and drive into it.
  for (std::int64_t t = 50 * kMs; t <= 30000 * kMs; t += 50 * kMs) {
    r->clock().sleep_until(t);
    const Pose2 p = r->truth().pose;
    const double bearing = wrap_angle(std::atan2(2.5 - p.y, 8.0 - p.x) - p.yaw);
    r->drive().command({0.8 - bearing, 0.8 + bearing, t});
  }
  const Truth t = r->truth();
  EXPECT_EQ(t.bumps, 1);
  ASSERT_EQ(t.bumped.size(), 1u);
  EXPECT_LT(std::hypot(t.pose.x - 8.0, t.pose.y - 2.5), 2.0);
  EXPECT_LT(std::hypot(t.bumped[0].at.x - t.pose.x, t.bumped[0].at.y - t.pose.y),
            0.1);  // held there
  EXPECT_GT(t.bumped[0].time_s, 1.0);
  EXPECT_LE(t.bumped[0].time_s, t.time_s);
  hal::BumperState b;
  ASSERT_TRUE(r->bumper().read_latest(b));
  EXPECT_TRUE(b.pressed);
}

TEST(SimRobot, CameraFreezeAndDropStopFrames) {
  SimRobotParams p = small_params();
  p.faults.push_back(parse_fault_arg("camera:freeze@1+1"));
  auto r = make_sim_robot(worlds_for_tests::textured_field(), p);
  activate_all(*r);
  hal::StereoFrame f;
  r->camera().prepare(f);
  int during = 0, after = 0;
  for (std::int64_t t = 50 * kMs; t <= 3000 * kMs; t += 50 * kMs) {
    r->clock().sleep_until(t);
    const bool got = r->camera().read_latest(f);
    if (t > 1050 * kMs && t < 2000 * kMs) during += got;
    if (t > 2100 * kMs) after += got;
  }
  EXPECT_EQ(during, 0);
  EXPECT_GT(after, 8);
  EXPECT_EQ(r->camera().status().health, hal::Health::active);  // a silent stall
  SimRobotParams q = small_params();
  q.faults.push_back(parse_fault_arg("camera:drop@0,p=1"));
  auto r2 = make_sim_robot(worlds_for_tests::textured_field(), q);
  activate_all(*r2);
  r2->clock().sleep_until(1000 * kMs);
  EXPECT_FALSE(r2->camera().read_latest(f));
}

TEST(SimRobot, LaserDisconnectFaultsUntilRecovered) {
  SimRobotParams p = small_params();
  p.faults.push_back(parse_fault_arg("laser:disconnect@0.5+1"));
  auto r = make_sim_robot(worlds_for_tests::textured_field(), p);
  activate_all(*r);
  hal::RangeScan s;
  r->clock().sleep_until(400 * kMs);
  EXPECT_TRUE(r->laser().read_latest(s));
  r->clock().sleep_until(1000 * kMs);
  EXPECT_FALSE(r->laser().read_latest(s));
  EXPECT_EQ(r->laser().status().health, hal::Health::fault);
  EXPECT_FALSE(r->laser().recover());  // still unplugged
  r->clock().sleep_until(1700 * kMs);
  EXPECT_EQ(r->laser().status().health, hal::Health::fault);  // latched until recovered
  EXPECT_FALSE(r->laser().read_latest(s));
  EXPECT_TRUE(r->laser().recover());
  r->clock().sleep_until(2000 * kMs);
  EXPECT_TRUE(r->laser().read_latest(s));
  EXPECT_EQ(r->laser().status().health, hal::Health::active);
}

TEST(SimRobot, LaserNoiseBurstPerturbsRanges) {
  SimRobotParams p = small_params();
  p.faults.push_back(parse_fault_arg("laser:noise@0+10,x=1"));
  World w = worlds_for_tests::textured_field();
  w.start = {5.0, 2.5, 0.0};  // the box 2 m ahead
  auto noisy = make_sim_robot(w, p);
  auto clean = make_sim_robot(w, small_params());
  hal::RangeScan a, b;
  for (SimRobot* r : {noisy.get(), clean.get()}) {
    activate_all(*r);
    r->clock().sleep_until(450 * kMs);
  }
  ASSERT_TRUE(noisy->laser().read_latest(a));
  ASSERT_TRUE(clean->laser().read_latest(b));
  double sq = 0;
  int n = 0;
  for (int i = 0; i < a.count; ++i) {
    if (std::isfinite(a.ranges[i]) && std::isfinite(b.ranges[i])) {
      sq += (a.ranges[i] - b.ranges[i]) * (a.ranges[i] - b.ranges[i]);
      ++n;
    }
  }
  ASSERT_GT(n, 10);
  EXPECT_GT(std::sqrt(sq / n), 0.05);
}

TEST(SimRobot, DriveFaultQuickStopsAndResetsOnlyAfterTheCauseClears) {
  SimRobotParams p = small_params();
  p.faults.push_back(parse_fault_arg("drive:fault@1+1"));
  auto r = make_sim_robot(worlds_for_tests::textured_field(), p);
  activate_all(*r);
  for (std::int64_t t = 50 * kMs; t <= 1000 * kMs; t += 50 * kMs) {
    r->clock().sleep_until(t);
    r->drive().command({1.0, 1.0, t});
  }
  r->clock().sleep_until(1500 * kMs);
  EXPECT_EQ(r->drive().drive_state(), hal::DriveState::fault);
  EXPECT_EQ(r->drive().status().health, hal::Health::fault);
  EXPECT_EQ(r->drive().status().fault_code, 0x2310u);
  const double x_stop = r->truth().pose.x;
  EXPECT_FALSE(r->drive().reset_fault());
  r->drive().command({1.0, 1.0, r->clock().now_ns()});  // ignored while faulted
  r->clock().sleep_until(1900 * kMs);
  EXPECT_NEAR(r->truth().pose.x, x_stop, 0.01);
  r->clock().sleep_until(2100 * kMs);
  EXPECT_TRUE(r->drive().reset_fault());
  r->clock().sleep_until(2120 * kMs);
  EXPECT_EQ(r->drive().drive_state(), hal::DriveState::disabled);
  EXPECT_TRUE(r->drive().activate());
  r->clock().sleep_until(2140 * kMs);
  EXPECT_EQ(r->drive().drive_state(), hal::DriveState::enabled);
}

TEST(SimRobot, PoseFreezeAndBumperDisconnect) {
  SimRobotParams p = small_params();
  p.faults.push_back(parse_fault_arg("pose:freeze@0.5+1"));
  p.faults.push_back(parse_fault_arg("bumper:disconnect@0.5"));
  auto r = make_sim_robot(worlds_for_tests::textured_field(), p);
  activate_all(*r);
  hal::PoseEstimate e;
  hal::BumperState b;
  r->clock().sleep_until(400 * kMs);
  EXPECT_TRUE(r->pose().read_latest(e));
  EXPECT_TRUE(r->bumper().read_latest(b));
  r->clock().sleep_until(600 * kMs);
  r->pose().read_latest(e);  // drain what was published before the freeze
  r->clock().sleep_until(1000 * kMs);
  EXPECT_FALSE(r->pose().read_latest(e));
  EXPECT_FALSE(r->bumper().read_latest(b));
  EXPECT_EQ(r->bumper().status().health, hal::Health::fault);
  r->clock().sleep_until(1700 * kMs);
  EXPECT_TRUE(r->pose().read_latest(e));
  EXPECT_GE(e.stamp_ns, 1500 * kMs);
}

TEST(SimRobot, WorldFileFaultsApplyLikeCommandLineOnes) {
  World w = worlds_for_tests::textured_field();
  FaultSpec f = parse_fault_arg("camera:disconnect@0.2");
  w.faults.push_back(f);
  auto r = make_sim_robot(std::move(w), small_params());
  activate_all(*r);
  r->clock().sleep_until(500 * kMs);
  EXPECT_EQ(r->camera().status().health, hal::Health::fault);
}
