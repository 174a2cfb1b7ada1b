// FAST-OD: the short-range traversability map from the point cloud and the ground plane. Scenes
// are ray cast through every pixel of the 160x120 camera (so the cloud thins with range as
// stereo's does), or rendered by the simulator and taken from its ground-truth depth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "ground_truth_cloud.hpp"
#include "nav/fastod/fastod.hpp"
#include "nav/ground/ground_estimator.hpp"

using namespace nearfar;
using namespace nearfar::sim;

#include "alloc_probe.hpp"

namespace {

struct Box {  // axis-aligned, robot frame
  double x0, y0, z0, x1, y1, z1;
  bool contains_xy(double x, double y, double margin = 0.0) const {
    return x >= x0 - margin && x <= x1 + margin && y >= y0 - margin && y <= y1 + margin;
  }
};

CameraParams camera160() {
  CameraParams cp;
  cp.width = 160;
  cp.height = 120;
  return cp;
}
StereoCalibration calib160() {
  return camera160().calibration();
}

// Ray casts the flat ground z = 0 (robot frame) and the boxes through every pixel of the camera.
PointCloud cast_scene(const std::vector<Box>& boxes, double ground_tilt_deg = 0.0) {
  const StereoCalibration c = calib160();
  const truth::CameraAxes a = truth::camera_in_robot(c);
  // The ground, tilted about y by ground_tilt_deg (rising ahead), through the robot origin.
  const double t = deg2rad(ground_tilt_deg);
  const double nx = -std::sin(t), nz = std::cos(t);
  PointCloud cloud(static_cast<std::size_t>(c.width) * c.height);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const double dx = ((u - c.cx) / c.fx) * a.x.x + ((v - c.cy) / c.fy) * a.y.x + a.z.x;
      const double dy = ((u - c.cx) / c.fx) * a.x.y + ((v - c.cy) / c.fy) * a.y.y + a.z.y;
      const double dz = ((u - c.cx) / c.fx) * a.x.z + ((v - c.cy) / c.fy) * a.y.z + a.z.z;
      const double ox = a.origin.x, oy = a.origin.y, oz = a.origin.z;
      double best = 1e9;  // ray parameter = depth along the optical axis
      const double den = nx * dx + nz * dz;
      if (den < 0) best = -(nx * ox + nz * oz) / den;
      for (const Box& b : boxes) {
        double lo = 0.0, hi = 1e9;
        const double o[3] = {ox, oy, oz}, d[3] = {dx, dy, dz};
        const double mn[3] = {b.x0, b.y0, b.z0}, mx[3] = {b.x1, b.y1, b.z1};
        for (int k = 0; k < 3; ++k) {
          if (std::fabs(d[k]) < 1e-12) {
            if (o[k] < mn[k] || o[k] > mx[k]) hi = -1;
            continue;
          }
          double t0 = (mn[k] - o[k]) / d[k], t1 = (mx[k] - o[k]) / d[k];
          if (t0 > t1) std::swap(t0, t1);
          lo = std::max(lo, t0);
          hi = std::min(hi, t1);
        }
        if (lo <= hi && lo > 0) best = std::min(best, lo);
      }
      if (best > 100) continue;
      cloud.push({static_cast<float>(ox + best * dx), static_cast<float>(oy + best * dy),
                  static_cast<float>(oz + best * dz), static_cast<float>(u), static_cast<float>(v),
                  static_cast<float>(c.disparity_px(best))});
    }
  }
  return cloud;
}

GroundPlane flat_ground() {
  GroundPlane g;
  g.valid = true;
  return g;
}

struct MapSummary {
  int written = 0, lethal = 0;
};
MapSummary summarize(const VehicleMap& m) {
  MapSummary s;
  for (int a = 0; a < m.angles(); ++a)
    for (int r = 0; r < m.ranges(); ++r)
      if (m.confidence(a, r) > 0) {
        ++s.written;
        s.lethal += m.cost(a, r) >= 1.f;
      }
  return s;
}

}  // namespace

TEST(FastOd, FlatGroundIsFreeAndSeenToFiveMetres) {
  VehicleMap map;
  FastOd od({}, map.params());
  od.detect(cast_scene({}), flat_ground(), map);
  int written = 0, near_confident = 0;
  double far_written = 0;
  for (int a = 0; a < map.angles(); ++a) {
    for (int r = 0; r < map.ranges(); ++r) {
      if (map.confidence(a, r) == 0) continue;
      ++written;
      EXPECT_EQ(map.cost(a, r), 0.f) << a << " " << r;
      if (map.range_of(r) < 3.0 && map.confidence(a, r) == 1.f) ++near_confident;
      far_written = std::max(far_written, map.range_of(r));
    }
  }
  std::printf("%d cells written, %d near ones fully confident, farthest at %.2f m\n", written,
              near_confident, far_written);
  EXPECT_GT(written, 1000);
  EXPECT_GT(near_confident, 300);
  EXPECT_GT(far_written, 4.9);
}

TEST(FastOd, BoxAheadIsLethalAtItsAngleAndRangeAndTheRestIsFree) {
  // 0.5 m tall, 0.5 m wide, 0.4 m deep, its front face 3 m straight ahead.
  const Box box{3.0, -0.25, 0.0, 3.4, 0.25, 0.5};
  VehicleMap map;
  FastOd od({}, map.params());
  od.detect(cast_scene({box}), flat_ground(), map);
  int lethal_on_box = 0, cells_on_box = 0;
  for (int a = 0; a < map.angles(); ++a) {
    for (int r = 0; r < map.ranges(); ++r) {
      if (map.confidence(a, r) == 0) continue;
      const Vec2 c = map.centre_of(a, r);
      if (box.contains_xy(c.x, c.y)) {
        ++cells_on_box;
        lethal_on_box += map.cost(a, r) >= 1.f;
        // The top is seen at a grazing angle, 1-2 points a cell: obstacle evidence, if not
        // always lethal (cells on the box's edge also hold ground).
        if (box.contains_xy(c.x, c.y, -0.05)) {
          EXPECT_GE(map.cost(a, r), 0.3f) << "at " << c.x << ", " << c.y;
        }
      } else if (!box.contains_xy(c.x, c.y, 0.1)) {
        EXPECT_LT(map.cost(a, r), 0.1f) << "at " << c.x << ", " << c.y;
      }
    }
  }
  // The face: straight ahead at 3.0-3.1 m, the cells at the box's angles (+-4.7 deg).
  int a0 = 0, r0 = 0;
  ASSERT_TRUE(map.cell_of(3.05, 0.0, a0, r0));
  for (int da = -3; da <= 3; ++da) {
    EXPECT_EQ(map.cost(a0 + da, r0), 1.f) << da;
    EXPECT_GT(map.confidence(a0 + da, r0), 0.9f) << da;
  }
  EXPECT_GE(lethal_on_box, 9);
  EXPECT_GT(cells_on_box, 20);
  // Behind the box nothing is seen: nothing written.
  ASSERT_TRUE(map.cell_of(3.8, 0.0, a0, r0));
  EXPECT_EQ(map.confidence(a0, r0), 0.f);
}

TEST(FastOd, LowBumpIsNotAnObstacle) {
  VehicleMap map;
  FastOd od({}, map.params());
  od.detect(cast_scene({{2.5, -0.5, 0.0, 3.5, 0.5, 0.05}}), flat_ground(), map);
  const MapSummary s = summarize(map);
  EXPECT_GT(s.written, 1000);
  for (int a = 0; a < map.angles(); ++a)
    for (int r = 0; r < map.ranges(); ++r) EXPECT_EQ(map.cost(a, r), 0.f);
}

TEST(FastOd, OverhangAboveTheRobotIsNotAnObstacle) {
  // A slab from 1.5 to 1.7 m up over 2.5-4 m ahead (a branch, a gate's top bar).
  const Box slab{2.5, -1.0, 1.5, 4.0, 1.0, 1.7};
  const PointCloud cloud = cast_scene({slab});
  int on_slab = 0;
  for (const CloudPoint& p : cloud) on_slab += p.z > 1.45f;
  ASSERT_GT(on_slab, 100);  // the camera does see it
  VehicleMap map;
  FastOd od({}, map.params());
  od.detect(cloud, flat_ground(), map);
  int a0 = 0, r0 = 0;
  ASSERT_TRUE(map.cell_of(3.0, 0.0, a0, r0));
  EXPECT_GT(map.confidence(a0, r0), 0.f);  // the ground under it is seen, and free
  for (int a = 0; a < map.angles(); ++a)
    for (int r = 0; r < map.ranges(); ++r) EXPECT_EQ(map.cost(a, r), 0.f);
}

TEST(FastOd, NothingIsWrittenBeyondItsRange) {
  // Ground to the horizon and a wall at 6 m: neither is FAST-OD's beyond 5 m.
  VehicleMap map;
  FastOd od({}, map.params());
  od.detect(cast_scene({{6.0, -3.0, 0.0, 6.5, 3.0, 1.0}}), flat_ground(), map);
  int inside = 0;
  for (int a = 0; a < map.angles(); ++a) {
    for (int r = 0; r < map.ranges(); ++r) {
      if (map.range_of(r) > 5.0) {
        EXPECT_EQ(map.confidence(a, r), 0.f) << a << " " << r;
      } else if (map.confidence(a, r) > 0) {
        ++inside;
      }
    }
  }
  EXPECT_GT(inside, 1000);
  // A shorter range is honoured too.
  VehicleMap m3;
  FastOdParams p3;
  p3.range_m = 3.0;
  FastOd od3(p3, m3.params());
  od3.detect(cast_scene({}), flat_ground(), m3);
  for (int a = 0; a < m3.angles(); ++a)
    for (int r = 0; r < m3.ranges(); ++r)
      if (m3.range_of(r) > 3.0) {
        EXPECT_EQ(m3.confidence(a, r), 0.f);
      }
}

TEST(FastOd, HeightsAreTakenAboveTheGroundPlane) {
  // The robot is pitched nose up by 4 degrees: in its frame the ground rises ahead, 0.35 m at
  // 5 m. Above the estimated plane it is all ground; above z = 0 the far part would be a wall.
  const PointCloud cloud = cast_scene({}, 4.0);
  GroundEstimator est({}, calib160());
  const GroundPlane g = est.estimate(cloud);
  ASSERT_TRUE(g.valid) << g.failure;
  VehicleMap with_plane, nominal;
  FastOd od({}, with_plane.params());
  od.detect(cloud, g, with_plane);
  EXPECT_EQ(summarize(with_plane).lethal, 0);
  GroundPlane assumed_flat;
  assumed_flat.valid = true;
  od.detect(cloud, assumed_flat, nominal);
  EXPECT_GT(summarize(nominal).lethal, 50);
}

TEST(FastOd, InvalidGroundPlaneFallsBackToNominalGroundAtHalfConfidence) {
  const Box box{3.0, -0.25, 0.0, 3.4, 0.25, 0.5};
  const PointCloud cloud = cast_scene({box});
  VehicleMap valid_map, invalid_map;
  FastOd od({}, valid_map.params());
  od.detect(cloud, flat_ground(), valid_map);
  GroundPlane invalid;  // valid = false; its normal and offset must not be used
  invalid.normal = Eigen::Vector3d(0.6, 0.0, 0.8);
  invalid.offset_m = 3.0;
  od.detect(cloud, invalid, invalid_map);
  int compared = 0;
  for (int a = 0; a < valid_map.angles(); ++a) {
    for (int r = 0; r < valid_map.ranges(); ++r) {
      EXPECT_EQ(invalid_map.cost(a, r), valid_map.cost(a, r));
      EXPECT_FLOAT_EQ(invalid_map.confidence(a, r), 0.5f * valid_map.confidence(a, r));
      compared += valid_map.confidence(a, r) > 0;
    }
  }
  EXPECT_GT(compared, 1000);
  EXPECT_GT(summarize(invalid_map).lethal, 10);
}

TEST(FastOd, CostAndConfidenceFollowTheCountingRule) {
  // Points placed by hand in single cells (1 deg x 0.1 m), heights above z = 0.
  VehicleMap map;
  FastOd od({}, map.params());
  auto at = [](double range, double deg, float z) {
    return CloudPoint{static_cast<float>(range * std::cos(deg2rad(deg))),
                      static_cast<float>(range * std::sin(deg2rad(deg))),
                      z,
                      0.f,
                      0.f,
                      5.f};
  };
  PointCloud cloud(100);
  ASSERT_EQ(od.params().lethal_points, 2);
  // A: 2 obstacle points -> lethal; 2 seen of 6 -> confidence 1/3.
  for (int i = 0; i < 2; ++i) cloud.push(at(2.05, 10.5, 0.3f));
  // B: 1 obstacle point among 3 ground points -> 1/4 * 1/2.
  cloud.push(at(2.05, 20.5, 0.6f));
  for (int i = 0; i < 3; ++i) cloud.push(at(2.05, 20.5, 0.02f));
  // C: 6 ground points -> free, fully confident.
  for (int i = 0; i < 6; ++i) cloud.push(at(2.05, -10.5, -0.05f));
  // D: 2 points between the bands (0.1 m) and one below the ground -> seen, free.
  for (int i = 0; i < 2; ++i) cloud.push(at(2.05, -20.5, 0.1f));
  cloud.push(at(2.05, -20.5, -0.3f));
  // E: only an overhang (1.2 m) -> not written.
  for (int i = 0; i < 5; ++i) cloud.push(at(2.05, 30.5, 1.2f));
  // F: 1 obstacle point alone -> 1 * 1/2.
  cloud.push(at(4.05, 0.5, 0.9f));
  od.detect(cloud, flat_ground(), map);
  auto cell = [&](double range, double deg, float& cost, float& conf) {
    int a = 0, r = 0;
    ASSERT_TRUE(map.cell_of(range * std::cos(deg2rad(deg)), range * std::sin(deg2rad(deg)), a, r));
    cost = map.cost(a, r);
    conf = map.confidence(a, r);
  };
  float cost = 0, conf = 0;
  cell(2.05, 10.5, cost, conf);
  EXPECT_EQ(cost, 1.f);
  EXPECT_FLOAT_EQ(conf, 1.f / 3.f);
  cell(2.05, 20.5, cost, conf);
  EXPECT_FLOAT_EQ(cost, 0.25f / 2.f);
  EXPECT_FLOAT_EQ(conf, 4.f / 6.f);
  cell(2.05, -10.5, cost, conf);
  EXPECT_EQ(cost, 0.f);
  EXPECT_EQ(conf, 1.f);
  cell(2.05, -20.5, cost, conf);
  EXPECT_EQ(cost, 0.f);
  EXPECT_FLOAT_EQ(conf, 0.5f);
  cell(2.05, 30.5, cost, conf);
  EXPECT_EQ(conf, 0.f);
  cell(4.05, 0.5, cost, conf);
  EXPECT_FLOAT_EQ(cost, 0.5f);
  EXPECT_EQ(summarize(map).written, 5);
}

TEST(FastOd, DetectAllocatesNothing) {
  const PointCloud cloud = cast_scene({{3.0, -0.25, 0.0, 3.4, 0.25, 0.5}});
  VehicleMap map;
  FastOd od({}, map.params());
  GroundPlane invalid;
  ASSERT_EQ(probe_news(), 2);  // the counter itself works
  const Allocations a = count_allocations([&] {
    od.detect(cloud, flat_ground(), map);
    od.detect(cloud, invalid, map);
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
  EXPECT_GT(summarize(map).lethal, 10);
}

TEST(FastOd, BadParametersThrowNamingTheParameter) {
  auto expect_throw = [](FastOdParams p, const char* name) {
    try {
      FastOd od(p, VehicleMapParams{});
      ADD_FAILURE() << name << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  FastOdParams p;
  p.range_m = 0;
  expect_throw(p, "range_m");
  p = {};
  p.range_m = 50;  // beyond the vehicle map
  expect_throw(p, "range_m");
  p = {};
  p.obstacle_min_height_m = 0.05;  // inside the ground band
  expect_throw(p, "obstacle_min_height_m");
  p = {};
  p.robot_height_m = 0.1;
  expect_throw(p, "robot_height_m");
  p = {};
  p.ground_band_m = -0.01;
  expect_throw(p, "ground_band_m");
  p = {};
  p.lethal_points = 0;
  expect_throw(p, "lethal_points");
  p = {};
  p.confident_points = 0;
  expect_throw(p, "confident_points");
  // A map of another geometry than the one given at construction is refused.
  FastOd od({}, VehicleMapParams{});
  VehicleMapParams other;
  other.angle_step_deg = 2.0;
  VehicleMap m(other);
  EXPECT_THROW(od.detect(PointCloud(), flat_ground(), m), std::invalid_argument);
}

// The simulator's scene: a textured field with a gravel track straight ahead and a box whose
// front face is 3.5 m ahead; the cloud from the renderer's ground-truth depth, the plane from the
// ground estimator.
TEST(FastOd, RenderedBoxOnTheTrackIsLethalAndTheGravelBeforeItFree) {
  const World w = parse_world(R"(
name: box_ahead
seed: 3
terrain: {origin: [-10, -20], size: [60, 40], resolution: 0.5, material: grass,
          roughness: {amplitude: 0.03, wavelength: 4}}
surfaces:
  - {material: gravel, path: [[0, 0], [40, 0]], width: 3}
obstacles:
  - {type: box, at: [4.0, 0], size: [1.0, 1.2, 0.8], material: concrete}
  - {type: tree, at: [12, -3], trunk_radius: 0.3, height: 6, crown_radius: 2}
  - {type: bush, at: [6, -2.5], radius: 0.8, height: 1.2, density: 0.4}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [40, 0], radius: 2}
)",
                              "box_ahead.yaml");
  StereoRenderer r(w, camera160());
  const truth::Frame f = truth::render_frame(w, r, truth::chassis_at(w, w.start));
  GroundEstimator est({}, r.calibration());
  const GroundPlane g = est.estimate(f.cloud);
  ASSERT_TRUE(g.valid) << g.failure;
  VehicleMap map;
  FastOd od({}, map.params());
  od.detect(f.cloud, g, map);
  // The box's face: 3.5 m ahead, +-0.6 m wide (+-9.7 deg); the box is 0.8 m tall.
  int a0 = 0, r0 = 0, face = 0;
  ASSERT_TRUE(map.cell_of(3.55, 0.0, a0, r0));
  for (int da = -8; da <= 8; ++da) {
    EXPECT_EQ(map.cost(a0 + da, r0), 1.f) << da;
    face += map.cost(a0 + da, r0) >= 1.f;
  }
  // The open gravel before it, 1.6-3.3 m straight ahead, +-5 deg: seen and free.
  int gravel = 0;
  for (int a = 0; a < map.angles(); ++a) {
    for (int rr = 0; rr < map.ranges(); ++rr) {
      const Vec2 c = map.centre_of(a, rr);
      if (std::fabs(rad2deg(map.angle_of(a))) > 5 || c.x < 1.6 || c.x > 3.3) continue;
      EXPECT_GT(map.confidence(a, rr), 0.f) << c.x << ", " << c.y;
      EXPECT_LT(map.cost(a, rr), 0.1f) << c.x << ", " << c.y;
      ++gravel;
    }
  }
  // Nothing else within 5 m stands up (the bush and the tree are farther): every lethal cell is
  // on the box (x 3.5-4.5, y +-0.6).
  const Box box{3.5, -0.6, 0.0, 4.5, 0.6, 0.8};
  int lethal = 0;
  for (int a = 0; a < map.angles(); ++a) {
    for (int rr = 0; rr < map.ranges(); ++rr) {
      const Vec2 c = map.centre_of(a, rr);
      if (map.cost(a, rr) < 1.f) continue;
      ++lethal;
      EXPECT_TRUE(box.contains_xy(c.x, c.y, 0.1)) << c.x << ", " << c.y;
    }
  }
  std::printf("box face: %d lethal cells, %d lethal in all; %d gravel cells before it free\n", face,
              lethal, gravel);
  EXPECT_GT(gravel, 100);
}
