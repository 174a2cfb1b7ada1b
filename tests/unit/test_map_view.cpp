// The shell's `map`: the vehicle map sampled into a fixed raster by the loop and drawn as text.
#include "firmware/shell/map_view.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_probe.hpp"

namespace {

using namespace nearfar;
using nearfar::firmware::shell::MapView;
using nearfar::firmware::shell::render_map_text;
using nearfar::firmware::shell::sample_vehicle_map;

// Writes (cost, confidence) into every vehicle-map cell whose centre satisfies `where`.
void fill(VehicleMap& m, const std::function<bool(double x, double y)>& where, float cost,
          float conf) {
  for (int a = 0; a < m.angles(); ++a)
    for (int r = 0; r < m.ranges(); ++r) {
      const Vec2 c = m.centre_of(a, r);
      if (where(c.x, c.y)) m.write(a, r, cost, conf);
    }
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The raster inside the frame: cells[row][col], read back from the text.
struct Drawn {
  std::vector<std::string> lines;
  int top = -1;  // index of the frame's top line
  char at(int row, int col) const { return lines.at(top + 1 + row).at(1 + col); }
  std::string right_of_frame(int row) const {
    return lines.at(top + 1 + row).substr(2 + MapView::kCols);
  }
};

Drawn draw(const MapView& v) {
  Drawn d;
  const std::string text = render_map_text(v);
  EXPECT_EQ(text.back(), '\n');
  d.lines = lines_of(text);
  for (std::size_t i = 0; i < d.lines.size(); ++i)
    if (d.lines[i].rfind("+-", 0) == 0) {
      d.top = static_cast<int>(i);
      break;
    }
  EXPECT_GE(d.top, 0) << text;
  EXPECT_GE(static_cast<int>(d.lines.size()), d.top + MapView::kRows + 2);
  return d;
}

// The documented geometry: row = kRows - 1 - x / cell_m, col = kCols / 2 - y / (cell_m / 2).
int row_of(double x, double cell_m) {
  return MapView::kRows - 1 - static_cast<int>(std::lround(x / cell_m));
}
int col_of(double y, double cell_m) {
  return MapView::kCols / 2 - static_cast<int>(std::lround(y / (cell_m * 0.5)));
}

TEST(MapView, ObstacleAheadLeftIsDrawnLeftOfCentre) {
  VehicleMap m;
  int a = 0, r = 0;
  ASSERT_TRUE(m.cell_of(5.0, 2.0, a, r));
  m.write(a, r, 1.0f, 1.0f);
  MapView v;
  sample_vehicle_map(m, 0.5, v);
  const Drawn d = draw(v);
  const int row = row_of(5.0, 0.5), col = col_of(2.0, 0.5);
  ASSERT_LT(col, MapView::kCols / 2) << "+y is the robot's left, the screen's left";
  EXPECT_EQ(d.at(row, col), '#');
  // Its mirror image on the right is not an obstacle, nor is anything else.
  EXPECT_EQ(d.at(row, MapView::kCols - 1 - col), ' ');
  int obstacles = 0;
  for (int i = 0; i < MapView::kRows; ++i)
    for (int j = 0; j < MapView::kCols; ++j) obstacles += d.at(i, j) == '#';
  EXPECT_EQ(obstacles, 1);
  EXPECT_EQ(d.at(MapView::kRows - 1, MapView::kCols / 2), 'R');
}

TEST(MapView, EmptyMapShowsOnlyUnknownAndTheRobot) {
  const VehicleMap m;
  MapView v;
  v.has_choice = true;  // no free cell, so no ray either
  v.chosen_yaw_rad = 0.3f;
  sample_vehicle_map(m, 0.5, v);
  const Drawn d = draw(v);
  int robots = 0;
  for (int i = 0; i < MapView::kRows; ++i)
    for (int j = 0; j < MapView::kCols; ++j) {
      const char c = d.at(i, j);
      EXPECT_TRUE(c == ' ' || c == 'R') << "row " << i << " col " << j << " '" << c << "'";
      robots += c == 'R';
    }
  EXPECT_EQ(robots, 1);
}

TEST(MapView, SymbolsFollowCostAndConfidence) {
  VehicleMap m;
  // Four patches straight ahead at 2, 4, 6, 8 m (each a row band across |y| < 1 m).
  const auto band = [](double x0) {
    return [x0](double x, double y) { return x >= x0 - 0.3 && x < x0 + 0.3 && std::fabs(y) < 1; };
  };
  fill(m, band(2.0), 0.1f, 0.9f);    // free
  fill(m, band(4.0), 0.45f, 0.9f);   // medium cost
  fill(m, band(6.0), 0.9f, 0.2f);    // high cost, little confidence
  fill(m, band(8.0), 0.9f, 0.9f);    // obstacle
  fill(m, band(10.0), 0.0f, 0.05f);  // seen, but too unsure to count
  MapView v;
  sample_vehicle_map(m, 0.5, v);
  const Drawn d = draw(v);
  const int c = MapView::kCols / 2;
  EXPECT_EQ(d.at(row_of(2.0, 0.5), c), '.');
  EXPECT_EQ(d.at(row_of(4.0, 0.5), c), '+');
  EXPECT_EQ(d.at(row_of(6.0, 0.5), c), '+');
  EXPECT_EQ(d.at(row_of(8.0, 0.5), c), '#');
  EXPECT_EQ(d.at(row_of(10.0, 0.5), c), ' ');
}

// Over a map free everywhere, the ray lies on the side of the chosen direction.
TEST(MapView, ChosenDirectionGoesLeftForPositiveYaw) {
  VehicleMap m;
  fill(
      m, [](double, double) { return true; }, 0.0f, 1.0f);
  for (const float yaw : {0.6f, -0.6f}) {
    MapView v;
    sample_vehicle_map(m, 0.5, v);
    v.has_choice = true;
    v.chosen_yaw_rad = yaw;
    const Drawn d = draw(v);
    int stars = 0, wrong_side = 0;
    for (int i = 0; i < MapView::kRows; ++i)
      for (int j = 0; j < MapView::kCols; ++j) {
        if (d.at(i, j) != '*') continue;
        ++stars;
        wrong_side += yaw > 0 ? j >= MapView::kCols / 2 : j <= MapView::kCols / 2;
      }
    EXPECT_GT(stars, 10) << "yaw " << yaw;
    EXPECT_EQ(wrong_side, 0) << "yaw " << yaw;
  }
  // Without a choice, no ray.
  MapView v;
  sample_vehicle_map(m, 0.5, v);
  v.chosen_yaw_rad = 0.6f;
  const Drawn d = draw(v);
  for (int i = 0; i < MapView::kRows; ++i)
    EXPECT_EQ(d.lines[d.top + 1 + i].find('*'), std::string::npos);
}

TEST(MapView, ChosenDirectionStopsAtTheFirstObstacle) {
  // Free everywhere but for a wall 4 m ahead (one write per cell: writes merge).
  const auto wall_at = [](double x, double y) { return x >= 3.8 && x < 4.2 && std::fabs(y) < 0.5; };
  VehicleMap m;
  fill(
      m, [&](double x, double y) { return !wall_at(x, y); }, 0.0f, 1.0f);
  fill(m, wall_at, 1.0f, 1.0f);
  MapView v;
  sample_vehicle_map(m, 0.5, v);
  v.has_choice = true;
  v.chosen_yaw_rad = 0.0f;
  const Drawn d = draw(v);
  const int c = MapView::kCols / 2, wall = row_of(4.0, 0.5);
  ASSERT_EQ(d.at(wall, c), '#');
  for (int i = wall + 1; i < MapView::kRows - 1; ++i) EXPECT_EQ(d.at(i, c), '*') << "row " << i;
  for (int i = 0; i < wall; ++i) {
    EXPECT_EQ(d.at(i, c), '.') << "row " << i << ": free beyond the wall, but not on the ray";
    EXPECT_EQ(d.lines[d.top + 1 + i].find('*'), std::string::npos) << "row " << i;
  }
}

TEST(MapView, CellsOutsideTheMapAreUnknown) {
  VehicleMap m;  // 100 degrees wide, 40 m deep
  fill(
      m, [](double, double) { return true; }, 0.0f, 1.0f);
  MapView v;
  sample_vehicle_map(m, 0.5, v);
  for (int row = 0; row < MapView::kRows; ++row)
    for (int col = 0; col < MapView::kCols; ++col) {
      const double x = (MapView::kRows - 1 - row) * 0.5, y = (MapView::kCols / 2 - col) * 0.25;
      int a = 0, r = 0;
      const int i = MapView::index(row, col);
      EXPECT_EQ(v.confidence[i] > 0, m.cell_of(x, y, a, r)) << row << "," << col;
      EXPECT_EQ(v.cost[i], 0);
    }
  // Both kinds exist on this raster: the sides near the robot are outside the 100 degree fan.
  EXPECT_EQ(v.confidence[MapView::index(MapView::kRows - 2, 0)], 0);
  EXPECT_EQ(v.confidence[MapView::index(0, MapView::kCols / 2)], 255);
}

TEST(MapView, SamplingAllocatesNothingAndIsRepeatable) {
  ASSERT_EQ(probe_news(), 2) << "the allocation counter does not count";
  VehicleMap m;
  fill(
      m, [](double x, double) { return x > 3.0; }, 0.7f, 0.8f);
  m.stamp_ns = 123456789;
  MapView first, again;
  sample_vehicle_map(m, 0.5, first);
  const Allocations n = count_allocations([&] {
    for (int k = 0; k < 10; ++k) sample_vehicle_map(m, 0.5, again);
  });
  EXPECT_EQ(n.news, 0);
  if (n.mallocs >= 0) {
    EXPECT_EQ(n.mallocs, 0);
  }
  EXPECT_EQ(first.cost, again.cost);
  EXPECT_EQ(first.confidence, again.confidence);
  EXPECT_EQ(again.stamp_ns, 123456789);
  EXPECT_EQ(again.cell_m, 0.5);
}

TEST(MapView, BadCellSizeIsRefused) {
  const VehicleMap m;
  MapView v;
  for (const double c : {0.0, -0.5, double(NAN), double(INFINITY)})
    EXPECT_THROW(sample_vehicle_map(m, c, v), std::invalid_argument) << c;
}

TEST(MapView, LinesHaveOneWidthAndRangeMarksEveryFiveMetres) {
  VehicleMap m;
  fill(
      m, [](double x, double) { return x > 2.0; }, 0.0f, 1.0f);
  for (const double cell : {0.5, 0.1, 0.25, 1.0, 2.0, 7.0}) {
    MapView v;
    sample_vehicle_map(m, cell, v);
    v.has_choice = true;
    v.chosen_yaw_rad = -0.2f;
    v.speed_mps = 1.25f;
    const Drawn d = draw(v);
    for (const std::string& l : d.lines) EXPECT_EQ(l.size(), d.lines.front().size()) << cell;
    // The frame is whole: borders above and below, '|' on both sides of every row.
    EXPECT_EQ(d.lines[d.top + MapView::kRows + 1], d.lines[d.top]);
    for (int i = 0; i < MapView::kRows; ++i) {
      const std::string& l = d.lines[d.top + 1 + i];
      EXPECT_EQ(l[0], '|');
      EXPECT_EQ(l[1 + MapView::kCols], '|');
    }
    // A mark names a multiple of 5 m within its row's extent ahead; at rows of 5 m or less,
    // every multiple in the raster's reach has one.
    std::vector<int> marked;
    for (int row = 0; row < MapView::kRows; ++row) {
      const std::string side = d.right_of_frame(row);
      const double x = (MapView::kRows - 1 - row) * cell;
      if (side.find_first_not_of(' ') == std::string::npos) continue;
      int k = -1;
      ASSERT_EQ(std::sscanf(side.c_str(), " %d m", &k), 1) << "'" << side << "'";
      EXPECT_EQ(k % 5, 0) << side;
      EXPECT_LE(std::fabs(k - x), cell / 2) << "cell " << cell << " row " << row;
      marked.push_back(k);
    }
    if (cell <= 5.0) {
      for (int k = 0; k < (MapView::kRows - 1) * cell; k += 5)
        EXPECT_NE(std::find(marked.begin(), marked.end(), k), marked.end())
            << "cell " << cell << ": no mark for " << k << " m";
    }
  }
  // The legend says what a character is across and a row ahead.
  MapView v;
  const std::vector<std::string> l = lines_of(render_map_text(v));
  EXPECT_NE(l[0].find("0.25 m across"), std::string::npos) << l[0];
  EXPECT_NE(l[0].find("0.50 m ahead"), std::string::npos) << l[0];
}

}  // namespace
