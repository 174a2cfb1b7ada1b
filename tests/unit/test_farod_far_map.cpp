// FAR-OD's map: pyramid windows' class probabilities projected to 5-35 m, moved by the robot's
// motion, and merged with the near (FAST-OD) map. The pyramid is built on flat ground seen by
// the FAR-OD test camera (320x240, 1 m high, pitched 12 degrees); its plane is the analytic one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "nav/core/geometry.hpp"
#include "nav/farod/far_map.hpp"
#include "nav/farod/pyramid.hpp"
#include "tests/unit/farod_test_camera.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

constexpr FarOdProbs kGround{0.90f, 0.05f, 0.05f};
constexpr FarOdProbs kObstacle{0.05f, 0.90f, 0.05f};
// Blocked, with a lean towards ground: still little evidence about the foot.
constexpr FarOdProbs kBlocked{0.08f, 0.02f, 0.90f};

// The ground z = 0 of the robot frame in disparity space: a camera h above it, pitched down by
// p, sees d = fx B / h * (cos p * (v - cy) / fy + sin p).
GroundPlane flat_ground(const StereoCalibration& c) {
  const double p = deg2rad(c.camera_pitch_deg), k = c.fx * c.baseline_m / c.camera_height_m;
  GroundPlane g;
  g.valid = true;
  g.disparity = {0.0, k * std::cos(p) / c.fy, k * (std::sin(p) - std::cos(p) * c.cy / c.fy)};
  return g;
}

struct Scene {
  StereoCalibration cal = test::farod_test_calibration();
  DistancePyramid pyr{PyramidParams{}, cal};
  Scene() {
    const cv::Mat img(cal.height, cal.width, CV_8UC3, cv::Scalar(90, 110, 100));
    pyr.build(img, flat_ground(cal));
  }
  double foot_range(std::size_t i) const {
    const auto f = pyr.foot_robot(pyr.windows()[i]);
    return f ? std::hypot(f->x(), f->y()) : -1.0;
  }
};

double range_of_cell(const VehicleMap& m, int a, int r) {
  const Vec2 c = m.centre_of(a, r);
  return std::hypot(c.x, c.y);
}

TEST(FarMap, FootPointsLieOnTheGround) {
  // The fixture's plane must be the ground the windows' feet are put on.
  const Scene s;
  ASSERT_GT(s.pyr.windows().size(), 100u);
  for (const PyramidWindow& w : s.pyr.windows()) {
    const auto f = s.pyr.foot_robot(w);
    ASSERT_TRUE(f);
    EXPECT_NEAR(f->z(), 0.0, 1e-6);
  }
}

TEST(FarMap, FlatGroundGivesLowCostFrom5To35m) {
  const Scene s;
  const FarMapParams p;
  std::vector<FarOdProbs> probs(s.pyr.windows().size(), kGround);
  VehicleMap m;
  const Pose2 pose{3.0, -1.0, 0.4};
  project_far_od(s.pyr, probs, p, 123456789, pose, m);
  EXPECT_EQ(m.stamp_ns, 123456789);
  EXPECT_EQ(m.pose.x, pose.x);
  EXPECT_EQ(m.pose.yaw, pose.yaw);
  const FarEvidence ev = far_evidence(kGround, p);
  int known = 0, central = 0, central_known = 0;
  for (int a = 0; a < m.angles(); ++a) {
    for (int r = 0; r < m.ranges(); ++r) {
      const double range = range_of_cell(m, a, r);
      const bool k = m.confidence(a, r) > 0.f;
      if (range < p.min_range_m || range > p.max_range_m) {
        EXPECT_FALSE(k) << "a " << a << " r " << r << " range " << range;
        continue;
      }
      if (k) {
        ++known;
        EXPECT_NEAR(m.cost(a, r), ev.cost, 1e-6);
        EXPECT_NEAR(m.confidence(a, r), ev.confidence, 1e-6);
        EXPECT_LT(m.cost(a, r), 0.1f);
      }
      // Well inside the camera's 66 degrees and the band footprints, nothing may be missing.
      if (std::abs(m.angle_of(a)) < deg2rad(25.0) && range > 6.0 && range < 34.0) {
        ++central;
        central_known += k;
      }
    }
  }
  EXPECT_GT(known, 1000);
  ASSERT_GT(central, 1000);
  EXPECT_EQ(central_known, central);
}

TEST(FarMap, ObstacleLineAt20mGivesHighCostThere) {
  const Scene s;
  const FarMapParams p;
  // The band whose feet are nearest 20 m becomes an obstacle line across the view.
  int band = -1;
  double best = 1e9;
  for (std::size_t i = 0; i < s.pyr.windows().size(); ++i) {
    const double d = std::abs(s.foot_range(i) - 20.0);
    if (d < best) {
      best = d;
      band = s.pyr.windows()[i].band;
    }
  }
  ASSERT_LT(best, 2.5);
  std::vector<FarOdProbs> probs(s.pyr.windows().size(), kGround);
  std::vector<std::size_t> line;
  double lo = 1e9, hi = 0.0;
  for (std::size_t i = 0; i < probs.size(); ++i)
    if (s.pyr.windows()[i].band == band) {
      probs[i] = kObstacle;
      line.push_back(i);
      lo = std::min(lo, s.foot_range(i));
      hi = std::max(hi, s.foot_range(i));
    }
  ASSERT_GT(line.size(), 10u);
  VehicleMap m;
  project_far_od(s.pyr, probs, p, 0, {}, m);
  for (std::size_t i : line) {
    const auto f = s.pyr.foot_robot(s.pyr.windows()[i]);
    int a = 0, r = 0;
    if (!m.cell_of(f->x(), f->y(), a, r)) continue;
    EXPECT_GT(m.cost(a, r), 0.8f) << "window " << i;
    EXPECT_GT(m.confidence(a, r), 0.5f);
  }
  // High cost only within the band's footprint (one band step deep, a cell of slack).
  const double step = std::sqrt(s.pyr.params().band_ratio), slack = 0.15;
  int high = 0;
  for (int a = 0; a < m.angles(); ++a)
    for (int r = 0; r < m.ranges(); ++r) {
      if (!(m.confidence(a, r) > 0.f) || m.cost(a, r) < 0.5f) continue;
      ++high;
      const double range = range_of_cell(m, a, r);
      EXPECT_GT(range, lo / step - slack);
      EXPECT_LT(range, hi * step + slack);
    }
  EXPECT_GT(high, 100);
  // The ground in front of and behind the line stays cheap.
  int a10 = 0, r10 = 0, a30 = 0, r30 = 0;
  ASSERT_TRUE(m.cell_of(10.0, 0.0, a10, r10));
  ASSERT_TRUE(m.cell_of(30.0, 0.0, a30, r30));
  EXPECT_LT(m.cost(a10, r10), 0.1f);
  EXPECT_LT(m.cost(a30, r30), 0.1f);
  EXPECT_GT(m.confidence(a10, r10), 0.5f);
}

TEST(FarMap, BlockedWindowsGiveLowConfidence) {
  const Scene s;
  const FarMapParams p;
  std::vector<FarOdProbs> ground(s.pyr.windows().size(), kGround);
  std::vector<FarOdProbs> blocked(s.pyr.windows().size(), kBlocked);
  VehicleMap mg, mb;
  project_far_od(s.pyr, ground, p, 0, {}, mg);
  project_far_od(s.pyr, blocked, p, 0, {}, mb);
  int compared = 0, weak = 0;
  for (int a = 0; a < mg.angles(); ++a)
    for (int r = 0; r < mg.ranges(); ++r) {
      if (!(mg.confidence(a, r) > 0.f)) continue;
      ++compared;
      EXPECT_LT(mb.confidence(a, r), 0.2f * mg.confidence(a, r));
      weak += mb.confidence(a, r) > 0.f;  // low, not absent: the ground lean is evidence
    }
  EXPECT_GT(compared, 1000);
  EXPECT_EQ(weak, compared);
  // The model: blocking lowers the confidence, not the cost, at a fixed ground/obstacle ratio;
  // a tie between ground and obstacle says nothing.
  float last = 2.f;
  for (float b : {0.f, 0.3f, 0.6f, 0.9f}) {
    const FarEvidence e = far_evidence({0.8f * (1 - b), 0.2f * (1 - b), b}, p);
    EXPECT_NEAR(e.cost, 0.2f, 1e-5);
    EXPECT_LT(e.confidence, last);
    last = e.confidence;
  }
  EXPECT_EQ(far_evidence({0.4f, 0.4f, 0.2f}, p).confidence, 0.f);
  EXPECT_EQ(far_evidence({NAN, 0.4f, 0.2f}, p).confidence, 0.f);
  EXPECT_EQ(far_evidence({0.f, 0.f, 1.f}, p).confidence, 0.f);
}

TEST(FarMap, ProjectRejectsMismatchedProbabilities) {
  const Scene s;
  std::vector<FarOdProbs> probs(s.pyr.windows().size() - 1, kGround);
  VehicleMap m;
  EXPECT_THROW(project_far_od(s.pyr, probs, {}, 0, {}, m), std::invalid_argument);
}

// A map made at pose `at` (odometry frame): ground (cost 0.1) from 5 to 35 m, and a post of
// 0.3 m radius around the world point `post`.
VehicleMap far_map_at(const Pose2& at, Vec2 post) {
  VehicleMap m;
  m.pose = at;
  m.stamp_ns = 77;
  const Pose2 local = at.relative({post.x, post.y, 0.0});
  for (int a = 0; a < m.angles(); ++a)
    for (int r = 0; r < m.ranges(); ++r) {
      const Vec2 c = m.centre_of(a, r);
      const double range = std::hypot(c.x, c.y);
      if (range < 5.0 || range > 35.0) continue;
      const bool on_post = std::hypot(c.x - local.x, c.y - local.y) < 0.3;
      m.write(a, r, on_post ? 1.f : 0.1f, on_post ? 0.9f : 0.5f);
    }
  return m;
}

TEST(FarMap, MoveMapPutsTheWorldWhereItIsNow) {
  const Vec2 post{20.0, 3.0};
  const Pose2 A{1.0, -2.0, 0.3};
  const VehicleMap older = far_map_at(A, post);
  // Driven 5 m ahead and turned 20 degrees left; backed up 8 m and turned 15 degrees right.
  for (const Pose2& B :
       {A.compose({5.0, 0.0, deg2rad(20.0)}), A.compose({-8.0, 0.0, deg2rad(-15.0)})}) {
    VehicleMap out;
    move_map(older, B, out);
    EXPECT_EQ(out.stamp_ns, older.stamp_ns);
    EXPECT_EQ(out.pose.x, B.x);
    EXPECT_EQ(out.pose.yaw, B.yaw);
    const Pose2 expect = B.relative({post.x, post.y, 0.0});
    int ea = 0, er = 0;
    ASSERT_TRUE(out.cell_of(expect.x, expect.y, ea, er));
    // The post is where (20, 3) is seen from B, within a cell or two.
    float near_post = 0.f;
    for (int a = std::max(0, ea - 2); a <= std::min(out.angles() - 1, ea + 2); ++a)
      for (int r = std::max(0, er - 2); r <= std::min(out.ranges() - 1, er + 2); ++r)
        if (out.confidence(a, r) > 0.f) near_post = std::max(near_post, out.cost(a, r));
    EXPECT_GT(near_post, 0.9f);
    int inside = 0, outside = 0;
    for (int a = 0; a < out.angles(); ++a)
      for (int r = 0; r < out.ranges(); ++r) {
        // The cell's place in A's frame, computed through the world.
        const Vec2 c = out.centre_of(a, r);
        const Pose2 w = B.compose({c.x, c.y, 0.0});
        const Pose2 inA = A.relative(w);
        const double range = std::hypot(inA.x, inA.y), bearing = std::atan2(inA.y, inA.x);
        const bool known = out.confidence(a, r) > 0.f;
        if (out.cost(a, r) > 0.5f && known) {
          EXPECT_LT(std::hypot(w.x - post.x, w.y - post.y), 0.3 + 0.5) << a << " " << r;
        }
        const double cell = 0.5;  // slack: half a far cell's arc, and more
        if (range > 5.0 + cell && range < 35.0 - cell && std::abs(bearing) < deg2rad(49.0)) {
          ++inside;
          EXPECT_TRUE(known) << a << " " << r;
        } else if (range < 5.0 - cell || range > 35.0 + cell || inA.x < 0.0 ||
                   std::abs(bearing) > deg2rad(51.0)) {
          ++outside;  // behind A, inside its 5 m, beyond 35 m, or beside its fan
          EXPECT_FALSE(known) << a << " " << r;
        }
      }
    EXPECT_GT(inside, 5000);
    EXPECT_GT(outside, 2000);
  }
}

TEST(FarMap, MoveMapToItsOwnPoseIsTheIdentity) {
  const Pose2 A{-4.0, 7.0, -2.0};
  const VehicleMap older = far_map_at(A, {10.0, 0.0});
  VehicleMap out;
  move_map(older, A, out);
  for (int a = 0; a < out.angles(); ++a)
    for (int r = 0; r < out.ranges(); ++r) {
      ASSERT_EQ(out.confidence(a, r), older.confidence(a, r)) << a << " " << r;
      ASSERT_EQ(out.cost(a, r), older.cost(a, r));
    }
  EXPECT_THROW(move_map(out, A, out), std::invalid_argument);
}

// A near map: FAST-OD's to 5 m (cost 0.1, conf 0.9) but for a gap in angle bins [40, 45), an
// obstacle at 3 m straight ahead, and laser-like cells at 6-7 m: an obstacle ahead and free
// ground to the left.
struct MergeMaps {
  VehicleMap near, far, out;
  int obstacle_a = 0, obstacle_r = 0;
  MergeMaps() {
    EXPECT_TRUE(near.cell_of(3.0, 0.0, obstacle_a, obstacle_r));
    near.stamp_ns = 10'000'000'000;
    near.pose = {2.0, 1.0, 0.5};
    far.stamp_ns = near.stamp_ns - 1'000'000'000;
    far.pose = near.pose;
    for (int a = 0; a < near.angles(); ++a)
      for (int r = 0; r < near.ranges(); ++r) {
        const double range = near.range_of(r);
        if (range < 5.0 && (a < 40 || a >= 45) && (a != obstacle_a || r != obstacle_r))
          near.write(a, r, 0.1f, 0.9f);
        if (range > 6.0 && range < 7.0 && a >= 45 && a < 55) near.write(a, r, 1.f, 1.f);
        if (range > 6.0 && range < 7.0 && a >= 70 && a < 80) near.write(a, r, 0.f, 0.6f);
        if (a == obstacle_a && r == obstacle_r) near.write(a, r, 1.f, 1.f);
        if (range > 2.0 && range < 35.0 && a >= 10) far.write(a, r, 0.8f, 0.6f);
      }
  }
};

TEST(FarMap, MergeNearWinsWithin5mFarBeyond) {
  MergeMaps m;
  const FarMapParams p;
  const MergeStats st = merge_near_far(m.near, m.far, m.near.stamp_ns, p, m.out);
  EXPECT_FALSE(st.dropped);
  EXPECT_NEAR(st.far_age_ms, 1000.0, 1e-9);
  EXPECT_EQ(m.out.stamp_ns, m.near.stamp_ns);
  EXPECT_EQ(m.out.pose.x, m.near.pose.x);
  EXPECT_EQ(m.out.pose.yaw, m.near.pose.yaw);
  int from_near = 0, from_far = 0, contested = 0;
  for (int a = 0; a < m.out.angles(); ++a)
    for (int r = 0; r < m.out.ranges(); ++r) {
      const float nc = m.near.confidence(a, r), fc = m.far.confidence(a, r);
      const float oc = m.out.confidence(a, r), ocost = m.out.cost(a, r);
      if (m.out.range_of(r) < p.min_range_m) {
        // Near outright, unknown where near is unknown even though far knows.
        ASSERT_EQ(oc, nc) << a << " " << r;
        if (nc > 0.f) {
          ASSERT_EQ(ocost, m.near.cost(a, r));
        }
        from_near += nc > 0.f;
        continue;
      }
      if (nc > 0.f && fc > 0.f) {
        ++contested;
        const bool near_costlier = m.near.cost(a, r) >= m.far.cost(a, r);
        ASSERT_EQ(ocost, near_costlier ? m.near.cost(a, r) : m.far.cost(a, r)) << a << " " << r;
        (near_costlier ? from_near : from_far)++;
      } else if (fc > 0.f) {
        ASSERT_EQ(ocost, m.far.cost(a, r));
        ASSERT_EQ(oc, fc);
        ++from_far;
      } else if (nc > 0.f) {
        ASSERT_EQ(ocost, m.near.cost(a, r));
        ++from_near;
      } else {
        ASSERT_EQ(oc, 0.f);
      }
    }
  EXPECT_EQ(st.cells_from_near, from_near);
  EXPECT_EQ(st.cells_from_far, from_far);
  EXPECT_EQ(st.cells_contested, contested);
  EXPECT_GT(contested, 0);
  // The 3 m obstacle survives the far map's 0.8; the laser's obstacle at 6.5 m too, while the
  // laser's free cells at 6.5 m yield to the far map's cost.
  EXPECT_EQ(m.out.cost(m.obstacle_a, m.obstacle_r), 1.f);
  EXPECT_EQ(m.out.cost(50, 65), 1.f);
  EXPECT_EQ(m.out.cost(75, 65), 0.8f);
  EXPECT_EQ(m.out.confidence(75, 65), 0.6f);
}

TEST(FarMap, MergeDropsATooOldFarMap) {
  MergeMaps m;
  FarMapParams p;
  m.far.stamp_ns = m.near.stamp_ns - static_cast<std::int64_t>((p.max_age_s + 0.5) * 1e9);
  m.far.pose = {};  // a dropped map is not checked for its pose
  const MergeStats st = merge_near_far(m.near, m.far, m.near.stamp_ns, p, m.out);
  EXPECT_TRUE(st.dropped);
  EXPECT_NEAR(st.far_age_ms, (p.max_age_s + 0.5) * 1e3, 1e-6);
  EXPECT_EQ(st.cells_from_far, 0);
  for (int a = 0; a < m.out.angles(); ++a)
    for (int r = 0; r < m.out.ranges(); ++r) {
      ASSERT_EQ(m.out.confidence(a, r), m.near.confidence(a, r));
      ASSERT_EQ(m.out.cost(a, r), m.near.cost(a, r));
    }
  // The same map with a longer allowance is used.
  p.max_age_s += 1.0;
  m.far.pose = m.near.pose;
  EXPECT_FALSE(merge_near_far(m.near, m.far, m.near.stamp_ns, p, m.out).dropped);
}

TEST(FarMap, MergeRejectsUnmovedOrMismatchedMaps) {
  MergeMaps m;
  m.far.pose.x += 1.0;
  EXPECT_THROW(merge_near_far(m.near, m.far, m.near.stamp_ns, {}, m.out), std::invalid_argument);
  m.far.pose = m.near.pose;
  VehicleMapParams other;
  other.range_m = 30.0;
  VehicleMap small(other);
  EXPECT_THROW(merge_near_far(m.near, m.far, m.near.stamp_ns, {}, small), std::invalid_argument);
  EXPECT_THROW(merge_near_far(m.near, m.far, m.near.stamp_ns, {}, m.near), std::invalid_argument);
}

TEST(FarMap, PerFrameCallsDoNotAllocate) {
  ASSERT_EQ(probe_news(), 2);
  const Scene s;
  std::vector<FarOdProbs> probs(s.pyr.windows().size(), kGround);
  for (std::size_t i = 0; i < probs.size(); i += 3) probs[i] = kObstacle;
  VehicleMap far, moved, near, out;
  near.write(10, 10, 0.2f, 0.9f);
  near.pose = {1.0, 0.5, 0.1};
  near.stamp_ns = 2'000'000'000;
  const FarMapParams p;
  project_far_od(s.pyr, probs, p, 1'500'000'000, {}, far);  // warm-up
  MergeStats st;
  const Allocations n = count_allocations([&] {
    project_far_od(s.pyr, probs, p, 1'500'000'000, {}, far);
    move_map(far, near.pose, moved);
    st = merge_near_far(near, moved, near.stamp_ns, p, out);
  });
  EXPECT_EQ(n.news, 0);
  if (n.mallocs >= 0) {
    EXPECT_EQ(n.mallocs, 0);
  }
  EXPECT_GT(st.cells_from_far, 1000);  // the calls did their work
}

TEST(FarMap, BadParamsThrowNamingTheParameter) {
  const std::vector<std::pair<std::string, std::function<void(FarMapParams&)>>> cases = {
      {"min_range_m", [](FarMapParams& p) { p.min_range_m = -1.0; }},
      {"min_range_m", [](FarMapParams& p) { p.min_range_m = NAN; }},
      {"max_range_m", [](FarMapParams& p) { p.max_range_m = p.min_range_m; }},
      {"max_range_m", [](FarMapParams& p) { p.max_range_m = INFINITY; }},
      {"max_age_s", [](FarMapParams& p) { p.max_age_s = 0.0; }},
      {"max_age_s", [](FarMapParams& p) { p.max_age_s = NAN; }},
      {"footprint_scale", [](FarMapParams& p) { p.footprint_scale = 0.0; }},
      {"footprint_scale", [](FarMapParams& p) { p.footprint_scale = 5.0; }},
      {"max_confidence", [](FarMapParams& p) { p.max_confidence = 0.f; }},
      {"max_confidence", [](FarMapParams& p) { p.max_confidence = 1.5f; }},
  };
  EXPECT_NO_THROW(validate(FarMapParams{}));
  const Scene s;
  std::vector<FarOdProbs> probs(s.pyr.windows().size(), kGround);
  MergeMaps m;
  for (const auto& [name, spoil] : cases) {
    FarMapParams p;
    spoil(p);
    for (const auto& call : std::vector<std::function<void()>>{
             [&] { validate(p); }, [&] { project_far_od(s.pyr, probs, p, 0, {}, m.out); },
             [&] { merge_near_far(m.near, m.far, m.near.stamp_ns, p, m.out); }}) {
      try {
        call();
        ADD_FAILURE() << name << " accepted";
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      }
    }
  }
}

}  // namespace
