// Ground plane estimation (Hough + least squares, RANSAC) on simulated ground truth: the
// renderer's depth gives exact points, the world's terrain the true plane under them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include <Eigen/Dense>

#include "ground_truth_cloud.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "sim_test_world.hpp"

using namespace nearfar;
using namespace nearfar::sim;

#include "alloc_probe.hpp"

namespace {

using Method = GroundParams::Method;

const World& field() {
  static const World w = load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/field.yaml");
  return w;
}
const World& course1() {
  static const World w =
      load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/course1.yaml");
  return w;
}
// A planar ramp: the flank of a hill far wider than the view, where it is steepest (its
// inflection ring, ~7 degrees), is a plane to a few millimetres over the 12 m the estimator uses.
const World& ramp() {
  static const World w = parse_world(R"(
name: ramp
seed: 5
terrain: {origin: [-30, -30], size: [60, 60], resolution: 0.5, material: grass,
          hills: [{at: [0, 300], radius: 300, height: 60}],
          roughness: {amplitude: 0.02, wavelength: 3}}
obstacles:
  - {type: box, at: [6, 1.5], size: [1, 1, 1]}
  - {type: box, at: [-1.5, 6], size: [1, 1, 1]}
regions: {start: {pose: [0, 0, 0]}, goal: {at: [20, 0]}}
)",
                                     "ramp.yaml");
  return w;
}
const World& flat() {
  static const World w = worlds_for_tests::textured_field();
  return w;
}

CameraParams camera160() {
  CameraParams cp;
  cp.width = 160;
  cp.height = 120;
  return cp;
}

GroundPlane plane_from_fit(const Eigen::Matrix3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d pqh = a.ldlt().solve(b);
  GroundPlane g;
  const double k = 1.0 / std::sqrt(1.0 + pqh.x() * pqh.x() + pqh.y() * pqh.y());
  g.normal = Eigen::Vector3d(-pqh.x() * k, -pqh.y() * k, k);
  g.offset_m = -pqh.z() * k;
  g.valid = true;
  return g;
}

// The true local ground: least squares z = p x + q y + h (robot frame) on the terrain surface
// itself, sampled evenly over the ground the camera sees within `max_range` (every 0.1 m of the
// robot's x-y plane whose terrain point projects into the image), so that it owes nothing to
// how the image samples the ground.
GroundPlane true_plane(const World& w, const truth::Chassis& ch, const StereoCalibration& c,
                       double max_range) {
  const truth::CameraAxes cam = truth::camera_in_robot(c);
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (double x = 0.0; x <= max_range; x += 0.1) {
    for (double y = -max_range; y <= max_range; y += 0.1) {
      if (std::hypot(x, y) > max_range) continue;
      const V3 q = ch.to_world({static_cast<float>(x), static_cast<float>(y), 0.f});
      const V3 g{q.x, q.y, w.terrain.height(q.x, q.y)};
      const V3 d = g - ch.base;  // back into the robot frame
      const V3 p{dot(d, ch.fwd), dot(d, ch.left), dot(d, ch.up)};
      const V3 pc = p - cam.origin;
      const double zc = dot(pc, cam.z);
      if (zc < 0.1) continue;
      const double u = c.cx + c.fx * dot(pc, cam.x) / zc, v = c.cy + c.fy * dot(pc, cam.y) / zc;
      if (u < 0 || v < 0 || u > c.width - 1 || v > c.height - 1) continue;
      const Eigen::Vector3d s(p.x, p.y, 1.0);
      a += s * s.transpose();
      b += s * p.z;
    }
  }
  return plane_from_fit(a, b);
}

// The same fit on the cloud's own terrain points: what an estimator that found every ground
// point and nothing else would report.
GroundPlane seen_plane(const truth::Frame& f, double max_range) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < f.cloud.size(); ++i) {
    const CloudPoint& p = f.cloud[i];
    if (!f.on_terrain[i] || std::hypot(p.x, p.y) > max_range) continue;
    const Eigen::Vector3d s(p.x, p.y, 1.0);
    a += s * s.transpose();
    b += s * p.z;
  }
  return plane_from_fit(a, b);
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return rad2deg(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

struct Scene {
  const char* name;
  const World* world;
  Pose2 pose;
  double pitch_deg = 0.0, roll_deg = 0.0;  // extra chassis tilt (a wheel on a rock)
};

// Where the ground in view is a plane (to the terrain's roughness): the true plane is the
// terrain's.
std::vector<Scene> planar_scenes() {
  return {
      {"flat start", &flat(), {0, 0, 0}},
      {"flat turned", &flat(), {2, 1, 0.4}},
      {"flat nose up, rolled", &flat(), {0, 0, 0}, -4.0, 3.0},
      {"flat nose down, rolled", &flat(), {1, -1, -0.3}, 3.0, -5.0},
      {"ramp up", &ramp(), {0, 0, kPi / 2}},
      {"ramp across", &ramp(), {0, 0, 0}},
      {"ramp down", &ramp(), {0, 0, -kPi / 2}},
      {"ramp diagonal", &ramp(), {0, 0, kPi / 4}},
      {"ramp across, nose down", &ramp(), {0, 0, 0}, 5.0, -2.0},
  };
}

// The paper's kind of ground: rolling grass with trees, bushes and buildings.
std::vector<Scene> rolling_scenes() {
  return {
      {"field start", &field(), {0, 0, 0}},
      {"field track", &field(), {10, 0, 0}},
      {"field turned", &field(), {5, -3, 0.6}},
      {"field hill flank", &field(), {30, 3, 0}},
      {"field facing hill", &field(), {30, 3, kPi / 2}},
      {"field nose up, rolled", &field(), {0, 0, 0}, -4.0, 3.0},
      {"course1 start", &course1(), {0, 0, 0}},
      {"course1 road", &course1(), {20, -3.4, -0.6}},
      {"course1 climb", &course1(), {62, -8.4, 0.2}},
      {"field facing the shed", &field(), {35.5, 10.5, 0.4}},
      {"course1 dead end", &course1(), {31, 2.6, 0.05}},
  };
}

struct Error {
  double normal_deg, offset_m, camera_height_m;
};

Error compare(const GroundPlane& g, const GroundPlane& truth, const StereoCalibration& c) {
  return {angle_deg(g.normal, truth.normal), g.offset_m - truth.offset_m,
          g.camera_height_m - truth.height_of(c.mount_x_m, c.mount_y_m, c.camera_height_m)};
}

void check_scenes(const std::vector<Scene>& scenes, bool planar) {
  for (const Scene& s : scenes) {
    StereoRenderer r(*s.world, camera160());
    const StereoCalibration& calib = r.calibration();
    const truth::Frame f = truth::render_frame(
        *s.world, r, truth::chassis_at(*s.world, s.pose, s.pitch_deg, s.roll_deg));
    for (Method m : {Method::hough, Method::ransac}) {
      GroundParams gp;
      gp.method = m;
      GroundEstimator est(gp, calib);
      const GroundPlane truth = planar ? true_plane(*s.world, f.chassis, calib, gp.max_range_m)
                                       : seen_plane(f, gp.max_range_m);
      const GroundPlane g = est.estimate(f.cloud);
      const char* mn = m == Method::hough ? "hough" : "ransac";
      ASSERT_TRUE(g.valid) << s.name << " " << mn << ": " << g.failure;
      const Error e = compare(g, truth, calib);
      std::printf(
          "%-24s %-6s %5zu points, inliers %.2f: normal %.3f deg, offset %+.4f m, "
          "camera height %.3f (%+.4f) pitch %.2f roll %.2f\n",
          s.name, mn, f.cloud.size(), g.inlier_ratio, e.normal_deg, e.offset_m, g.camera_height_m,
          e.camera_height_m, g.pitch_deg, g.roll_deg);
      EXPECT_LT(e.normal_deg, 1.0) << s.name << " " << mn;
      EXPECT_LT(std::fabs(e.offset_m), 0.03) << s.name << " " << mn;
      EXPECT_LT(std::fabs(e.camera_height_m), 0.03) << s.name << " " << mn;
    }
  }
}

}  // namespace

TEST(GroundPlane, BothMethodsFindTheTerrainPlaneWhereTheGroundIsPlanar) {
  check_scenes(planar_scenes(), true);
}

// Rolling ground is not a plane, and which plane fits it best depends on how the points are
// weighted (the image samples near ground densely): the reference is the least-squares plane of
// the cloud's own terrain points (World::terrain tells them from trees, bushes and buildings),
// i.e. what a perfect ground segmentation would give.
TEST(GroundPlane, BothMethodsFindTheSeenTerrainsPlaneOnRollingGround) {
  check_scenes(rolling_scenes(), false);
}

TEST(GroundPlane, CameraHeightIsTheCalibratedOneOnFlatGround) {
  for (const Pose2& pose : {Pose2{0, 0, 0}, Pose2{2, 1, 0.4}, Pose2{4, -1, -0.3}}) {
    StereoRenderer r(flat(), camera160());
    const truth::Frame f = truth::render_frame(flat(), r, truth::chassis_at(flat(), pose));
    for (Method m : {Method::hough, Method::ransac}) {
      GroundParams gp;
      gp.method = m;
      GroundEstimator est(gp, r.calibration());
      const GroundPlane g = est.estimate(f.cloud);
      ASSERT_TRUE(g.valid) << g.failure;
      EXPECT_NEAR(g.camera_height_m, r.calibration().camera_height_m, 0.03);
      EXPECT_NEAR(g.pitch_deg, r.calibration().camera_pitch_deg, 1.0);
      EXPECT_NEAR(g.roll_deg, 0.0, 1.0);
    }
  }
}

namespace {

// The disparity-space plane's worst error over the ground pixels within the estimator's range
// (true disparity from the renderer's depth).
double worst_disparity_error(const truth::Frame& f, const GroundPlane& g, double max_range,
                             int* n) {
  double worst = 0.0;
  *n = 0;
  for (std::size_t i = 0; i < f.cloud.size(); ++i) {
    const CloudPoint& p = f.cloud[i];
    if (!f.on_terrain[i] || std::hypot(p.x, p.y) > max_range) continue;
    const double pred = g.disparity[0] * p.u + g.disparity[1] * p.v + g.disparity[2];
    worst = std::max(worst, std::fabs(pred - p.d));
    ++*n;
  }
  return worst;
}

}  // namespace

TEST(GroundPlane, DisparityPlanePredictsTheDisparityOfGroundPixels) {
  for (const Scene& s : planar_scenes()) {
    StereoRenderer r(*s.world, camera160());
    const truth::Frame f = truth::render_frame(
        *s.world, r, truth::chassis_at(*s.world, s.pose, s.pitch_deg, s.roll_deg));
    for (Method m : {Method::hough, Method::ransac}) {
      GroundParams gp;
      gp.method = m;
      GroundEstimator est(gp, r.calibration());
      const GroundPlane g = est.estimate(f.cloud);
      ASSERT_TRUE(g.valid) << g.failure;
      int n = 0;
      const double worst = worst_disparity_error(f, g, gp.max_range_m, &n);
      std::printf(
          "%-24s %d ground pixels, worst disparity error %.3f px (d = %.4f u + %.4f v "
          "+ %.3f)\n",
          s.name, n, worst, g.disparity[0], g.disparity[1], g.disparity[2]);
      EXPECT_GT(n, 5000);
      EXPECT_LT(worst, 0.5) << s.name;
    }
  }
}

namespace {

// An ideal flat ground through every pixel of the calibrated camera, on a chassis pitched
// `pitch_deg` (nose down positive) and rolled `roll_deg` (right side down positive) on it. In the
// robot frame the ground's normal is then (-sin p, cos p sin r, cos p cos r).
PointCloud synthetic_ground(const StereoCalibration& c, double pitch_deg, double roll_deg,
                            Eigen::Vector3d* normal = nullptr) {
  const double p = deg2rad(pitch_deg), r = deg2rad(roll_deg);
  const Eigen::Vector3d n(-std::sin(p), std::cos(p) * std::sin(r), std::cos(p) * std::cos(r));
  if (normal) *normal = n;
  const truth::CameraAxes a = truth::camera_in_robot(c);
  auto e = [](V3 v) { return Eigen::Vector3d(v.x, v.y, v.z); };
  const Eigen::Vector3d o = e(a.origin);
  PointCloud cloud(static_cast<std::size_t>(c.width) * c.height);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const Eigen::Vector3d dir =
          e(a.x) * ((u - c.cx) / c.fx) + e(a.y) * ((v - c.cy) / c.fy) + e(a.z);
      const double t = -n.dot(o) / n.dot(dir);  // = depth along the optical axis
      if (!(t > 0)) continue;
      const Eigen::Vector3d q = o + t * dir;
      if (std::hypot(q.x(), q.y()) > 30) continue;
      cloud.push({static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()),
                  static_cast<float>(u), static_cast<float>(v),
                  static_cast<float>(c.disparity_px(t))});
    }
  }
  return cloud;
}

PointCloud cloud_of(const std::vector<Eigen::Vector3d>& pts) {
  PointCloud c(pts.size());
  for (const Eigen::Vector3d& p : pts)
    c.push({static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), 80.f,
            60.f, 5.f});
  return c;
}

StereoCalibration calib160() {
  return camera160().calibration();
}

}  // namespace

TEST(GroundPlane, PitchAndRollAreTheCameraAnglesRelativeToThePlane) {
  const StereoCalibration c = calib160();
  const double p0 = deg2rad(c.camera_pitch_deg);
  struct Tilt {
    double pitch, roll;
  };
  for (const Tilt t :
       {Tilt{0, 0}, Tilt{3, 0}, Tilt{-4, 0}, Tilt{0, 4}, Tilt{0, -6}, Tilt{-2, -3}}) {
    Eigen::Vector3d n;
    const PointCloud cloud = synthetic_ground(c, t.pitch, t.roll, &n);
    for (Method m : {Method::hough, Method::ransac}) {
      GroundParams gp;
      gp.method = m;
      GroundEstimator est(gp, c);
      const GroundPlane g = est.estimate(cloud);
      ASSERT_TRUE(g.valid) << g.failure;
      EXPECT_LT(angle_deg(g.normal, n), 0.01);
      EXPECT_NEAR(g.offset_m, 0.0, 1e-3);
      EXPECT_NEAR(g.inlier_ratio, 1.0, 1e-9);
      // The optical axis (cos p0, 0, -sin p0) against the plane; the image's right (0, -1, 0).
      const double tp = deg2rad(t.pitch), tr = deg2rad(t.roll);
      const double pitch = rad2deg(
          std::asin(std::sin(tp) * std::cos(p0) + std::cos(tp) * std::cos(tr) * std::sin(p0)));
      const double roll = rad2deg(std::asin(std::cos(tp) * std::sin(tr)));
      EXPECT_NEAR(g.pitch_deg, pitch, 0.01) << t.pitch << " " << t.roll;
      EXPECT_NEAR(g.roll_deg, roll, 0.01) << t.pitch << " " << t.roll;
      // Tilted one way only, the angles add: nose down looks further down, right side down
      // rolls the camera right side down.
      if (t.roll == 0) {
        EXPECT_NEAR(g.pitch_deg, c.camera_pitch_deg + t.pitch, 0.01);
      }
      if (t.pitch == 0) {
        EXPECT_NEAR(g.roll_deg, t.roll, 0.01);
      }
      EXPECT_NEAR(g.camera_height_m,
                  n.dot(Eigen::Vector3d(c.mount_x_m, c.mount_y_m, c.camera_height_m)), 1e-3);
    }
  }
}

TEST(GroundPlane, DegenerateInputsFailWithTheirReason) {
  const StereoCalibration c = calib160();
  std::vector<Eigen::Vector3d> ten, wall, line, steep, scatter;
  for (int i = 0; i < 10; ++i) ten.emplace_back(2.0 + i, 0.1 * i, 0.0);
  for (double y = -3; y <= 3; y += 0.05)
    for (double z = 0; z <= 2; z += 0.05) wall.emplace_back(3.0, y, z);
  for (int i = 0; i < 1000; ++i) line.emplace_back(1.0 + 0.009 * i, 0.0, 0.0);
  for (double x = 1; x <= 10; x += 0.1)
    for (double y = -3; y <= 3; y += 0.1) steep.emplace_back(x, y, std::tan(deg2rad(30)) * x);
  std::uint64_t s = 99;
  auto uniform = [&s]() {  // splitmix64 to [0, 1)
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  };
  for (int i = 0; i < 3000; ++i)
    scatter.emplace_back(10 * uniform(), 10 * uniform() - 5, 5 * uniform() - 1);
  struct Case {
    const char* name;
    PointCloud cloud;
    const char* reason;
  };
  const Case cases[] = {
      {"empty", PointCloud(), "too few points"},
      {"10 points", cloud_of(ten), "too few points"},
      {"vertical wall", cloud_of(wall), "degenerate"},
      {"collinear", cloud_of(line), "degenerate"},
      {"30 degree bank from the robot's feet", cloud_of(steep), "degenerate"},
      {"scattered points", cloud_of(scatter), "no consensus"},
  };
  for (const Case& k : cases) {
    for (Method m : {Method::hough, Method::ransac}) {
      GroundParams gp;
      gp.method = m;
      GroundEstimator est(gp, c);
      const GroundPlane g = est.estimate(k.cloud);
      EXPECT_FALSE(g.valid) << k.name;
      EXPECT_STREQ(g.failure, k.reason) << k.name << (m == Method::hough ? " hough" : " ransac");
    }
  }
}

TEST(GroundPlane, PointsBeyondMaxRangeAreNotUsed) {
  // Flat ground to 30 m with a false "ground" 0.5 m up beyond 12 m: only the near plane counts.
  const StereoCalibration c = calib160();
  std::vector<Eigen::Vector3d> pts;
  for (double x = 1; x <= 30; x += 0.1)
    for (double y = -3; y <= 3; y += 0.25) pts.emplace_back(x, y, std::hypot(x, y) > 12 ? 0.5 : 0);
  for (Method m : {Method::hough, Method::ransac}) {
    GroundParams gp;
    gp.method = m;
    GroundEstimator est(gp, c);
    const GroundPlane g = est.estimate(cloud_of(pts));
    ASSERT_TRUE(g.valid) << g.failure;
    EXPECT_NEAR(g.offset_m, 0.0, 1e-6);
    EXPECT_LT(angle_deg(g.normal, Eigen::Vector3d::UnitZ()), 1e-3);
  }
}

TEST(GroundPlane, RansacIsDeterministicForASeed) {
  StereoRenderer r(course1(), camera160());
  const truth::Frame f =
      truth::render_frame(course1(), r, truth::chassis_at(course1(), {20, -3.4, -0.6}, 2.0, -1.0));
  GroundParams gp;
  gp.method = Method::ransac;
  gp.seed = 12345;
  gp.ransac_iterations = 20;
  GroundEstimator a(gp, r.calibration()), b(gp, r.calibration());
  const GroundPlane ga = a.estimate(f.cloud), ga2 = a.estimate(f.cloud), gb = b.estimate(f.cloud);
  ASSERT_TRUE(ga.valid) << ga.failure;
  for (const GroundPlane* g : {&ga2, &gb}) {
    EXPECT_EQ(g->normal, ga.normal);
    EXPECT_EQ(g->offset_m, ga.offset_m);
    EXPECT_EQ(g->disparity, ga.disparity);
    EXPECT_EQ(g->inlier_ratio, ga.inlier_ratio);
  }
}

TEST(GroundPlane, EstimateAllocatesNothing) {
  StereoRenderer r(course1(), camera160());
  const truth::Frame f = truth::render_frame(course1(), r, truth::chassis_at(course1(), {0, 0, 0}));
  std::vector<Eigen::Vector3d> wall;
  for (double y = -3; y <= 3; y += 0.05)
    for (double z = 0; z <= 2; z += 0.05) wall.emplace_back(3.0, y, z);
  const PointCloud walls = cloud_of(wall), empty;
  // A cloud bigger than the buffers (four frames' worth) is strided, not copied.
  PointCloud big(4 * f.cloud.size());
  for (int k = 0; k < 4; ++k)
    for (const CloudPoint& p : f.cloud) big.push(p);
  ASSERT_EQ(probe_news(), 2);  // the counter itself works
  for (Method m : {Method::hough, Method::ransac}) {
    GroundParams gp;
    gp.method = m;
    GroundEstimator est(gp, r.calibration());
    GroundPlane g1, g2, g3, g4;
    const Allocations a = count_allocations([&] {
      g1 = est.estimate(f.cloud);
      g2 = est.estimate(walls);
      g3 = est.estimate(empty);
      g4 = est.estimate(big);
    });
    EXPECT_EQ(a.news, 0);
    if (a.mallocs >= 0) {
      EXPECT_EQ(a.mallocs, 0);
    }
    EXPECT_TRUE(g1.valid);
    EXPECT_FALSE(g2.valid);
    EXPECT_FALSE(g3.valid);
    EXPECT_TRUE(g4.valid);
  }
}

TEST(GroundPlane, BadParametersThrowNamingTheParameter) {
  auto expect_throw = [](GroundParams gp, const char* name) {
    try {
      GroundEstimator est(gp, calib160());
      ADD_FAILURE() << name << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  GroundParams gp;
  gp.inlier_threshold_m = 0;
  expect_throw(gp, "inlier_threshold_m");
  gp = {};
  gp.min_points = 2;
  expect_throw(gp, "min_points");
  gp = {};
  gp.max_tilt_deg = 90;
  expect_throw(gp, "max_tilt_deg");
  gp = {};
  gp.max_range_m = -1;
  expect_throw(gp, "max_range_m");
  gp = {};
  gp.hough_roll_bins = 0;
  expect_throw(gp, "hough_roll_bins");
  gp = {};
  gp.hough_offset_range_m = 0;
  expect_throw(gp, "hough_offset_range_m");
  gp = {};
  gp.ransac_iterations = 0;
  expect_throw(gp, "ransac_iterations");
  StereoCalibration bad = calib160();
  bad.width = 0;
  EXPECT_THROW(GroundEstimator(GroundParams{}, bad), std::invalid_argument);
}
