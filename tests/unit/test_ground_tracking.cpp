// Ground-plane tracking: between full searches the estimator refines the previous plane, and
// falls back to a full search when the ground changes under it.
#include <gtest/gtest.h>

#include <cmath>

#include "nav/ground/ground_estimator.hpp"

using namespace nearfar;

namespace {

StereoCalibration calib() {
  StereoCalibration c;
  c.width = 160;
  c.height = 120;
  c.fx = c.fy = 123;
  c.cx = 79.5;
  c.cy = 59.5;
  return c;
}

// Ground z = slope * x (+ noise-free), 1..10 m ahead, +-3 m across, with a box on it.
PointCloud ground(double slope_deg) {
  PointCloud cloud(8000);
  const double t = std::tan(slope_deg * 3.14159265358979 / 180.0);
  for (double x = 1; x <= 10; x += 0.12)
    for (double y = -3; y <= 3; y += 0.12) cloud.push({float(x), float(y), float(t * x), 0, 0, 1});
  for (double y = -0.5; y <= 0.5; y += 0.05)
    for (double z = 0; z <= 1; z += 0.05) cloud.push({4.f, float(y), float(t * 4 + z), 0, 0, 1});
  return cloud;
}

double tilt_deg(const GroundPlane& g) {
  return std::acos(g.normal.z()) * 180.0 / 3.14159265358979;
}

}  // namespace

TEST(GroundTracking, FollowsTheSameGroundAndNoticesWhenItChanges) {
  GroundParams p;
  p.track_frames = 10;
  GroundEstimator tracked(p, calib());
  GroundEstimator searching(GroundParams{}, calib());
  const PointCloud flat = ground(0.0), slope = ground(6.0);
  for (int i = 0; i < 5; ++i) {
    const GroundPlane a = tracked.estimate(flat), b = searching.estimate(flat);
    ASSERT_TRUE(a.valid);
    EXPECT_NEAR(tilt_deg(a), tilt_deg(b), 1e-6);
    EXPECT_NEAR(a.offset_m, b.offset_m, 1e-6);
  }
  // The ground tilts by 6 degrees: the refit from the flat plane cannot hold it, a full search
  // must find the new plane at once.
  const GroundPlane s = tracked.estimate(slope);
  ASSERT_TRUE(s.valid);
  EXPECT_NEAR(tilt_deg(s), 6.0, 0.2);
}

TEST(GroundTracking, RefusesANegativeTrackCount) {
  GroundParams p;
  p.track_frames = -1;
  EXPECT_THROW(GroundEstimator(p, calib()), std::invalid_argument);
}
