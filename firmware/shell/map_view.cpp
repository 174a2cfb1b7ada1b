#include "firmware/shell/map_view.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <vector>

namespace nearfar::firmware::shell {
namespace {

using View = MapView;

std::uint8_t to_byte(float v) {
  if (!(v > 0.0f)) return 0;  // also NaN: unknown rather than garbage
  return static_cast<std::uint8_t>(std::lround(std::min(v, 1.0f) * 255.0f));
}

// The thresholds of the legend, on the 0..255 scale (compared as doubles: exact at the edges).
constexpr double kKnownConfidence = 0.1 * 255, kObstacleConfidence = 0.3 * 255;
constexpr double kFreeCost = 0.3 * 255, kObstacleCost = 0.6 * 255;

char symbol(const View& v, int i) {
  if (v.confidence[i] < kKnownConfidence) return ' ';
  if (v.cost[i] >= kObstacleCost && v.confidence[i] >= kObstacleConfidence) return '#';
  if (v.cost[i] < kFreeCost) return '.';
  return '+';
}

// Raster cell of a robot-frame point; false off the raster.
bool raster_cell(const View& v, double x, double y, int& row, int& col) {
  const double r = View::kRobotRow - std::round(x / v.cell_m);
  const double c = View::kRobotCol - std::round(y / (v.cell_m * 0.5));
  if (!(r >= 0 && r < View::kRows && c >= 0 && c < View::kCols)) return false;
  row = static_cast<int>(r);
  col = static_cast<int>(c);
  return true;
}

// Marks the free cells along the chosen direction, stopping at the first obstacle. Steps of a
// quarter row (half a column) visit every cell the ray crosses but for corner clips.
void draw_choice(const View& v, std::vector<char>& grid) {
  const double dx = std::cos(v.chosen_yaw_rad), dy = std::sin(v.chosen_yaw_rad);
  const double step = v.cell_m * 0.25;
  int last = View::index(View::kRobotRow, View::kRobotCol);
  for (int k = 1;; ++k) {
    int row = 0, col = 0;
    if (!raster_cell(v, k * step * dx, k * step * dy, row, col)) return;
    const int i = View::index(row, col);
    if (i == last) continue;
    last = i;
    if (grid[i] == '#') return;
    if (grid[i] == '.') grid[i] = '*';
  }
}

std::string fmt_m(double m) {
  char buf[32];
  std::snprintf(buf, sizeof buf, m >= 0.1 ? "%.2f" : "%.3f", m);
  return buf;
}

}  // namespace

void sample_vehicle_map(const VehicleMap& map, double cell_m, MapView& out) {
  if (!(std::isfinite(cell_m) && cell_m > 0.0))
    throw std::invalid_argument("sample_vehicle_map: cell_m must be finite and > 0");
  out.cell_m = cell_m;
  out.stamp_ns = map.stamp_ns;
  const double col_m = cell_m * 0.5;
  for (int row = 0; row < View::kRows; ++row) {
    const double x = (View::kRobotRow - row) * cell_m;
    for (int col = 0; col < View::kCols; ++col) {
      const double y = (View::kRobotCol - col) * col_m;
      const int i = View::index(row, col);
      int a = 0, r = 0;
      if (map.cell_of(x, y, a, r)) {
        out.cost[i] = to_byte(map.cost(a, r));
        out.confidence[i] = to_byte(map.confidence(a, r));
      } else {
        out.cost[i] = 0;
        out.confidence[i] = 0;
      }
    }
  }
}

std::string render_map_text(const MapView& view) {
  if (!(std::isfinite(view.cell_m) && view.cell_m > 0.0))
    throw std::invalid_argument("render_map_text: view.cell_m must be finite and > 0");
  std::vector<char> grid(View::kCols * View::kRows);
  for (int i = 0; i < View::kCols * View::kRows; ++i) grid[i] = symbol(view, i);
  if (view.has_choice && std::isfinite(view.chosen_yaw_rad)) draw_choice(view, grid);
  grid[View::index(View::kRobotRow, View::kRobotCol)] = 'R';

  // Range marks: each row whose extent ahead, [x - cell_m / 2, x + cell_m / 2), holds a
  // multiple of 5 m is marked with the one nearest its centre (the robot's row with 0 m).
  std::vector<std::string> mark(View::kRows);
  for (int row = 0; row < View::kRows; ++row) {
    const double x = (View::kRobotRow - row) * view.cell_m, h = view.cell_m * 0.5;
    const double below = std::floor(x / 5.0) * 5.0, above = below + 5.0;
    const bool in_below = below >= x - h, in_above = above < x + h;
    if (!in_below && !in_above) continue;
    const double k = in_below && (!in_above || x - below <= above - x) ? below : above;
    char buf[48];
    std::snprintf(buf, sizeof buf, " %3.0f m", k);
    mark[row] = buf;
  }

  std::vector<std::string> lines;
  lines.push_back("1 char = " + fmt_m(view.cell_m * 0.5) +
                  " m across, 1 row = " + fmt_m(view.cell_m) + " m ahead; left = robot's left");
  lines.push_back("R robot  # obstacle  + uncertain  . free  ' ' unknown  * chosen path");
  char status[160];
  if (view.has_choice) {
    const double deg = view.chosen_yaw_rad * 180.0 / M_PI;
    std::snprintf(status, sizeof status, "t %.3f s  speed %+.2f m/s  chosen %+.1f deg (%s)",
                  view.stamp_ns * 1e-9, view.speed_mps, deg,
                  deg > 0.0   ? "left"
                  : deg < 0.0 ? "right"
                              : "ahead");
  } else {
    std::snprintf(status, sizeof status, "t %.3f s  speed %+.2f m/s  no chosen direction",
                  view.stamp_ns * 1e-9, view.speed_mps);
  }
  lines.push_back(status);
  const std::string border = "+" + std::string(View::kCols, '-') + "+";
  lines.push_back(border);
  for (int row = 0; row < View::kRows; ++row)
    lines.push_back("|" + std::string(&grid[View::index(row, 0)], View::kCols) + "|" + mark[row]);
  lines.push_back(border);

  std::size_t width = 0;
  for (const std::string& l : lines) width = std::max(width, l.size());
  std::string out;
  out.reserve(lines.size() * (width + 1));
  for (std::string& l : lines) {
    l.resize(width, ' ');
    out += l;
    out += '\n';
  }
  return out;
}

}  // namespace nearfar::firmware::shell
