#pragma once
// The simulated world: terrain, materials, obstacles, named regions, lighting and the fault
// schedule, as loaded from a world file (hal/sim/worlds/*.yaml; format in
// hal/sim/worlds/README.md). Everything is in the world frame, REP-103 (x east-ish/forward at
// start, y left, z up), metres.
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "hal/sim/vec3.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::sim {

// How a material's texture varies; all are procedural, band-limited to the pixel footprint.
enum class Pattern : std::uint8_t {
  noise,   // multi-octave value noise (dirt, concrete, grass blades at fine octaves)
  gravel,  // cellular stones of varying brightness
  grain,   // anisotropic streaks along z (bark)
  leaves,  // high-contrast blotches (foliage)
};

struct Material {
  std::string name;
  V3 albedo{0.5f, 0.5f, 0.5f};  // linear RGB, 0..1
  float contrast = 0.3f;        // relative texture amplitude
  float scale_m = 0.5f;         // wavelength of the coarsest texture octave
  Pattern pattern = Pattern::noise;
  float slip = 0.0f;  // fraction of wheel travel lost on this surface (0 = none)
};

// Terrain heights on a regular grid, bilinear between samples, clamped outside.
struct HeightField {
  double origin_x = 0.0, origin_y = 0.0;  // world position of sample (0, 0)
  double resolution = 1.0;                // metres between samples
  int nx = 0, ny = 0;
  std::vector<float> z;  // row-major, z[iy * nx + ix]
  float min_z = 0.f, max_z = 0.f;
  float max_slope = 0.f;  // max |gradient| over the grid: bounds safe steps when ray marching

  // Recomputes min_z, max_z and max_slope from z; loaders call it after filling z.
  void update_bounds();

  float height(double x, double y) const;
  // dz/dx, dz/dy at (x, y) (of the bilinear surface).
  Vec2 gradient(double x, double y) const;
  bool flat() const { return max_z == min_z; }
};

// Ground material per cell (index into World::materials), rasterised from the world file's
// surfaces so that lookups in the renderer are O(1).
struct MaterialMap {
  double origin_x = 0.0, origin_y = 0.0, resolution = 0.1;
  int nx = 0, ny = 0;
  std::vector<std::uint8_t> id;
  std::uint8_t fallback = 0;
  std::uint8_t at(double x, double y) const;
};

enum class Shape : std::uint8_t {
  box,        // oriented box: centre, half extents, yaw about z
  cylinder,   // vertical: centre, hx = radius, hz = half height
  ellipsoid,  // axis-aligned radii hx, hy, hz
  bush,       // ellipsoid volume filled with leaf voxels of size `leaf`, a fraction `density`
              // of them solid: stereo and the laser see through the holes
};

struct Primitive {
  Shape shape = Shape::box;
  V3 c;  // centre
  V3 h;  // half extents / radii
  float yaw = 0.f, cos_yaw = 1.f, sin_yaw = 0.f;
  std::uint8_t material = 0;
  float density = 1.f;
  float leaf = 0.1f;
  std::uint32_t seed = 0;  // bush voxel pattern
  int obstacle = -1;       // index into World::obstacles
  bool collides = true;    // false for parts above any robot (a tree's crown)
};

// One obstacle as written in the world file; it expands into primitives[first, first+count).
struct Obstacle {
  std::string type;  // building, box, tree, bush, table, ...
  std::string name;  // the file's `name:` or "TYPE@LINE"
  int line = 0;
  int first = 0, count = 0;
};

struct Region {
  enum class Type { circle, polygon, line };
  std::string name;
  Type type = Type::circle;
  std::vector<Vec2> points;  // circle: centre; polygon: vertices; line: two end points
  double radius = 0.0;
  bool contains(Vec2 p) const;             // circle and polygon
  bool crossed(Vec2 from, Vec2 to) const;  // line: the segment from→to crosses it
};

struct Lighting {
  float sun_azimuth_deg = 135.f;  // from +x towards +y
  float sun_elevation_deg = 45.f;
  float sun = 0.8f;  // direct intensity
  float ambient = 0.35f;
  V3 sky_horizon{0.75f, 0.8f, 0.85f};
  V3 sky_zenith{0.35f, 0.5f, 0.8f};
  float exposure = 1.0f;  // global gain applied by the camera
};

// A scheduled fault on one simulated device (see hal/sim/faults.hpp for the kinds).
struct FaultSpec {
  std::string device;  // camera, laser, drive, pose, bumper
  std::string kind;    // drop, freeze, noise, disconnect, fault
  double start_s = 0.0;
  double duration_s = std::numeric_limits<double>::infinity();
  double probability = 1.0;  // drop: per-frame/scan probability
  double magnitude = 1.0;    // noise: multiplier of the device's normal noise
  std::string origin;        // "FILE:LINE" or "--fault" for error messages and reports
};

struct World {
  std::string name;
  std::string file;
  std::uint64_t seed = 1;
  HeightField terrain;
  std::vector<Material> materials;  // index 0..254
  MaterialMap ground;
  std::vector<Primitive> primitives;
  std::vector<Obstacle> obstacles;
  Pose2 start;
  Vec2 goal;
  std::vector<Region> regions;  // includes "dead_end" and "finish" where the course has them
  std::vector<Vec2> route;      // a drivable reference line from start to finish (optional)
  Lighting lighting;
  std::vector<FaultSpec> faults;

  const Region* region(std::string_view name) const;
  int material_index(std::string_view name) const;  // -1 if unknown
};

// Loads a world file. Errors throw yaml::Error naming file, line and key.
World load_world(const std::string& path);
World parse_world(std::string_view text, const std::string& file);
// Resolves "course1" to hal/sim/worlds/course1.yaml (searching NEARFAR_WORLDS, the source
// tree and the install prefix); a path with a '/' or ending in .yaml is used as given.
std::string resolve_world(const std::string& name_or_path);

}  // namespace nearfar::sim
