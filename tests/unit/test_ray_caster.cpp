// RayCaster: the fan of rays in the vehicle map, and where the camera's view of the ground
// begins.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "hal/sim/renderer.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/plan/ray_caster.hpp"

#include "planner_maps.hpp"

namespace {

using namespace nearfar;
using planner_maps::seen;
using planner_maps::wedge_seen_by_the_camera;

TEST(RayCaster, EmptyMapAllRaysFullLength) {
  RayCaster rc;
  RayFan fan;
  for (const VehicleMap& vm : {VehicleMap{}, seen(10.0, [](double, double) { return false; })}) {
    rc.cast(vm, fan);
    ASSERT_EQ(fan.count, 51);
    for (int i = 0; i < fan.count; ++i) {
      EXPECT_DOUBLE_EQ(fan.ray[i].free_m, 5.0);
      EXPECT_FALSE(fan.ray[i].hit);
      EXPECT_EQ(fan.ray[i].mean_cost, 0.f);
    }
  }
  EXPECT_EQ(fan.ray[25].heading_rad, 0.0);
  EXPECT_NEAR(fan.ray[0].heading_rad, -deg2rad(50) + deg2rad(100) / 102, 1e-12);
  EXPECT_NEAR(fan.ray[25].end.x, 5.0, 1e-12);
  EXPECT_NEAR(fan.ray[25].mean_confidence, 1.f, 1e-6);  // the second map was seen
}

TEST(RayCaster, WallAcrossStopsRaysAtIt) {
  const VehicleMap vm = seen(10.0, [](double x, double) { return x >= 3.0 && x < 3.2; });
  RayCaster rc;
  RayFan fan;
  rc.cast(vm, fan);
  const double hw = rc.params().robot_half_width_m + rc.params().margin_m;
  for (int i = 0; i < fan.count; ++i) {
    const Ray& r = fan.ray[i];
    EXPECT_TRUE(r.hit) << i;
    // Where the corridor's leading edge meets the wall.
    const double expect = 3.0 / std::cos(r.heading_rad) - hw * std::abs(std::tan(r.heading_rad));
    EXPECT_NEAR(r.free_m, expect, 0.15) << "ray " << i << " heading " << r.heading_rad;
  }
  EXPECT_NEAR(fan.ray[25].free_m, 3.0, 0.1);
  EXPECT_NEAR(fan.ray[25].end.x, fan.ray[25].free_m, 1e-12);
}

TEST(RayCaster, GapNarrowerThanRobotBlocksWiderPasses) {
  RayCaster rc;
  RayFan fan;
  const auto wall_with_gap = [](double half_gap) {
    return seen(10.0,
                [=](double x, double y) { return x >= 3.0 && x < 3.2 && std::abs(y) >= half_gap; });
  };
  rc.cast(wall_with_gap(0.3), fan);  // 0.6 m: the line is clear, the robot is not
  EXPECT_TRUE(fan.ray[25].hit);
  EXPECT_LT(fan.ray[25].free_m, 3.05);
  rc.cast(wall_with_gap(0.8), fan);  // 1.6 m
  EXPECT_FALSE(fan.ray[25].hit);
  EXPECT_DOUBLE_EQ(fan.ray[25].free_m, 5.0);
  EXPECT_TRUE(fan.ray[0].hit);
}

TEST(RayCaster, RaysEndAtGroundNobodyHasSeenWhenAskedTo) {
  const VehicleMap vm = wedge_seen_by_the_camera(false);
  RayFan fan;
  RayCaster{}.cast(vm, fan);  // by default, unseen ground does not end a ray
  for (int i = 0; i < fan.count; ++i) EXPECT_DOUBLE_EQ(fan.ray[i].free_m, 5.0) << i;

  RayCastParams p;
  p.seen_from_m = 1.7;
  RayCaster{p}.cast(vm, fan);
  const double step = vm.params().range_step_m;
  for (int i = 0; i < fan.count; ++i) {
    const Ray& r = fan.ray[i];
    EXPECT_FALSE(r.hit) << i;
    if (std::abs(r.heading_rad) < deg2rad(30)) {
      EXPECT_NEAR(r.free_m, 4.0, step) << i;  // to where the camera's wedge ends
      EXPECT_NEAR(r.end.x, r.free_m * std::cos(r.heading_rad), 1e-9) << i;
    } else if (std::abs(r.heading_rad) > deg2rad(34)) {
      EXPECT_EQ(r.free_m, 0.0) << i;  // nothing seen past 1.7 m: no candidate
    }
  }
  // A ray that sees less than min_seen_m past seen_from_m is no candidate either.
  p.seen_from_m = 3.7;
  RayCaster{p}.cast(vm, fan);
  EXPECT_EQ(fan.ray[25].free_m, 0.0);
  p.min_seen_m = 0.1;
  RayCaster{p}.cast(vm, fan);
  EXPECT_NEAR(fan.ray[25].free_m, 4.0, step);
  // An obstacle nearer than the unseen ground still ends the ray there.
  p = {};
  p.seen_from_m = 1.7;
  RayCaster{p}.cast(wedge_seen_by_the_camera(true), fan);
  EXPECT_TRUE(fan.ray[25].hit);
  EXPECT_LT(fan.ray[25].free_m, 2.5);
  for (int i = 0; i < fan.count; ++i) EXPECT_FALSE(fan.ray[i].unlooked) << i;

  // With the camera's view given, the rays outside it are unlooked instead: free as far as
  // obstacles allow, for the global planner to choose and Steering to turn to.
  p.view_half_deg = 33;
  RayCaster{p}.cast(vm, fan);
  for (int i = 0; i < fan.count; ++i) {
    const Ray& r = fan.ray[i];
    EXPECT_EQ(r.unlooked, std::abs(r.heading_rad) > deg2rad(33)) << i;
    if (r.unlooked) {
      EXPECT_DOUBLE_EQ(r.free_m, 5.0) << i;
    } else if (std::abs(r.heading_rad) < deg2rad(30)) {
      EXPECT_NEAR(r.free_m, 4.0, step) << i;
    }
  }
}

TEST(RayCaster, TheCameraSeesTheGroundFromWhereItsBottomRowMeetsIt) {
  sim::CameraParams shipped;  // the simulated robot's camera: the shipped mount
  StereoCalibration c = shipped.calibration();
  const double down = deg2rad(c.camera_pitch_deg) + std::atan((c.height - 1 - c.cy) / c.fy);
  EXPECT_NEAR(rad2deg(down), 12 + 25.9, 0.1);  // pitch + half the vertical view
  EXPECT_NEAR(seen_ground_from_m(c), c.mount_x_m + c.camera_height_m / std::tan(down), 1e-9);
  EXPECT_NEAR(seen_ground_from_m(c), 1.58, 0.01);
  shipped.pitch_deg = -30;  // the bottom row looks up: it never meets the ground
  EXPECT_EQ(seen_ground_from_m(shipped.calibration()), 0.0);
  c = {};  // no intrinsics
  EXPECT_EQ(seen_ground_from_m(c), 0.0);
}

TEST(RayCaster, RejectsBadParams) {
  RayCastParams p;
  p.rays = 0;
  EXPECT_THROW(RayCaster{p}, std::invalid_argument);
  p = {};
  p.rays = RayFan::kMaxRays + 1;
  EXPECT_THROW(RayCaster{p}, std::invalid_argument);
  p = {};
  p.seen_from_m = -1;
  EXPECT_THROW(RayCaster{p}, std::invalid_argument);
  p = {};
  p.min_seen_m = std::nan("");
  EXPECT_THROW(RayCaster{p}, std::invalid_argument);
}

}  // namespace
