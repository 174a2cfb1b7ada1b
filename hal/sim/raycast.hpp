#pragma once
// Ray intersection with the world's primitives and terrain: shared by the camera renderer and
// the laser model, so that what the laser measures and what stereo sees is the same geometry.
#include <cstdint>
#include <vector>

#include "hal/sim/vec3.hpp"
#include "hal/sim/world.hpp"

namespace nearfar::sim {

struct Ray {
  V3 o;  // origin
  V3 d;  // unit direction
};

struct Hit {
  float t = 0.f;  // distance along the ray
  V3 p;           // point
  V3 n;           // unit surface normal facing the ray
  std::uint8_t material = 0;
  int primitive = -1;  // index into World::primitives; -1 for terrain
};

// Nearest hit with t in (t_min, t_max); returns false (and leaves hit) when none.
bool intersect(const Primitive& prim, const Ray& ray, float t_min, float t_max, Hit& hit);
bool intersect_terrain(const HeightField& terrain, const Ray& ray, float t_max, Hit& hit);

// A 2D bucket grid over the primitives' footprints for "which primitives near here".
class PrimitiveIndex {
 public:
  PrimitiveIndex() = default;
  PrimitiveIndex(const World& world, double cell_m);
  // Appends (without duplicates) the primitives whose footprint may overlap the rectangle.
  void query(double x0, double y0, double x1, double y1, std::vector<int>& out) const;

 private:
  double ox_ = 0.0, oy_ = 0.0, cell_ = 1.0;
  int nx_ = 0, ny_ = 0;
  std::vector<std::vector<int>> cells_;
  mutable std::vector<std::uint32_t> stamp_;
  mutable std::uint32_t epoch_ = 0;
};

// Nearest hit of the ray against terrain and all `candidates` (indices into world.primitives).
bool raycast(const World& world, const std::vector<int>& candidates, const Ray& ray, float t_max,
             Hit& hit);

}  // namespace nearfar::sim
