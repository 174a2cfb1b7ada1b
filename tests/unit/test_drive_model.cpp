#include "hal/sim/drive_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace nearfar::sim {
namespace {

DriveParams noise_free() {
  DriveParams p;
  p.wheel_speed_noise = 0.0;
  return p;
}

// Integrates the true pose over `steps` steps of dt.
Pose2 drive(DiffDriveModel& m, int steps, double dt, double slip, std::mt19937_64& rng,
            Pose2 pose = {}) {
  for (int i = 0; i < steps; ++i) pose = pose.compose(m.step(dt, slip, rng));
  return pose;
}

TEST(DriveModel, StraightLineDistanceAfterRamp) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  m.set_target(1.0, 1.0);
  // 1 m/s at 1 m/s^2: 0.5 m of ramp in the first second, then 1 m/s for 2 s.
  const Pose2 p = drive(m, 300, 0.01, 0.0, rng);
  EXPECT_NEAR(p.x, 2.5, 1e-9);
  EXPECT_NEAR(p.y, 0.0, 1e-12);
  EXPECT_NEAR(p.yaw, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(m.left_mps(), 1.0);
  EXPECT_NEAR(m.left_m(), 2.5, 1.0 / 2000);
}

TEST(DriveModel, RampEndingInsideAStepIsIntegratedExactly) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  m.set_target(0.25, 0.25);
  // The 0.25 s ramp ends inside the single 1 s step: 0.25 * 0.25 / 2 + 0.25 * 0.75.
  EXPECT_NEAR(m.step(1.0, 0.0, rng).x, 0.03125 + 0.1875, 1e-12);
}

TEST(DriveModel, TargetsAreClampedToMaxSpeed) {
  DiffDriveModel m(noise_free());
  m.set_target(5.0, -5.0);
  EXPECT_DOUBLE_EQ(m.target_left_mps(), 1.3);
  EXPECT_DOUBLE_EQ(m.target_right_mps(), -1.3);
}

TEST(DriveModel, ArcRadiusMatchesWheelSpeeds) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  const double l = 0.6, r = 1.0;
  const double radius = 0.6 / 2 * (r + l) / (r - l);
  m.set_target(l, r);
  // Ramping keeps the speed ratio, so every pose from the start lies on the circle about
  // (0, radius), the ramp included.
  Pose2 p;
  for (int i = 0; i < 2000; ++i) {
    p = p.compose(m.step(0.01, 0.0, rng));
    ASSERT_NEAR(std::hypot(p.x, p.y - radius), radius, 1e-6) << "step " << i;
    // Heading is tangent to the circle.
    const double expected_yaw = std::atan2(p.x, radius - p.y);
    ASSERT_NEAR(wrap_angle(p.yaw - expected_yaw), 0.0, 1e-6);
  }
}

TEST(DriveModel, ArcIsExactForLargeSteps) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  m.set_target(-0.5, 0.5);  // spin in place
  m.step(1.0, 0.0, rng);    // reaches speed inside the step
  const Pose2 d = m.step(1.0, 0.0, rng);
  EXPECT_NEAR(d.x, 0.0, 1e-12);
  EXPECT_NEAR(d.y, 0.0, 1e-12);
  EXPECT_NEAR(d.yaw, 1.0 / 0.6, 1e-12);
}

TEST(DriveModel, AccelerationLimitRespected) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  const double dt = 0.02;
  const double targets[][2] = {{1.3, 0.4}, {-1.3, 1.3}, {0.0, 0.0}, {0.7, 0.7}};
  for (const auto& t : targets) {
    m.set_target(t[0], t[1]);
    for (int i = 0; i < 200; ++i) {
      const double l0 = m.left_mps(), r0 = m.right_mps();
      m.step(dt, 0.0, rng);
      ASSERT_LE(std::fabs(m.left_mps() - l0), 1.0 * dt + 1e-12);
      ASSERT_LE(std::fabs(m.right_mps() - r0), 1.0 * dt + 1e-12);
    }
    EXPECT_NEAR(m.left_mps(), t[0], 1e-12);
    EXPECT_NEAR(m.right_mps(), t[1], 1e-12);
  }
}

TEST(DriveModel, QuickStopDeceleratesAtItsRampAndHolds) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  m.set_target(1.2, 0.6);
  drive(m, 200, 0.01, 0.0, rng);
  ASSERT_DOUBLE_EQ(m.left_mps(), 1.2);
  m.quick_stop();
  EXPECT_TRUE(m.quick_stopped());
  m.step(0.1, 0.0, rng);
  EXPECT_NEAR(m.left_mps(), 1.2 - 0.3, 1e-12);    // 3 m/s^2
  EXPECT_NEAR(m.right_mps(), 0.6 - 0.15, 1e-12);  // in proportion: stops along the arc
  drive(m, 40, 0.01, 0.0, rng);                   // 0.4 s at 3 m/s^2: exactly at rest
  EXPECT_NEAR(m.left_mps(), 0.0, 1e-12);
  EXPECT_NEAR(m.right_mps(), 0.0, 1e-12);
  m.set_target(1.0, 1.0);  // ignored while quick-stopped
  drive(m, 100, 0.01, 0.0, rng);
  EXPECT_EQ(m.left_mps(), 0.0);
  m.release_quick_stop();
  drive(m, 10, 0.01, 0.0, rng);
  EXPECT_EQ(m.left_mps(), 0.0);  // release alone does not restart
  m.set_target(1.0, 1.0);
  m.step(0.1, 0.0, rng);
  EXPECT_NEAR(m.left_mps(), 0.1, 1e-12);
}

TEST(DriveModel, HaltStopsDead) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  m.set_target(1.0, 1.0);
  drive(m, 100, 0.01, 0.0, rng);
  m.halt();
  EXPECT_TRUE(m.blocked());
  EXPECT_EQ(m.left_mps(), 0.0);
  const Pose2 d = m.step(0.1, 0.0, rng);
  EXPECT_EQ(d.x, 0.0);
  m.set_target(0.5, 0.5);
  EXPECT_FALSE(m.blocked());
}

TEST(DriveModel, SlipLosesItsFractionOfTravel) {
  DiffDriveModel m(noise_free());
  std::mt19937_64 rng(1);
  m.set_target(1.0, 1.0);
  const Pose2 p = drive(m, 300, 0.01, 0.2, rng);
  EXPECT_NEAR(p.x, 0.8 * 2.5, 1e-9);
  EXPECT_NEAR(m.left_m(), 2.5, 1.0 / 2000);  // the encoders see the wheels turn regardless
}

TEST(DriveModel, SlipNoiseAveragesToTheSlipFraction) {
  DiffDriveModel m;  // default 1% slip noise
  std::mt19937_64 rng(7);
  m.set_target(1.0, 1.0);
  drive(m, 200, 0.01, 0.3, rng);
  const double enc0 = m.left_m();
  const Pose2 p = drive(m, 5000, 0.01, 0.3, rng);
  const double enc = m.left_m() - enc0;
  EXPECT_LT(std::hypot(p.x, p.y), enc);
  EXPECT_NEAR(std::hypot(p.x, p.y) / enc, 0.7, 1e-3);
  EXPECT_NE(p.yaw, 0.0);  // uneven slip turns the robot a little
}

TEST(DriveModel, EncodersAreQuantisedToTicks) {
  DriveParams params = noise_free();
  params.encoder_ticks_per_m = 100;
  DiffDriveModel m(params);
  std::mt19937_64 rng(1);
  m.set_target(-0.013, -0.013);  // 1.3 ticks per second, backwards: floor, not truncation
  double exact = 0.0;
  for (int i = 0; i < 1000; ++i) {
    exact += m.step(0.01, 0.0, rng).x;  // straight, no slip: true travel = wheel travel
    const double q = m.left_m() * 100;
    ASSERT_DOUBLE_EQ(q, std::round(q));
    ASSERT_LE(m.left_m(), exact + 1e-12);
    ASSERT_GT(m.left_m(), exact - 0.01);
    ASSERT_EQ(m.right_ticks(), m.left_ticks());
  }
  EXPECT_EQ(m.left_ticks(), -13);  // -0.12992 m
  const hal::WheelOdometry o = m.odometry(42);
  EXPECT_EQ(o.stamp_ns, 42);
  EXPECT_DOUBLE_EQ(o.left_m, -0.13);
  EXPECT_DOUBLE_EQ(o.right_mps, -0.013);
}

TEST(DriveModel, DeterministicForASeed) {
  auto run = [](std::uint64_t seed) {
    DiffDriveModel m;
    std::mt19937_64 rng(seed);
    m.set_target(1.1, 0.9);
    return drive(m, 1000, 0.01, 0.25, rng);
  };
  const Pose2 a = run(3), b = run(3), c = run(4);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.yaw, b.yaw);
  EXPECT_NE(a.x, c.x);
}

}  // namespace
}  // namespace nearfar::sim
