#pragma once
// Pictures of the global map for people and for ROS tools. Not on the real-time path: these
// allocate, and they write files (their whole job). Errors name the file.
#include <optional>
#include <string>
#include <vector>

#include "nav/core/geometry.hpp"
#include "nav/map/global_map.hpp"

namespace nearfar {

struct MapPngOptions {
  std::optional<Vec2> start;  // drawn as a green disc
  std::optional<Vec2> goal;   // drawn as a blue ring
  int pixels_per_cell = 2;
};

// Both exports show each cell as GlobalMap::shown does: the near layer where it knows the
// cell, FAR-OD's far layer where only that does.
//
// A picture like the paper's Fig. 6: unknown grey, free ground light, cost as a ramp through
// yellow and red to a dark obstacle colour (faded towards grey where confidence is low), the
// robot's path (world frame) as a black line. North-up: row 0 is the map's max y. The format
// comes from the file's extension (.png expected).
void write_map_png(const GlobalMap& map, const std::vector<Vec2>& path, const std::string& file,
                   const MapPngOptions& options = {});

// ROS map_server trinary thresholds, written into the YAML and used to classify cells.
struct RosMapOptions {
  double occupied_thresh = 0.65;
  double free_thresh = 0.196;
};

// base_path + ".pgm" (P5, 8-bit, row 0 = max y) and base_path + ".yaml" for ROS map_server:
// 254 free, 0 occupied, 205 unknown (never seen). Known cells whose cost lies between the
// thresholds keep the grey level 255*(1-cost), which trinary readers load as unknown and
// "scale" readers as that cost. The YAML's image is the PGM's file name (same directory).
void write_ros_map(const GlobalMap& map, const std::string& base_path,
                   const RosMapOptions& options = {});

}  // namespace nearfar
