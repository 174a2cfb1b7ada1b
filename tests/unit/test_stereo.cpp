// The stereo stage on simulated frames and synthetic disparities: ground points land on the
// terrain, parameters are validated, the cloud geometry is exact. Real image pairs:
// test_stereo_middlebury.cpp; allocations on the per-frame path: test_stereo_allocations.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"
#include "nav/stereo/rectifier.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

std::string world_path(const char* name) {
  return std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/" + name + ".yaml";
}

// ---- (a) simulated frames --------------------------------------------------------------------

// The simulated chassis follows the terrain slope: recover its axes from the camera pose the
// renderer used (cam.x = -left, cam.z and cam.y = the forward/up plane pitched down by p).
struct Chassis {
  V3 base, fwd, left, up;
  V3 to_world(const CloudPoint& p) const { return base + fwd * p.x + left * p.y + up * p.z; }
};

Chassis chassis_of(const CameraPose& cam, const StereoCalibration& c) {
  const float cp = static_cast<float>(std::cos(deg2rad(c.camera_pitch_deg)));
  const float sp = static_cast<float>(std::sin(deg2rad(c.camera_pitch_deg)));
  Chassis ch;
  ch.fwd = cam.z * cp - cam.y * sp;
  ch.up = (cam.z * sp + cam.y * cp) * -1.f;
  ch.left = cam.x * -1.f;
  ch.base = cam.origin - ch.fwd * static_cast<float>(c.mount_x_m) -
            ch.left * static_cast<float>(c.mount_y_m) -
            ch.up * static_cast<float>(c.camera_height_m);
  return ch;
}

struct GroundCheck {
  int ground_pixels_near = 0;  // ground-truth ground pixels nearer than 10 m
  int checked = 0;             // cloud points on ground-truth ground within 10 m
  int within_5cm = 0;          // ... whose height is within 5 cm of the terrain
  int within_tolerance = 0;    // ... within 5 cm + the effect of a 0.25 px disparity error
  double fraction_5cm() const { return checked ? static_cast<double>(within_5cm) / checked : 0; }
  double fraction_tol() const {
    return checked ? static_cast<double>(within_tolerance) / checked : 0;
  }
};

// Renders the field world from its start pose, runs the stage (disparity from `params`, or the
// ground-truth disparity when params is null) and compares the ground points with the terrain.
GroundCheck ground_check(int width, const DisparityParams* params) {
  static const World w = load_world(world_path("field"));
  CameraParams cp;
  cp.width = width;
  cp.height = width * 3 / 4;
  StereoRenderer renderer(w, cp);
  cv::Mat raw_l, raw_r, depth, left, right, disp;
  renderer.render(w.start, raw_l, raw_r, &depth, 1.f, 1.f, 1.f, 7);
  const StereoCalibration& c = renderer.calibration();
  Rectifier rect(c);  // the simulated camera delivers rectified pairs
  rect.rectify(raw_l, raw_r, left, right);
  if (params) {
    DisparityEngine engine(*params, left.size());
    engine.compute(left, right, disp);
  } else {
    depth.convertTo(disp, CV_32F);
    disp = c.fx * c.baseline_m * 1000.0 / disp;  // 0 mm -> inf -> dropped by max_range
  }
  const CloudBuilder builder(rect.calibration());
  PointCloud cloud(builder.max_points(left.size()));
  builder.build(disp, cloud);

  const CameraPose cam = renderer.camera_pose(w.start);
  const Chassis ch = chassis_of(cam, c);
  // Ground truth: pixels whose rendered depth lands on the terrain (not a tree or the bush).
  auto truth_is_ground = [&](int u, int v) {
    const std::uint16_t mm = depth.at<std::uint16_t>(v, u);
    if (mm == 0) return false;
    const float z = mm * 1e-3f;
    const V3 p = cam.origin + cam.x * static_cast<float>((u - c.cx) * z / c.fx) +
                 cam.y * static_cast<float>((v - c.cy) * z / c.fy) + cam.z * z;
    return std::abs(p.z - w.terrain.height(p.x, p.y)) < 0.02f;
  };
  GroundCheck g;
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const std::uint16_t mm = depth.at<std::uint16_t>(v, u);
      if (mm > 0 && mm < 10000 && truth_is_ground(u, v)) ++g.ground_pixels_near;
    }
  const double fb = c.fx * c.baseline_m;
  for (const CloudPoint& p : cloud) {
    const double range = std::hypot(p.x, p.y);
    if (range > 10.0) continue;
    if (!truth_is_ground(static_cast<int>(p.u), static_cast<int>(p.v))) continue;
    const V3 q = ch.to_world(p);
    const double err = std::abs(q.z - w.terrain.height(q.x, q.y));
    // A disparity error e moves a ground point's height by about h * Z * e / (fx B).
    const double z = fb / p.d;
    ++g.checked;
    if (err < 0.05) ++g.within_5cm;
    if (err < 0.05 + c.camera_height_m * z * 0.25 / fb) ++g.within_tolerance;
  }
  std::printf(
      "field %dx%d %s: %d ground points within 10 m (of %d ground pixels), %.1f%% within "
      "5 cm of the terrain, %.1f%% within 5 cm + 0.25 px\n",
      cp.width, cp.height,
      !params                                     ? "truth"
      : params->algo == DisparityParams::Algo::bm ? "BM"
                                                  : "SGBM",
      g.checked, g.ground_pixels_near, 100 * g.fraction_5cm(), 100 * g.fraction_tol());
  return g;
}

DisparityParams with(DisparityParams::Algo algo, int num_disparities = 48) {
  DisparityParams p;
  p.algo = algo;
  p.num_disparities = num_disparities;
  return p;
}

// The chain (rectifier, cloud builder, camera mount, robot frame) is exact: fed the renderer's
// own depth, every ground point is on the terrain.
TEST(StereoSim, GroundTruthDisparityGivesTheTerrain) {
  const GroundCheck g = ground_check(320, nullptr);
  EXPECT_GT(g.checked, g.ground_pixels_near * 9 / 10);
  EXPECT_EQ(g.within_5cm, g.checked);
}

// At 320x240, fx B = 29.5 px m: 5 cm of height at 8 m is 0.18 px of disparity, below what
// block matching resolves on slanted ground (BM: 85% within 5 cm out to 10 m, 100% out to 2 m,
// 61% at 8-10 m). So the bar at this size is 5 cm plus a quarter pixel's worth.
TEST(StereoSim, GroundPointsLieOnTheTerrain320) {
  for (auto algo : {DisparityParams::Algo::bm, DisparityParams::Algo::sgbm}) {
    const DisparityParams p = with(algo);
    const GroundCheck g = ground_check(320, &p);
    EXPECT_GT(g.checked, g.ground_pixels_near / 2) << "too few ground points to judge";
    EXPECT_GE(g.fraction_tol(), 0.90) << g.within_tolerance << " of " << g.checked;
  }
}

// At 640x480 the plain 5 cm bar holds out to 10 m.
TEST(StereoSim, GroundPointsLieOnTheTerrain640) {
  for (auto algo : {DisparityParams::Algo::bm, DisparityParams::Algo::sgbm}) {
    const DisparityParams p = with(algo, 96);
    const GroundCheck g = ground_check(640, &p);
    EXPECT_GT(g.checked, g.ground_pixels_near / 2) << "too few ground points to judge";
    EXPECT_GE(g.fraction_5cm(), 0.90) << g.within_5cm << " of " << g.checked;
  }
}

// ---- (c) parameter validation ------------------------------------------------------------

std::string error_of(const DisparityParams& p, cv::Size size = {320, 240}) {
  try {
    DisparityEngine e(p, size);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(DisparityParams, InvalidValuesAreNamed) {
  DisparityParams p;
  EXPECT_EQ(error_of(p), "(no error)");
  p.num_disparities = 40;
  EXPECT_EQ(error_of(p), "DisparityParams.num_disparities = 40: must be a positive multiple of 16");
  p = {};
  p.block_size = 8;
  EXPECT_EQ(error_of(p), "DisparityParams.block_size = 8: must be odd and in 5..255 for BM");
  p.block_size = 3;
  EXPECT_NE(error_of(p).find("block_size = 3"), std::string::npos);
  p.algo = DisparityParams::Algo::sgbm;
  EXPECT_EQ(error_of(p), "(no error)");  // SGBM takes small blocks
  p = {};
  p.uniqueness = 101;
  EXPECT_NE(error_of(p).find("DisparityParams.uniqueness = 101"), std::string::npos);
  p = {};
  p.speckle_range = 0;
  EXPECT_NE(error_of(p).find("DisparityParams.speckle_range = 0"), std::string::npos);
  p = {};
  p.texture_threshold = -1;
  EXPECT_NE(error_of(p).find("DisparityParams.texture_threshold = -1"), std::string::npos);
  p = {};
  p.prefilter_cap = 64;
  EXPECT_NE(error_of(p).find("DisparityParams.prefilter_cap = 64"), std::string::npos);
  p = {};
  p.algo = DisparityParams::Algo::sgbm;
  p.p1 = 100;
  p.p2 = 50;
  EXPECT_EQ(error_of(p), "DisparityParams.p2 = 50: must be > p1 (100)");
  EXPECT_NE(error_of(DisparityParams{}, {50, 40}).find("no columns to match"), std::string::npos);

  DisparityEngine e(DisparityParams{}, {160, 120});
  cv::Mat small(100, 160, CV_8UC1, cv::Scalar(0)), ok(120, 160, CV_8UC1, cv::Scalar(0)), d;
  EXPECT_THROW(e.compute(small, ok, d), std::invalid_argument);
  EXPECT_THROW(e.compute(ok, cv::Mat(120, 160, CV_16UC1), d), std::invalid_argument);
}

// ---- (d) cloud geometry ------------------------------------------------------------------

StereoCalibration test_calibration() {
  StereoCalibration c;
  c.width = 160;
  c.height = 120;
  c.fx = 120;
  c.fy = 118;
  c.cx = 79.5;
  c.cy = 60.2;
  c.baseline_m = 0.12;
  c.mount_x_m = 0.4;
  c.mount_y_m = 0.06;
  c.camera_height_m = 1.1;
  c.camera_pitch_deg = 14;
  return c;
}

TEST(CloudBuilder, GroundPlaneAndWallComeBackExactly) {
  const StereoCalibration c = test_calibration();
  const double p = deg2rad(c.camera_pitch_deg);
  // Rows below the horizon see the ground (z = 0); the top rows see a wall at x = 9 m.
  cv::Mat disp(c.height, c.width, CV_32F, cv::Scalar(-1));
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u) {
      const double b = (v - c.cy) / c.fy;
      // Depth Z of the ray (a, b, 1) hitting z = 0 or x = 9 in the robot frame.
      const double down = std::sin(p) + b * std::cos(p), fwd = std::cos(p) - b * std::sin(p);
      const double z_ground = down > 0 ? c.camera_height_m / down : 1e9;
      const double z_wall = (9.0 - c.mount_x_m) / fwd;
      disp.at<float>(v, u) = static_cast<float>(c.fx * c.baseline_m / std::min(z_ground, z_wall));
    }
  disp.at<float>(100, 20) = std::nanf("");  // invalid pixels are skipped
  disp.at<float>(100, 21) = 0.f;
  const CloudBuilder builder(c, 1, 40.0);
  PointCloud cloud(builder.max_points(disp.size()));
  builder.build(disp, cloud);
  EXPECT_EQ(cloud.size(), static_cast<std::size_t>(c.width * c.height - 2));
  int ground = 0, wall = 0;
  for (const CloudPoint& q : cloud) {
    EXPECT_FLOAT_EQ(q.d, disp.at<float>(static_cast<int>(q.v), static_cast<int>(q.u)));
    const double Z = c.fx * c.baseline_m / q.d;
    const double y_expected = c.mount_y_m - (q.u - c.cx) * Z / c.fx;
    EXPECT_NEAR(q.y, y_expected, 1e-4);
    if (std::abs(q.z) < 1e-3) {
      ++ground;
    } else {
      ++wall;
      EXPECT_NEAR(q.x, 9.0, 1e-3) << "u " << q.u << " v " << q.v << " z " << q.z;
    }
  }
  EXPECT_GT(ground, 1000);
  EXPECT_GT(wall, 1000);

  // Stride, range limit and a full cloud.
  const CloudBuilder strided(c, 4, 5.0);
  EXPECT_EQ(strided.max_points({160, 120}), 40u * 30u);
  PointCloud near_cloud(strided.max_points(disp.size()));
  strided.build(disp, near_cloud);
  EXPECT_GT(near_cloud.size(), 0u);
  for (const CloudPoint& q : near_cloud) {
    EXPECT_EQ(static_cast<int>(q.u) % 4, 0);
    EXPECT_EQ(static_cast<int>(q.v) % 4, 0);
    EXPECT_LE(c.fx * c.baseline_m / q.d, 5.0 + 1e-6);
  }
  PointCloud tiny(10);
  builder.build(disp, tiny);
  EXPECT_EQ(tiny.size(), 10u);
  EXPECT_THROW(builder.build(cv::Mat(120, 160, CV_16SC1), cloud), std::invalid_argument);
  EXPECT_THROW(CloudBuilder(c, 0), std::invalid_argument);
}

// ---- allocations on the per-frame path ---------------------------------------------------

}  // namespace
