#pragma once
// The local planner of Hadsell et al.: "casting rays in each direction and stopping when an
// obstacle is encountered", in the vehicle map (robot frame, so pose error cannot move the
// obstacles). Each ray's end is a candidate waypoint for the global planner; the ray chosen is
// what the wheels follow.
#include <array>
#include <cstdint>

#include "nav/core/geometry.hpp"
#include "nav/map/vehicle_map.hpp"

namespace nearfar {

struct RayCastParams {
  int rays = 51;             // spread evenly across the vehicle map's field of view
  double max_range_m = 5.0;  // FAST-OD's reach; up to the vehicle map's range (40 m)
  float lethal_cost = 0.7f;  // a cell at least this costly (and seen) stops a ray
  double robot_half_width_m = 0.35;
  double margin_m = 0.1;  // added to the half width: the swept corridor's half width
};

struct Ray {
  double heading_rad = 0.0;  // robot frame, + = left
  double free_m = 0.0;       // distance to the first lethal cell in the swept corridor
  bool hit = false;          // stopped by an obstacle (false: ran to max range)
  float mean_cost = 0.f;     // along the ray line up to free_m; unseen cells count as 0
  float mean_confidence = 0.f;
  Vec2 end;  // candidate waypoint, robot frame: the ray at free_m
};

struct RayFan {
  static constexpr int kMaxRays = 181;
  std::array<Ray, kMaxRays> ray;
  int count = 0;
  std::int64_t stamp_ns = 0;  // of the vehicle map it was cast in
};

class RayCaster {
 public:
  explicit RayCaster(const RayCastParams& params = {});
  const RayCastParams& params() const { return p_; }

  // Casts the fan. Unseen cells (confidence 0) do not stop rays: the fan's rays end at FAST-OD's
  // range, where the camera has looked. No allocation.
  //
  // A ray stops at the first lethal cell whose area comes within the corridor's half width of
  // the ray line (so a gap narrower than the robot blocks the ray, not just a cell on the line).
  // The search runs over the lethal cells (few) times the rays, not over corridor samples.
  void cast(const VehicleMap& vm, RayFan& out) const;

 private:
  RayCastParams p_;
};

}  // namespace nearfar
