#pragma once
// Shared by world_loader.cpp (sections, value checks) and world_generators.cpp (terrain,
// ground map and obstacle expansion). Not part of the simulator's API.
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "hal/sim/world.hpp"
#include "nav/core/yaml.hpp"

namespace nearfar::sim::detail {

// An interval a value must lie in; the message says "must be > 0" or "must be in [0, 1]".
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
};
inline constexpr Range kAny{};
inline constexpr Range kPositive{0.0, std::numeric_limits<double>::infinity(), true, false};
inline constexpr Range kNonNegative{0.0, std::numeric_limits<double>::infinity(), false, false};
inline constexpr Range kUnit{0.0, 1.0, false, false};
inline constexpr Range kUnitOpenLow{0.0, 1.0, true, false};

const yaml::Node& mapping(const yaml::Node& n);
const yaml::Node& sequence(const yaml::Node& n);
// The node's number, finite and within `r`; fails on the node otherwise.
double number(const yaml::Node& n, Range r = kAny);
// `map[key]` if present (checked against `r`), else `fallback`.
double number(const yaml::Node& map, std::string_view key, double fallback, Range r = kAny);
Vec2 vec2(const yaml::Node& n);
// [v0, v1, v2] with every element in `r`.
V3 vec3(const yaml::Node& n, Range r = kAny);
// A sequence of [x, y] points with at least `min_points` of them.
std::vector<Vec2> points(const yaml::Node& n, std::size_t min_points);
// Index of the material named by `map[key]` (or `fallback` when absent); unknown names fail.
std::uint8_t material(const yaml::Node& map, std::string_view key, std::string_view fallback,
                      const World& world);
// ", did you mean 'grass'?" when a known name is within two edits of `name`, else "".
std::string did_you_mean(std::string_view name, const std::vector<std::string>& known);
// Fails on `n` when p is outside the terrain's extent.
void check_inside(const yaml::Node& n, Vec2 p, const HeightField& terrain);

// Deterministic hashing (splitmix64) so that generated worlds are identical everywhere.
std::uint64_t mix64(std::uint64_t x);
inline std::uint64_t hash2(std::uint64_t a, std::uint64_t b) {
  return mix64(a ^ mix64(b));
}

// Samples the terrain section into world.terrain (grid, base height, hills, roughness).
void build_terrain(const yaml::Node& terrain, World& world);
// Rasterises the `surfaces` list into world.ground (world.terrain and materials must be set).
void paint_surfaces(const yaml::Node* surfaces, World& world);
// Expands the `obstacles` list into world.obstacles and world.primitives.
void build_obstacles(const yaml::Node* obstacles, World& world);

}  // namespace nearfar::sim::detail
