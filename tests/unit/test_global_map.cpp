#include "nav/map/global_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "nav/core/yaml.hpp"
#include "nav/map/map_export.hpp"
#include "nav/map/vehicle_map.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar;

GlobalMapParams small_map() {
  GlobalMapParams p;
  p.resolution_m = 0.2;
  p.origin_x = -30;
  p.origin_y = -30;
  p.width = 300;
  p.height = 300;
  return p;
}

// Fills the vehicle map out to `range`: free everywhere, lethal within `radius` of `obstacle`
// (robot frame).
void fill(VehicleMap& vm, double range, Vec2 obstacle, double radius, float free_cost = 0.f) {
  vm.clear();
  for (int a = 0; a < vm.angles(); ++a)
    for (int r = 0; r < vm.ranges() && vm.range_of(r) < range; ++r) {
      const Vec2 c = vm.centre_of(a, r);
      const bool hit = std::hypot(c.x - obstacle.x, c.y - obstacle.y) < radius;
      vm.write(a, r, hit ? 1.f : free_cost, 1.f);
    }
}

struct Probe {
  float cost, conf;
};
Probe at(const GlobalMap& m, const Pose2& robot, Vec2 robot_frame) {
  const Pose2 w = robot.compose({robot_frame.x, robot_frame.y, 0});
  int ix, iy;
  EXPECT_TRUE(m.cell_of(w.x, w.y, ix, iy));
  return {m.cost(ix, iy), m.confidence(ix, iy)};
}

TEST(GlobalMap, WriteRotatesAndTranslatesIntoWorldCells) {
  GlobalMap m(small_map());
  VehicleMap vm;
  fill(vm, 15.0, {10.0, 2.0}, 0.3);
  const Pose2 robot{5.0, -3.0, deg2rad(30)};
  m.write(vm, robot);
  // The obstacle lands where the robot pose puts it...
  EXPECT_GT(at(m, robot, {10.0, 2.0}).cost, 0.99f);
  EXPECT_FLOAT_EQ(at(m, robot, {10.0, 2.0}).conf, 1.f);
  // ...not where an unrotated or mirrored copy would have it (both are seen free ground).
  int ix, iy;
  ASSERT_TRUE(m.cell_of(robot.x + 10.0, robot.y + 2.0, ix, iy));
  EXPECT_TRUE(m.known(ix, iy));
  EXPECT_LT(m.cost(ix, iy), 0.01f);
  EXPECT_LT(at(m, robot, {10.0, -2.0}).cost, 0.01f);
  EXPECT_GT(at(m, robot, {10.0, -2.0}).conf, 0.99f);
  // Beyond the written range, behind the robot and outside the field of view: unknown.
  EXPECT_EQ(at(m, robot, {20.0, 0.0}).conf, 0.f);
  EXPECT_EQ(at(m, robot, {-3.0, 0.0}).conf, 0.f);
  EXPECT_EQ(at(m, robot, {1.0, 5.0}).conf, 0.f);
  EXPECT_EQ(m.stamp_ns(), vm.stamp_ns);
}

TEST(GlobalMap, FarCellsLeaveNoHoles) {
  GlobalMapParams p = small_map();
  p.width = p.height = 500;
  p.origin_x = p.origin_y = -50;
  GlobalMap m(p);
  VehicleMap vm;
  fill(vm, 40.0, {100, 100}, 0.1, 0.2f);
  m.write(vm, {0, 0, 0});
  // Every world cell whose centre is well inside the fan was seen.
  int holes = 0, inside = 0;
  for (int iy = 0; iy < m.height(); ++iy)
    for (int ix = 0; ix < m.width(); ++ix) {
      const Vec2 c = m.centre_of(ix, iy);
      const double r = std::hypot(c.x, c.y), a = std::atan2(c.y, c.x);
      if (r < 0.5 || r > 39.5 || std::abs(a) > deg2rad(49)) continue;
      ++inside;
      if (!m.known(ix, iy) || std::abs(m.cost(ix, iy) - 0.2f) > 1e-5f) ++holes;
    }
  EXPECT_GT(inside, 20000);
  EXPECT_EQ(holes, 0);
}

TEST(GlobalMap, ThinObstacleIsNotAveragedAway) {
  GlobalMap m(small_map());
  VehicleMap vm;
  int a, r;
  ASSERT_TRUE(vm.cell_of(4.0, 0.0, a, r));
  const Vec2 c = vm.centre_of(a, r);
  fill(vm, 10.0, c, 0.01);  // one 1-degree x 0.1 m cell among free ones in its world cell
  m.write(vm, {0, 0, 0});
  int ix, iy;
  ASSERT_TRUE(m.cell_of(c.x, c.y, ix, iy));
  EXPECT_GT(m.cost(ix, iy), 0.99f);
}

TEST(GlobalMap, RepeatedWritesConverge) {
  GlobalMap m(small_map());
  VehicleMap vm;
  const Pose2 robot{1.0, 2.0, -0.5};
  fill(vm, 8.0, {5.0, 0.0}, 0.4);
  m.write(vm, robot);
  ASSERT_GT(at(m, robot, {5.0, 0.0}).cost, 0.99f);
  // The obstacle turns out to be free ground: each write moves the cell by alpha * conf.
  fill(vm, 8.0, {100, 100}, 0.1);
  float prev = 1.f;
  for (int k = 1; k <= 12; ++k) {
    m.write(vm, robot);
    const float c = at(m, robot, {5.0, 0.0}).cost;
    EXPECT_NEAR(c, std::pow(0.5f, static_cast<float>(k)), 1e-4f) << "write " << k;
    EXPECT_LT(c, prev);
    prev = c;
  }
  // Weaker but newer evidence: confidence = max(old * decay, new).
  int a, r;
  vm.clear();
  ASSERT_TRUE(vm.cell_of(5.0, 0.0, a, r));
  vm.write(a, r, 1.f, 0.2f);
  const Vec2 c = vm.centre_of(a, r);  // the one sample of this small cell
  prev = at(m, robot, c).cost;
  m.write(vm, robot);
  EXPECT_NEAR(at(m, robot, c).conf, 0.95f, 1e-5f);
  EXPECT_NEAR(at(m, robot, c).cost, prev + 0.1f * (1.f - prev), 1e-5f);
}

// A bump is ground truth: free ground seen there afterwards does not clear it, while the same
// evidence clears an obstacle that was only seen; clear() forgets the pin too.
TEST(GlobalMap, PinnedObstaclesStayThroughFreeObservations) {
  GlobalMap m(small_map());
  VehicleMap vm;
  const Pose2 robot{1.0, 2.0, -0.5};
  fill(vm, 8.0, {5.0, 0.0}, 0.4);
  m.write(vm, robot);
  int ix = 0, iy = 0, jx = 0, jy = 0;
  const Pose2 seen = robot.compose({5.0, 0.0, 0.0}), bumped = robot.compose({3.0, 0.0, 0.0});
  ASSERT_TRUE(m.cell_of(seen.x, seen.y, ix, iy));
  ASSERT_TRUE(m.cell_of(bumped.x, bumped.y, jx, jy));
  m.pin_obstacle(jx, jy);
  EXPECT_TRUE(m.pinned(jx, jy));
  EXPECT_FALSE(m.pinned(ix, iy));
  fill(vm, 8.0, {100, 100}, 0.1);  // everything free
  for (int k = 0; k < 20; ++k) m.write(vm, robot);
  EXPECT_LT(m.cost(ix, iy), 0.01f) << "a seen obstacle clears";
  EXPECT_EQ(m.cost(jx, jy), 1.f) << "a bumped one does not";
  EXPECT_EQ(m.confidence(jx, jy), 1.f);
  m.clear();
  EXPECT_FALSE(m.pinned(jx, jy));
  m.write(vm, robot);
  EXPECT_LT(m.cost(jx, jy), 0.5f);
}

// What a turn on the spot would sweep: a cell counts when its square comes within the radius
// (not just its centre), and only if it is costly and confident enough; off-map is not an
// obstacle.
TEST(GlobalMap, ObstacleWithinARadius) {
  GlobalMap m(small_map());
  int ix = 0, iy = 0;
  ASSERT_TRUE(m.cell_of(1.1, 0.1, ix, iy));  // the cell [1.0, 1.2) x [0.0, 0.2)
  const Vec2 robot{0.0, 0.1};
  m.set_cell(ix, iy, 0.9f, 0.8f);
  EXPECT_FALSE(m.obstacle_within(robot, 0.95, 0.7f, 0.5f));
  EXPECT_TRUE(m.obstacle_within(robot, 1.05, 0.7f, 0.5f));        // its near edge is 1.0 away
  EXPECT_TRUE(m.obstacle_within({2.2, 0.1}, 1.05, 0.7f, 0.5f));   // its far edge is 1.0 away
  EXPECT_FALSE(m.obstacle_within({1.1, 1.25}, 1.0, 0.7f, 0.5f));  // diagonal: 1.06 to its corner
  EXPECT_TRUE(m.obstacle_within({1.3, 1.25}, 1.1, 0.7f, 0.5f));
  EXPECT_FALSE(m.obstacle_within(robot, 1.05, 0.95f, 0.5f)) << "not costly enough";
  EXPECT_FALSE(m.obstacle_within(robot, 1.05, 0.7f, 0.85f)) << "not sure enough";
  m.set_cell(ix, iy, 0.5f, 1.f);
  EXPECT_FALSE(m.obstacle_within(robot, 1.05, 0.7f, 0.5f));
  m.pin_obstacle(ix, iy);
  EXPECT_TRUE(m.obstacle_within(robot, 1.05, 0.7f, 0.5f));
  EXPECT_FALSE(m.obstacle_within({-40, -40}, 5.0, 0.7f, 0.5f));  // off the map
  EXPECT_TRUE(m.obstacle_within({-31, 0.1}, 32.2, 0.7f, 0.5f));  // partly off the map
}

// FAR-OD's maps go to their own layer: the near layer (what A* treats as walls, what the
// navigator remembers) never sees them, they clear as fast as they fill, and pictures show
// them only where the near layer knows nothing.
TEST(GlobalMap, FarLayerIsSeparateAndNotSticky) {
  GlobalMapParams p = small_map();
  p.clear_rate = 0.25f;
  GlobalMap m(p);
  VehicleMap vm;
  const Pose2 robot{1.0, 2.0, -0.5};
  fill(vm, 8.0, {5.0, 0.0}, 0.4);
  m.write(vm, robot, MapLayer::kFar);
  const Pose2 w = robot.compose({5.0, 0.0, 0.0}), w2 = robot.compose({2.0, 1.0, 0.0});
  int ix, iy, jx, jy;
  ASSERT_TRUE(m.cell_of(w.x, w.y, ix, iy));
  ASSERT_TRUE(m.cell_of(w2.x, w2.y, jx, jy));
  EXPECT_FALSE(m.known(ix, iy));
  EXPECT_EQ(m.cost(ix, iy), 0.f);
  EXPECT_GT(m.far_cost(ix, iy), 0.99f);
  EXPECT_EQ(m.far_confidence(ix, iy), 1.f);
  float cost = -1.f, conf = -1.f;
  ASSERT_TRUE(m.shown(ix, iy, cost, conf));
  EXPECT_GT(cost, 0.99f);
  // The near layer sees the same obstacle: both layers now hold it.
  m.write(vm, robot);
  EXPECT_GT(m.cost(ix, iy), 0.99f);
  // Free ground seen by both: the far layer drops by alpha per write, the near one by
  // alpha * clear_rate (obstacles are sticky there).
  fill(vm, 8.0, {100, 100}, 0.1);
  m.write(vm, robot, MapLayer::kFar);
  m.write(vm, robot);
  EXPECT_NEAR(m.far_cost(ix, iy), 0.5f, 1e-4f);
  EXPECT_NEAR(m.cost(ix, iy), 1.f - 0.5f * 0.25f, 1e-4f);
  ASSERT_TRUE(m.shown(ix, iy, cost, conf));
  EXPECT_EQ(cost, m.cost(ix, iy)) << "the near layer is shown where it knows the cell";
  // A cell only the far layer knows, and one neither does.
  m.set_cell(jx, jy, 0.f, 0.f);
  m.set_cell(jx, jy, 0.3f, 0.6f, MapLayer::kFar);
  ASSERT_TRUE(m.shown(jx, jy, cost, conf));
  EXPECT_FLOAT_EQ(cost, 0.3f);
  EXPECT_FLOAT_EQ(conf, 0.6f);
  m.clear();
  EXPECT_FALSE(m.shown(ix, iy, cost, conf));
  EXPECT_EQ(m.far_confidence(jx, jy), 0.f);
}

TEST(GlobalMap, WriteDoesNotAllocate) {
  GlobalMap m(small_map());
  VehicleMap vm;
  fill(vm, 40.0, {10.0, 1.0}, 0.5);
  m.write(vm, {0, 0, 0});
  const Allocations a = count_allocations([&] {
    for (int k = 0; k < 3; ++k) m.write(vm, {0.1 * k, 0.2 * k, 0.3 * k});
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
  EXPECT_EQ(probe_news(), 2);  // the counter itself works
}

TEST(GlobalMap, RejectsBadParams) {
  GlobalMapParams p = small_map();
  p.width = 0;
  EXPECT_THROW(GlobalMap{p}, std::invalid_argument);
  p = small_map();
  p.alpha = 0.f;
  EXPECT_THROW(GlobalMap{p}, std::invalid_argument);
}

// ---- exports ----

std::string out_dir() {
  const std::string d = std::string(NEARFAR_BINARY_DIR) + "/test_global_map_out";
  std::filesystem::create_directories(d);
  return d;
}

GlobalMap export_map() {
  GlobalMapParams p;
  p.resolution_m = 0.5;
  p.origin_x = -2.0;
  p.origin_y = -1.0;
  p.width = 20;
  p.height = 10;
  GlobalMap m(p);
  m.set_cell(3, 7, 1.f, 1.f);    // obstacle
  m.set_cell(5, 2, 0.05f, 1.f);  // free
  m.set_cell(6, 2, 0.4f, 0.8f);  // in between
  return m;
}

TEST(MapExport, RosPgmAndYaml) {
  const GlobalMap m = export_map();
  const std::string base = out_dir() + "/ros";
  write_ros_map(m, base);

  std::ifstream in(base + ".pgm", std::ios::binary);
  ASSERT_TRUE(in.good());
  std::string magic;
  in >> magic;
  ASSERT_EQ(magic, "P5");
  // Header fields, skipping comment lines.
  int fields[3], nf = 0;
  while (nf < 3 && in) {
    in >> std::ws;
    if (in.peek() == '#') {
      std::string line;
      std::getline(in, line);
      continue;
    }
    in >> fields[nf++];
  }
  ASSERT_EQ(nf, 3);
  EXPECT_EQ(fields[0], 20);
  EXPECT_EQ(fields[1], 10);
  EXPECT_EQ(fields[2], 255);
  in.get();  // the single whitespace byte before the raster
  std::string raster(200, '\0');
  in.read(raster.data(), 200);
  ASSERT_EQ(in.gcount(), 200);
  const auto px = [&](int ix, int iy) {
    return static_cast<unsigned char>(raster[(10 - 1 - iy) * 20 + ix]);  // row 0 = max y
  };
  EXPECT_EQ(px(3, 7), 0);
  EXPECT_EQ(px(5, 2), 254);
  EXPECT_EQ(px(0, 0), 205);
  EXPECT_EQ(px(19, 9), 205);
  EXPECT_EQ(px(6, 2), 153);  // 255 * (1 - 0.4)

  const yaml::Node y = yaml::load_file(base + ".yaml");
  EXPECT_EQ(y.at("image").as_string(), "ros.pgm");
  EXPECT_DOUBLE_EQ(y.at("resolution").as_double(), 0.5);
  const std::vector<double> origin = y.at("origin").as_doubles(3);
  EXPECT_DOUBLE_EQ(origin[0], -2.0);
  EXPECT_DOUBLE_EQ(origin[1], -1.0);
  EXPECT_DOUBLE_EQ(origin[2], 0.0);
  EXPECT_EQ(y.at("negate").as_int(), 0);
  EXPECT_DOUBLE_EQ(y.at("occupied_thresh").as_double(), 0.65);
  EXPECT_DOUBLE_EQ(y.at("free_thresh").as_double(), 0.196);
  EXPECT_EQ(y.at("mode").as_string(), "trinary");
}

TEST(MapExport, PngShowsCostsAndPath) {
  const GlobalMap m = export_map();
  const std::string file = out_dir() + "/map.png";
  MapPngOptions o;
  o.pixels_per_cell = 4;
  // A path along y = 2.25 (row iy = 6), from x = 2 to x = 6.
  write_map_png(m, {{2.0, 2.25}, {6.0, 2.25}}, file, o);
  const cv::Mat img = cv::imread(file, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  ASSERT_EQ(img.cols, 80);
  ASSERT_EQ(img.rows, 40);
  const auto px = [&](int ix, int iy) {  // centre pixel of a cell
    return img.at<cv::Vec3b>((10 - 1 - iy) * 4 + 2, ix * 4 + 2);
  };
  const auto brightness = [](cv::Vec3b v) { return v[0] + v[1] + v[2]; };
  EXPECT_EQ(px(0, 0), cv::Vec3b(128, 128, 128));            // unknown grey
  EXPECT_GT(brightness(px(5, 2)), 3 * 200);                 // free: light
  EXPECT_LT(brightness(px(3, 7)), 3 * 50);                  // obstacle: dark
  EXPECT_LT(brightness(px(12, 6)), brightness(px(12, 5)));  // the path is drawn dark
  EXPECT_LT(brightness(px(12, 6)), 3 * 40);
}

TEST(MapExport, ErrorsNameTheFile) {
  const GlobalMap m = export_map();
  const std::string bad = "/nonexistent_dir_nearfar/sub/map";
  try {
    write_ros_map(m, bad);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(bad + ".pgm"), std::string::npos) << e.what();
  }
  try {
    write_map_png(m, {}, bad + ".png");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(bad + ".png"), std::string::npos) << e.what();
  }
}

}  // namespace
