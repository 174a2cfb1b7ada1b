// FAR-OD's stereo labels of pyramid windows. Clouds are ray cast through the shared 320x240
// test camera (or its 160x120 scaling), exact points on flat ground z = 0 and on boxes, mapped
// into the robot frame through the nominal mount as the stereo stage maps them; the ground
// plane is the analytic one of the camera's height, pitch and roll.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "nav/farod/stereo_labels.hpp"
#include "nav/stereo/rectifier.hpp"
#include "tests/unit/farod_test_camera.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

using V = Eigen::Vector3d;

// The camera: test::test_camera (farod_test_camera.hpp).
using Camera = test::TestCamera;
constexpr auto camera = test::test_camera;

// The ground z = 0 seen by that camera: in disparity space and in the nominal robot frame.
GroundPlane plane_for(const StereoCalibration& c, double roll_deg) {
  const Camera cam = camera(c, roll_deg);
  const V n(cam.x.z(), cam.y.z(), cam.z.z());  // up, in camera axes
  const double k = c.fx * c.baseline_m / c.camera_height_m;
  GroundPlane g;
  g.valid = true;
  g.disparity = {-k * n.x() / c.fx, -k * n.y() / c.fy,
                 -k * (n.z() - n.x() * c.cx / c.fx - n.y() * c.cy / c.fy)};
  // height = n . P_camera + h; P_robot = mount + R P_camera.
  const V mount(c.mount_x_m, c.mount_y_m, c.camera_height_m);
  g.normal = camera_to_robot(c, n) - camera_to_robot(c, V::Zero());
  g.offset_m = c.camera_height_m - g.normal.dot(mount);
  return g;
}

struct Box {  // axis-aligned, rig frame
  V lo, hi;
};
struct Scene {
  double roll_deg = 0.0;
  std::vector<Box> boxes;
  int stride = 1;                            // every stride-th pixel, both ways
  std::function<bool(double, double)> drop;  // full-image pixels without a disparity
};

// Ray parameter of the nearest hit (ground or box); the ray is o + t d with d . cam.z = 1, so
// t is the depth.
double hit(const Scene& s, const V& o, const V& d) {
  double best = d.z() < 0 ? -o.z() / d.z() : 1e9;
  for (const Box& b : s.boxes) {
    double lo = 0, hi = 1e9;
    for (int a = 0; a < 3; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        if (o[a] < b.lo[a] || o[a] > b.hi[a]) hi = -1;
        continue;
      }
      double t0 = (b.lo[a] - o[a]) / d[a], t1 = (b.hi[a] - o[a]) / d[a];
      if (t0 > t1) std::swap(t0, t1);
      lo = std::max(lo, t0);
      hi = std::min(hi, t1);
    }
    if (lo <= hi && lo > 0) best = std::min(best, lo);
  }
  return best;
}

// full: the pyramid's calibration; the cloud is cast at `size` (the same camera, scaled).
PointCloud make_cloud(const StereoCalibration& full, const Scene& s, cv::Size size = {320, 240}) {
  const StereoCalibration c = scale_calibration(full, size);
  const double scale = static_cast<double>(full.width) / c.width;
  const Camera cam = camera(full, s.roll_deg);
  PointCloud cloud(static_cast<std::size_t>(c.width * c.height));
  for (int v = 0; v < c.height; v += s.stride) {
    for (int u = 0; u < c.width; u += s.stride) {
      if (s.drop && s.drop((u + 0.5) * scale - 0.5, (v + 0.5) * scale - 0.5)) continue;
      const double xn = (u - c.cx) / c.fx, yn = (v - c.cy) / c.fy;
      const double t = hit(s, cam.o, cam.x * xn + cam.y * yn + cam.z);
      if (t > 60.0) continue;
      const V p = camera_to_robot(c, V(xn * t, yn * t, t));
      cloud.push({static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()),
                  static_cast<float>(u), static_cast<float>(v),
                  static_cast<float>(c.fx * c.baseline_m / t)});
    }
  }
  return cloud;
}

// Robot-frame x of the footline at depth z (flat ground, no roll: a footline is one x).
double x_at_depth(const StereoCalibration& c, double z) {
  const double p = deg2rad(c.camera_pitch_deg);
  return c.mount_x_m + (z - c.camera_height_m * std::sin(p)) / std::cos(p);
}

struct Rig {
  StereoCalibration cal = test::farod_test_calibration();
  DistancePyramid pyr{PyramidParams{}, cal};
  StereoLabeler labeler;
  std::vector<WindowLabel> labels;
  GroundPlane g;
  explicit Rig(const StereoLabelParams& p = {}) : labeler(p, PyramidParams{}, cal) {
    labels.resize(labeler.max_windows());
  }
  int run(const Scene& s, cv::Size size = {320, 240}, double scale = -1.0) {
    g = plane_for(cal, s.roll_deg);
    pyr.build(cv::Mat(cal.height, cal.width, CV_8UC3, cv::Scalar(90, 120, 140)), g);
    const PointCloud cloud = make_cloud(cal, s, size);
    return labeler.label(pyr, cloud, scale > 0 ? scale : double(cal.width) / size.width, g, labels);
  }
  double band_m(const PyramidWindow& w) const {
    return pyr.bands()[static_cast<std::size_t>(w.band)].distance_m;
  }
  // The rig-frame y span of a window's columns where they meet its footline.
  std::pair<double, double> lateral(const PyramidWindow& w, double roll_deg) const {
    const double mid = 0.5 * (pyr.params().band_rows - 1);
    const Camera cam = camera(cal, roll_deg);
    double y[2];
    for (int i = 0; i < 2; ++i) {
      const cv::Point2d o = pyr.to_original(w.band, w.x - 0.5 + i * pyr.params().window_w, mid);
      const V p = *ground_point_camera(g, cal, o.x, o.y);
      y[i] = (cam.o + cam.x * p.x() + cam.y * p.y() + cam.z * p.z()).y();
    }
    return {std::min(y[0], y[1]), std::max(y[0], y[1])};
  }
};

bool is(const WindowLabel& l, FarOdLabel want) {
  return l.labeled && l.label == want;
}

Box box_at_depth(const StereoCalibration& c, double z, double half_width, double height) {
  const double x = x_at_depth(c, z);
  return {V(x, -half_width, 0.0), V(x + 0.4, half_width, height)};
}

}  // namespace

TEST(FarodStereoLabels, FlatGroundIsGroundUpToTheLabelDistanceAndUnlabeledBeyond) {
  for (const double max_m : {10.0, 6.0}) {
    StereoLabelParams p;
    p.max_label_distance_m = max_m;
    Rig rig(p);
    const int n = rig.run(Scene{});
    int near = 0;
    for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
      const WindowLabel& l = rig.labels[i];
      EXPECT_EQ(l.obstacle + l.blockers, 0) << i;
      if (rig.band_m(rig.pyr.windows()[i]) <= max_m) {
        ++near;
        EXPECT_TRUE(is(l, FarOdLabel::kGround)) << i << " at " << rig.band_m(rig.pyr.windows()[i]);
        EXPECT_GE(l.ground, p.min_points);
        EXPECT_GT(l.confidence, 0.f);
        EXPECT_LE(l.confidence, 1.f);
      } else {
        EXPECT_FALSE(l.labeled) << i;
        EXPECT_EQ(l.ground, 0) << i;
      }
    }
    EXPECT_GT(near, 40);
    EXPECT_EQ(n, near);
  }
}

// Right side down by 8 deg too: the footprints are rotated rectangles of the original image.
TEST(FarodStereoLabels, ABoxStandingOnAFootlineMakesObstacleWindowsThereAndGroundElsewhere) {
  for (const double roll : {0.0, 8.0}) {
    Rig rig;
    Scene s;
    s.roll_deg = roll;
    s.boxes.push_back(box_at_depth(rig.cal, 8.0, 1.5, 0.8));  // band 12's footline
    rig.run(s);
    int obstacle = 0, ground = 0;
    for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
      const PyramidWindow& w = rig.pyr.windows()[i];
      const WindowLabel& l = rig.labels[i];
      if (rig.band_m(w) < 5.0) {  // in front of the box: its points are beyond every range
        EXPECT_TRUE(is(l, FarOdLabel::kGround)) << i;
        EXPECT_EQ(l.obstacle + l.blockers, 0) << i;
      }
      if (w.band != 12) continue;
      const auto [y0, y1] = rig.lateral(w, roll);
      if (y0 >= -1.5 && y1 <= 1.5) {
        EXPECT_TRUE(is(l, FarOdLabel::kObstacle)) << roll << " " << y0 << ".." << y1;
        obstacle += is(l, FarOdLabel::kObstacle);
      } else if (y1 < -1.8 || y0 > 1.8) {
        EXPECT_TRUE(is(l, FarOdLabel::kGround)) << roll << " " << y0 << ".." << y1;
        ground += is(l, FarOdLabel::kGround);
      }
    }
    EXPECT_GE(obstacle, 1) << roll;  // 3 m of box under 1.8 m windows every 0.45 m
    EXPECT_GE(ground, 4) << roll;
  }
}

TEST(FarodStereoLabels, ABoxAt4mBlocksTheWindowsBehindItAndIsAnObstacleAtItsOwnBand) {
  Rig rig;
  Scene s;
  s.boxes.push_back(box_at_depth(rig.cal, 4.0, 1.5, 1.0));
  rig.run(s);
  // The box's shadow at a forward distance x, from the camera at (mount_x, 0).
  const double xb = x_at_depth(rig.cal, 4.0) - rig.cal.mount_x_m;
  const double shadow = 1.5 * (x_at_depth(rig.cal, 9.51) - rig.cal.mount_x_m) / xb;
  int blocked = 0, clear = 0, obstacle = 0;
  for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
    const PyramidWindow& w = rig.pyr.windows()[i];
    const WindowLabel& l = rig.labels[i];
    const auto [y0, y1] = rig.lateral(w, 0.0);
    if (w.band == 13) {  // 9.51 m
      if (y0 >= -shadow + 0.3 && y1 <= shadow - 0.3) {
        EXPECT_TRUE(is(l, FarOdLabel::kBlocked)) << y0 << ".." << y1;
        EXPECT_EQ(l.ground + l.obstacle, 0);
        blocked += is(l, FarOdLabel::kBlocked);
      } else if (y1 < -shadow - 0.5 || y0 > shadow + 0.5) {
        EXPECT_TRUE(is(l, FarOdLabel::kGround)) << y0 << ".." << y1;
        clear += is(l, FarOdLabel::kGround);
      }
    }
    if (w.band == 8 && y0 >= -1.5 && y1 <= 1.5) {  // 4 m, on the box
      EXPECT_TRUE(is(l, FarOdLabel::kObstacle)) << y0 << ".." << y1;
      obstacle += is(l, FarOdLabel::kObstacle);
    }
    if (w.band < 7) {
      EXPECT_EQ(l.blockers, 0);  // nothing stands in front of the near bands
    }
  }
  EXPECT_GE(blocked, 4);
  EXPECT_GE(clear, 2);
  EXPECT_GE(obstacle, 1);
}

TEST(FarodStereoLabels, TooFewPointsLeaveAWindowUnlabeled) {
  // A textureless strip (no disparity) on the left third: windows inside it see nothing.
  Rig rig;
  Scene hole;
  hole.drop = [](double u, double) { return u < 120.0; };
  rig.run(hole);
  int inside = 0;
  for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
    const PyramidWindow& w = rig.pyr.windows()[i];
    if (std::max(w.u_begin, w.u_end) > 115.0) continue;
    ++inside;
    EXPECT_FALSE(rig.labels[i].labeled) << i;
    EXPECT_EQ(rig.labels[i].ground, 0) << i;
  }
  EXPECT_GT(inside, 10);
  // Every 7th pixel: far windows have a few points, near ones plenty; the rule is min_points.
  Scene sparse;
  sparse.stride = 7;
  rig.run(sparse);
  int few = 0, enough = 0;
  for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
    const WindowLabel& l = rig.labels[i];
    if (rig.band_m(rig.pyr.windows()[i]) > rig.labeler.params().max_label_distance_m) continue;
    const bool ok = l.ground >= rig.labeler.params().min_points;
    EXPECT_EQ(l.labeled, ok) << i << ": " << l.ground << " points";
    few += l.ground > 0 && !ok;
    enough += ok;
  }
  EXPECT_GT(few, 0);
  EXPECT_GT(enough, 0);
}

TEST(FarodStereoLabels, AHalfResolutionCloudGivesNearlyTheSameLabelsThroughCloudScale) {
  Scene s;
  s.boxes = {box_at_depth(test::farod_test_calibration(), 8.0, 1.5, 0.8),
             {V(4.0, 2.0, 0.0), V(4.4, 3.5, 1.0)}};
  Rig full, half;
  full.run(s);
  const auto agreement = [&](double scale) {
    half.run(s, {160, 120}, scale);
    int labeled = 0, same = 0;
    for (std::size_t i = 0; i < full.pyr.windows().size(); ++i) {
      const WindowLabel &a = full.labels[i], &b = half.labels[i];
      if (!a.labeled && !b.labeled) continue;
      ++labeled;
      same += a.labeled == b.labeled && a.label == b.label;
    }
    return static_cast<double>(same) / std::max(labeled, 1);
  };
  const double right = agreement(2.0);
  EXPECT_GT(right, 0.9);
  // The same cloud taken for a full-resolution one: pixels and depths both wrong.
  EXPECT_LT(agreement(1.0), 0.5);
  half.run(s, {160, 120});
  int kinds[kFarOdClasses] = {};
  for (std::size_t i = 0; i < half.pyr.windows().size(); ++i)
    if (half.labels[i].labeled) ++kinds[index_of(half.labels[i].label)];
  for (int k = 0; k < kFarOdClasses; ++k) EXPECT_GT(kinds[k], 0) << k;  // all three kinds
}

namespace {

// The world point under a window's foot, for a robot at `pose`.
Pose2 foot_world(const DistancePyramid& pyr, const PyramidWindow& w, const Pose2& pose) {
  const auto f = pyr.foot_robot(w);
  return pose.compose({f->x(), f->y(), 0.0});
}

std::pair<long, long> leaf_of(const LabelQuadTree& t, const Pose2& p) {
  const double h = 0.5 * t.params().side_m;
  return {static_cast<long>(std::floor((p.x - t.params().centre_x + h) / t.leaf_size())),
          static_cast<long>(std::floor((p.y - t.params().centre_y + h) / t.leaf_size()))};
}

}  // namespace

TEST(FarodStereoLabels, AccumulatedLabelsComeBackAtTheSameWorldPlaceAfterTheRobotMoves) {
  Rig rig;
  Scene s;
  s.boxes.push_back(box_at_depth(rig.cal, 8.0, 1.5, 0.8));
  rig.run(s);
  LabelQuadTree tree;
  const Pose2 a{3.0, -2.0, 0.4};
  const std::int64_t t0 = 1'000'000'000;
  int entered = 0;
  for (const WindowLabel& l : std::span(rig.labels).first(rig.pyr.windows().size()))
    entered += l.labeled && l.label != FarOdLabel::kBlocked;
  ASSERT_GT(entered, 50);
  EXPECT_EQ(rig.labeler.accumulate(rig.pyr, rig.labels, a, t0, tree), entered);
  struct Entry {
    std::pair<long, long> leaf;
    FarOdLabel label;
    int band;
  };
  std::vector<Entry> first;
  for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
    if (is(rig.labels[i], FarOdLabel::kGround) || is(rig.labels[i], FarOdLabel::kObstacle))
      first.push_back({leaf_of(tree, foot_world(rig.pyr, rig.pyr.windows()[i], a)),
                       rig.labels[i].label, rig.pyr.windows()[i].band});
  }

  // Forward by the spacing of the 6.7 and 8 m footlines, and aside so that the nearer band's
  // windows fall on the farther one's; then no stereo at all: every label is the tree's.
  const auto foot_y = [&](int band, std::size_t j) -> double {
    for (const PyramidWindow& w : rig.pyr.windows())
      if (w.band == band && j-- == 0) return rig.pyr.foot_robot(w)->y();
    return NAN;
  };
  const double dy = std::remainder(foot_y(12, 0) - foot_y(11, 0), foot_y(11, 0) - foot_y(11, 1));
  const Pose2 b = a.compose({x_at_depth(rig.cal, 8.0) - x_at_depth(rig.cal, 6.73), dy, 0.0});
  rig.run(Scene{}, {320, 240});
  std::vector<WindowLabel> none(rig.labeler.max_windows());
  std::vector<LabelCell> cells(rig.labeler.max_windows());
  const int trainable = rig.labeler.lookup(rig.pyr, none, b, t0, tree, cells);
  int matched = 0, obstacles = 0, moved = 0;
  for (std::size_t i = 0; i < rig.pyr.windows().size(); ++i) {
    const PyramidWindow& w = rig.pyr.windows()[i];
    const auto leaf = leaf_of(tree, foot_world(rig.pyr, w, b));
    const auto same = [&](const Entry& e) { return e.leaf == leaf; };
    const auto it = std::find_if(first.begin(), first.end(), same);
    if (it == first.end()) {
      EXPECT_FALSE(cells[i].known()) << i;
      continue;
    }
    // Two labels of frame 1 in one leaf: accumulated, and not what this test is about.
    if (std::count_if(first.begin(), first.end(), same) > 1) continue;
    FarOdLabel got;
    ASSERT_TRUE(to_label(cells[i].decision, got)) << i;
    EXPECT_EQ(got, it->label) << i;
    ++matched;
    obstacles += got == FarOdLabel::kObstacle;
    moved += w.band != it->band;
  }
  EXPECT_EQ(trainable, matched);
  EXPECT_GT(matched, 10);
  EXPECT_GT(obstacles, 0);
  EXPECT_GT(moved, 0);  // seen through another band than the one that labelled it
}

TEST(FarodStereoLabels, SmoothingIsTheQuadTreesAndBlockedStaysAPerFrameLabel) {
  Rig rig;
  Scene s;
  s.boxes.push_back(box_at_depth(rig.cal, 4.0, 1.5, 1.0));
  rig.run(s);
  LabelQuadTreeParams tp;
  tp.half_life_s = 10.0;
  LabelQuadTree tree(tp);
  const Pose2 pose{-1.0, 2.0, -0.3};
  rig.labeler.accumulate(rig.pyr, rig.labels, pose, 0, tree);
  const std::size_t n = rig.pyr.windows().size();
  std::vector<LabelCell> now(n), later(n);
  rig.labeler.lookup(rig.pyr, rig.labels, pose, 0, tree, now);
  rig.labeler.lookup(rig.pyr, rig.labels, pose, 10'000'000'000, tree, later);
  int blocked = 0, decayed = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const WindowLabel& l = rig.labels[i];
    const Pose2 f = foot_world(rig.pyr, rig.pyr.windows()[i], pose);
    if (is(l, FarOdLabel::kBlocked)) {
      ++blocked;
      EXPECT_EQ(now[i].decision, LabelDecision::kBlocked);
      EXPECT_FLOAT_EQ(now[i].confidence, l.confidence);
      EXPECT_EQ(later[i].decision, LabelDecision::kBlocked);  // this frame's, not decayed
      EXPECT_EQ(tree.query(f.x, f.y, 0).blocked, 0.f);        // and not stored
      continue;
    }
    if (l.blockers > 0 && l.blockers >= l.ground + l.obstacle) {  // possibly hidden
      EXPECT_FALSE(now[i].known());
      continue;
    }
    const LabelCell q = tree.query(f.x, f.y, 10'000'000'000);
    EXPECT_EQ(later[i].decision, q.decision) << i;
    EXPECT_FLOAT_EQ(later[i].ground, q.ground) << i;
    EXPECT_FLOAT_EQ(later[i].obstacle, q.obstacle) << i;
    if (!now[i].known()) continue;
    EXPECT_NEAR(later[i].ground + later[i].obstacle, 0.5 * (now[i].ground + now[i].obstacle), 1e-4)
        << i;
    ++decayed;
  }
  EXPECT_GE(blocked, 4);
  EXPECT_GT(decayed, 30);
  // A window whose view is mostly blockers this frame, too few to label, does not get the
  // location's label: its pixels show the occluder.
  std::size_t k = 0;
  while (k < n && !now[k].known()) ++k;
  ASSERT_LT(k, n);
  std::vector<WindowLabel> hidden(rig.labels.begin(), rig.labels.end());
  hidden[k] = WindowLabel{};
  hidden[k].blockers = 3;
  hidden[k].ground = 3;
  std::vector<LabelCell> out(n);
  rig.labeler.lookup(rig.pyr, hidden, pose, 0, tree, out);
  EXPECT_FALSE(out[k].known());
  hidden[k].blockers = 2;
  rig.labeler.lookup(rig.pyr, hidden, pose, 0, tree, out);
  EXPECT_TRUE(out[k].known());
}

TEST(FarodStereoLabels, LabelAccumulateAndLookupDoNotAllocate) {
  Rig rig;
  Scene s;
  s.roll_deg = 5.0;
  s.boxes.push_back(box_at_depth(rig.cal, 4.0, 1.5, 1.0));
  rig.g = plane_for(rig.cal, s.roll_deg);
  rig.pyr.build(cv::Mat(rig.cal.height, rig.cal.width, CV_8UC3, cv::Scalar::all(100)), rig.g);
  const PointCloud cloud = make_cloud(rig.cal, s, {160, 120});
  LabelQuadTree tree;
  std::vector<LabelCell> cells(rig.labeler.max_windows());
  int labeled = 0, trainable = 0;
  const Allocations n = count_allocations([&] {
    for (int frame = 0; frame < 2; ++frame) {
      labeled = rig.labeler.label(rig.pyr, cloud, 2.0, rig.g, rig.labels);
      rig.labeler.accumulate(rig.pyr, rig.labels, Pose2{0.5 * frame, 0, 0}, frame, tree);
      trainable =
          rig.labeler.lookup(rig.pyr, rig.labels, Pose2{0.5 * frame, 0, 0}, frame, tree, cells);
    }
  });
  EXPECT_EQ(n.news, 0);
  if (n.mallocs >= 0) {
    EXPECT_EQ(n.mallocs, 0);
  }
  EXPECT_GT(labeled, 50);
  EXPECT_GT(trainable, 50);
  EXPECT_EQ(probe_news(), 2);  // the counter counts
}

TEST(FarodStereoLabels, BadParametersAndArgumentsThrowNamingThem) {
  const StereoCalibration c = test::farod_test_calibration();
  const auto message = [&](const std::function<void(StereoLabelParams&)>& edit) {
    StereoLabelParams p;
    edit(p);
    try {
      StereoLabeler l(p, PyramidParams{}, c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  const auto has = [](const std::string& m, const char* name) {
    return m.find(name) != std::string::npos;
  };
  EXPECT_PRED2(has, message([](auto& p) { p.ground_tolerance_m = -0.1; }), "ground_tolerance_m");
  EXPECT_PRED2(has, message([](auto& p) { p.obstacle_min_height_m = 0.05; }),
               "obstacle_min_height_m");
  EXPECT_PRED2(has, message([](auto& p) { p.robot_height_m = 0.1; }), "robot_height_m");
  EXPECT_PRED2(has, message([](auto& p) { p.max_label_distance_m = 0; }), "max_label_distance_m");
  EXPECT_PRED2(has, message([](auto& p) { p.depth_band_steps = NAN; }), "depth_band_steps");
  EXPECT_PRED2(has, message([](auto& p) { p.blocked_margin = 1.0; }), "blocked_margin");
  EXPECT_PRED2(has, message([](auto& p) { p.min_points = 0; }), "min_points");
  EXPECT_PRED2(has, message([](auto& p) { p.blocked_fraction = 1.0; }), "blocked_fraction");
  EXPECT_PRED2(has, message([](auto& p) { p.obstacle_min_points = 0; }), "obstacle_min_points");
  EXPECT_PRED2(has, message([](auto& p) { p.obstacle_fraction = 0; }), "obstacle_fraction");
  EXPECT_PRED2(has, message([](auto& p) { p.ground_max_obstacle_fraction = -1; }),
               "ground_max_obstacle_fraction");
  EXPECT_PRED2(has, message([](auto& p) { p.confident_points = 0; }), "confident_points");
  EXPECT_EQ(message([](auto&) {}), "no throw");

  Rig rig;
  rig.run(Scene{});
  const PointCloud cloud = make_cloud(rig.cal, Scene{});
  EXPECT_THROW(rig.labeler.label(rig.pyr, cloud, 0.0, rig.g, rig.labels), std::invalid_argument);
  EXPECT_THROW(rig.labeler.label(rig.pyr, cloud, NAN, rig.g, rig.labels), std::invalid_argument);
  std::vector<WindowLabel> small(rig.pyr.windows().size() - 1);
  EXPECT_THROW(rig.labeler.label(rig.pyr, cloud, 1.0, rig.g, small), std::invalid_argument);
  // A labeler for another pyramid geometry.
  PyramidParams other;
  other.bands = 20;
  StereoLabeler wrong(StereoLabelParams{}, other, rig.cal);
  EXPECT_THROW(wrong.label(rig.pyr, cloud, 1.0, rig.g, rig.labels), std::invalid_argument);
}
