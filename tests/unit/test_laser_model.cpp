#include "hal/sim/laser_model.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace nearfar::sim {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kCentre = 384 - 44;  // the beam straight ahead

class LaserTest : public ::testing::Test {
 protected:
  void SetUp() override {
    HeightField& t = world.terrain;
    t.origin_x = t.origin_y = -50.0;
    t.resolution = 100.0;
    t.nx = t.ny = 2;
    t.z.assign(4, 0.f);
    t.update_bounds();
    world.materials.push_back(Material{});
    params.noise_scale = 0.0;
  }
  void add(Shape shape, V3 c, V3 h) {
    Primitive p;
    p.shape = shape;
    p.c = c;
    p.h = h;
    world.primitives.push_back(p);
  }
  void add_wall(double x) {  // face at x, 6 m wide, 2 m tall
    add(Shape::box, {static_cast<float>(x) + 0.1f, 0.f, 1.f}, {0.1f, 3.f, 1.f});
  }
  hal::RangeScan scan(PoseAt pose_at = [](std::int64_t) { return Pose2{}; }) {
    index = PrimitiveIndex(world, 1.0);
    hal::RangeScan out;
    LaserModel(params).scan(world, index, pose_at, kT0, rng, out);
    return out;
  }

  static constexpr std::int64_t kT0 = 1'000'000'000;
  World world;
  PrimitiveIndex index;
  LaserParams params;
  std::mt19937_64 rng{5};
};

TEST_F(LaserTest, ScanGeometryIsTheUrg04lx) {
  const hal::RangeScan s = scan();
  EXPECT_EQ(s.count, 682);
  EXPECT_EQ(s.angle_min, static_cast<float>(-340 * 2 * kPi / 1024));
  EXPECT_EQ(s.angle_increment, static_cast<float>(2 * kPi / 1024));
  EXPECT_NEAR(rad2deg(s.angle_min), -119.53, 0.005);
  EXPECT_NEAR(rad2deg(s.angle_increment), 0.3516, 0.0001);
  // Step 725 is 341 steps left of the front: the scan is not symmetric.
  EXPECT_NEAR(rad2deg(s.angle_min + 681 * s.angle_increment), 119.88, 0.005);
  EXPECT_EQ(s.range_min, 0.02f);
  EXPECT_EQ(s.range_max, 4.0f);
  EXPECT_EQ(s.stamp_ns, kT0 + 4'296'875);  // step 44 of 1024 in 100 ms
  EXPECT_EQ(s.time_increment_ns, 97'656);
  EXPECT_EQ(params.beam_offset_ns(681), 70'800'781);  // step 725: 70800781.25 ns
}

TEST_F(LaserTest, EmptyWorldIsAllInfinity) {
  const hal::RangeScan s = scan();
  for (int i = 0; i < s.count; ++i) ASSERT_EQ(s.ranges[i], kInf) << i;
}

TEST_F(LaserTest, WallRangesAreExactWithoutNoise) {
  add_wall(2.0);
  const hal::RangeScan s = scan();
  int hits = 0;
  for (int i = 0; i < s.count; ++i) {
    const double a = params.angle(i);
    if (std::fabs(2.0 * std::tan(a)) < 2.95 && std::cos(a) > 0.0) {
      ASSERT_NEAR(s.ranges[i], 2.0 / std::cos(a), 0.5e-3 + 1e-6) << i;
      ++hits;
    } else if (std::fabs(2.0 * std::tan(a)) > 3.05 || std::cos(a) < 0.0) {
      ASSERT_EQ(s.ranges[i], kInf) << i;  // past the wall's end or beyond 4 m
    }
  }
  EXPECT_GT(hits, 100);
  EXPECT_EQ(s.ranges[kCentre], 2.0f);
}

TEST_F(LaserTest, CylinderCentreBeamGivesDistanceMinusRadius) {
  add(Shape::cylinder, {2.5f, 0.f, 0.5f}, {0.3f, 0.3f, 0.5f});
  const hal::RangeScan s = scan();
  EXPECT_NEAR(s.ranges[kCentre], 2.2, 0.5e-3 + 1e-6);
  EXPECT_EQ(s.ranges[kCentre + 60], kInf);
}

TEST_F(LaserTest, MountPoseIsApplied) {
  add(Shape::cylinder, {2.5f, 0.f, 0.5f}, {0.3f, 0.3f, 0.5f});
  params.mount.x = 0.4;
  EXPECT_NEAR(scan().ranges[kCentre], 1.8, 0.5e-3 + 1e-6);
  params.mount.z = 1.2;  // over the 1 m cylinder
  EXPECT_EQ(scan().ranges[kCentre], kInf);
}

TEST_F(LaserTest, TooCloseIsMinusInfinity) {
  add_wall(0.01);
  EXPECT_EQ(scan().ranges[kCentre], -kInf);
}

TEST_F(LaserTest, TableLegsAreSeenButNotTheTopAbove) {
  const Vec2 legs[] = {{1.1, 0.3}, {1.1, -0.3}, {1.9, 0.3}, {1.9, -0.3}};
  for (const Vec2& l : legs) {
    add(Shape::cylinder, {static_cast<float>(l.x), static_cast<float>(l.y), 0.35f},
        {0.03f, 0.03f, 0.35f});
  }
  add(Shape::box, {1.5f, 0.f, 0.7f}, {0.45f, 0.35f, 0.02f});  // top: 0.68 .. 0.72 m
  const hal::RangeScan s = scan();                            // laser at 0.3 m
  int finite = 0;
  for (int i = 0; i < s.count; ++i) {
    if (!std::isfinite(s.ranges[i])) continue;
    ++finite;
    const double a = params.angle(i), r = s.ranges[i];
    double nearest = 1e9;
    for (const Vec2& l : legs)
      nearest = std::min(nearest, std::hypot(r * std::cos(a) - l.x, r * std::sin(a) - l.y));
    ASSERT_LT(nearest, 0.031) << "beam " << i << " hit something that is not a leg";
  }
  EXPECT_GE(finite, 4);
  EXPECT_EQ(s.ranges[kCentre], kInf);  // between the legs, under the top
  params.mount.z = 0.7;                // at the top's height it is a wall 1.05 m ahead
  EXPECT_NEAR(scan().ranges[kCentre], 1.05, 0.5e-3 + 1e-6);
}

TEST_F(LaserTest, MotionDuringTheScanShiftsLateBeams) {
  add_wall(2.0);
  const double v = 1.0;  // m/s towards the wall
  const hal::RangeScan s = scan([&](std::int64_t t) { return Pose2{v * (t - kT0) * 1e-9, 0, 0}; });
  const int early = kCentre - 85, late = kCentre + 85;  // +-29.9 degrees
  for (int i : {early, kCentre, late}) {
    const double x = v * params.beam_offset_ns(i) * 1e-9;
    EXPECT_NEAR(s.ranges[i], (2.0 - x) / std::cos(params.angle(i)), 0.5e-3 + 1e-6) << i;
  }
  // 170 steps later the robot is 16.6 mm closer.
  EXPECT_NEAR(s.ranges[early] - s.ranges[late], 0.0166 / std::cos(params.angle(late)), 1.5e-3);
}

TEST_F(LaserTest, NoiseStatisticsAreSane) {
  params.noise_scale = 1.0;
  add_wall(2.0);
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < 40; ++k) {
    const hal::RangeScan s = scan();
    for (int i = kCentre - 150; i <= kCentre + 150; ++i) {
      const double truth = 2.0 / std::cos(params.angle(i));
      const double z = (s.ranges[i] - truth) / (0.01 * truth);  // 1% beyond 1 m
      sum += z;
      sum2 += z * z;
      ++n;
    }
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.03);
  EXPECT_NEAR(sd, 1.0, 0.03);
}

TEST_F(LaserTest, NearNoiseIsOneCentimetreAndScales) {
  add_wall(0.5);
  for (double scale : {1.0, 3.0}) {
    params.noise_scale = scale;
    double sum2 = 0.0;
    int n = 0;
    for (int k = 0; k < 100; ++k) {
      const hal::RangeScan s = scan();
      for (int i = kCentre - 40; i <= kCentre + 40; ++i) {
        const double e = s.ranges[i] - 0.5 / std::cos(params.angle(i));
        sum2 += e * e;
        ++n;
        // Whole millimetres, as the device reports.
        ASSERT_NEAR(s.ranges[i] * 1000.0, std::round(s.ranges[i] * 1000.0), 1e-3);
      }
    }
    EXPECT_NEAR(std::sqrt(sum2 / n), 0.01 * scale, 0.0006 * scale) << scale;
  }
}

TEST_F(LaserTest, DeterministicForASeed) {
  params.noise_scale = 1.0;
  add_wall(2.0);
  rng.seed(9);
  const hal::RangeScan a = scan();
  rng.seed(9);
  const hal::RangeScan b = scan();
  const hal::RangeScan c = scan();
  EXPECT_EQ(a.ranges, b.ranges);
  EXPECT_NE(a.ranges, c.ranges);
}

}  // namespace
}  // namespace nearfar::sim
