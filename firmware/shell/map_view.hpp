#pragma once
// The shell's `map`: the vehicle map (nav/map/vehicle_map.hpp) as ASCII art for a serial
// terminal. The map belongs to the real-time loop, so the loop copies it into a MapView, a
// small fixed raster with no pointers (sample_vehicle_map, allocation-free), and hands that to
// the shell, which renders it at leisure (render_map_text).
//
// Raster geometry, robot frame (REP-103: x forward, y left):
//   row i (0 = top) is x = (kRows - 1 - i) * cell_m ahead: the robot is in the bottom row;
//   column j is y = (kCols / 2 - j) * cell_m / 2: the screen's left is the robot's left (+y).
// Columns are half a row wide because a terminal character is about twice as tall as it is wide:
// with that, the picture is not squashed, and 61 x 31 characters show a 15 m x 15 m square.
// Each raster cell samples the vehicle-map cell under its centre (VehicleMap::cell_of): a point
// sample, so an obstacle smaller than the raster cell may fall between centres and not show.
#include <array>
#include <cstdint>
#include <string>

#include "nav/map/vehicle_map.hpp"

namespace nearfar::firmware::shell {

struct MapView {
  static constexpr int kCols = 61, kRows = 31;
  static constexpr int kRobotCol = kCols / 2, kRobotRow = kRows - 1;
  double cell_m = 0.5;  // the rows' size, ahead; columns are cell_m / 2 across
  // Row-major, row 0 at the top; cost and confidence of the map scaled from [0, 1] to 0..255.
  // Cells outside the vehicle map are unknown (confidence 0).
  std::array<std::uint8_t, kCols * kRows> cost{}, confidence{};
  bool has_choice = false;
  float chosen_yaw_rad = 0.0f;  // the planner's chosen direction (robot frame, + = left)
  float speed_mps = 0.0f;
  std::int64_t stamp_ns = 0;

  static constexpr int index(int row, int col) { return row * kCols + col; }
};

// Fills out.cost, out.confidence, out.cell_m and out.stamp_ns (the map's) from `map`; the
// planner's fields (has_choice, chosen_yaw_rad, speed_mps) are the caller's to set. No heap
// allocation. Throws std::invalid_argument unless cell_m is finite and > 0.
void sample_vehicle_map(const nearfar::VehicleMap& map, double cell_m, MapView& out);

// The raster as text, every line the same width and '\n'-terminated: two legend lines (scale
// and symbols), a status line (stamp, speed, chosen direction), then the raster in a frame of
// '-' and '|' with the range ahead marked on the right every 5 m. Symbols, in this order:
//   'R' the robot (bottom centre)
//   ' ' unknown: confidence < 0.1
//   '#' obstacle: cost >= 0.6 and confidence >= 0.3
//   '.' free: cost < 0.3
//   '+' anything between: medium cost, or a high cost seen with little confidence
//   '*' a free cell on the chosen direction, from the robot up to the first obstacle
std::string render_map_text(const MapView& view);

}  // namespace nearfar::firmware::shell
