#pragma once
// The local planner of Hadsell et al.: "casting rays in each direction and stopping when an
// obstacle is encountered", in the vehicle map (robot frame, so pose error cannot move the
// obstacles). Each ray's end is a candidate waypoint for the global planner; the ray chosen is
// what the wheels follow.
#include <array>
#include <cstdint>

#include "nav/core/calibration.hpp"
#include "nav/core/geometry.hpp"
#include "nav/map/vehicle_map.hpp"

namespace nearfar {

struct RayCastParams {
  int rays = 51;             // spread evenly across the vehicle map's field of view
  double max_range_m = 5.0;  // FAST-OD's reach; up to the vehicle map's range (40 m)
  float lethal_cost = 0.7f;  // a cell at least this costly (and seen) stops a ray
  double robot_half_width_m = 0.35;
  // Added to the half width: the swept corridor's half width. 0.2, not 0.1: the simulated
  // bushes' leaves reach past their mapped cells: with 0.1 the robot's front corner clipped
  // course2's corner bush in 1 of 5 far-trained runs, with 0.2 in none (README, Table 5).
  double margin_m = 0.2;
  // > 0: a ray in the camera's view (|heading| <= view_half_deg) also ends where its line, past
  // this distance, first meets ground nobody has seen (confidence 0), and one that sees less
  // than min_seen_m of ground there is free for 0 m. The distance is where the camera's view
  // of the ground begins (seen_ground_from_m): nearer, only memory could have seen it. A ray
  // outside the view is `unlooked`. 0: unseen ground does not end rays.
  double seen_from_m = 0.0;
  double min_seen_m = 0.5;
  double view_half_deg = 180.0;
};

struct Ray {
  double heading_rad = 0.0;  // robot frame, + = left
  double free_m = 0.0;       // to the first lethal cell in the swept corridor (or unseen ground)
  bool hit = false;          // stopped by an obstacle (false: max range or unseen ground)
  float mean_cost = 0.f;     // along the ray line up to free_m; unseen cells count as 0
  float mean_confidence = 0.f;
  Vec2 end;  // candidate waypoint, robot frame: the ray at free_m
  // Outside the camera's view (seen_from_m > 0): free_m is what obstacles allow, unseen ground
  // counted free, so that the global planner can still choose the way; Steering turns the
  // robot to look along it before driving it.
  bool unlooked = false;
};

struct RayFan {
  static constexpr int kMaxRays = 181;
  std::array<Ray, kMaxRays> ray;
  int count = 0;
  std::int64_t stamp_ns = 0;  // of the vehicle map it was cast in
};

// Where the camera's view of flat ground begins, robot frame: the bottom image row's ray meets
// the ground this far ahead of the robot's origin. 0 when that row looks level or up.
double seen_ground_from_m(const StereoCalibration& camera);

class RayCaster {
 public:
  explicit RayCaster(const RayCastParams& params = {});
  const RayCastParams& params() const { return p_; }

  // Casts the fan. With seen_from_m 0, unseen cells (confidence 0) do not stop rays: the fan's
  // rays end at FAST-OD's range, where the camera has looked ahead. But the fan (100 degrees) is
  // wider than the camera (66): its outer rays run beside the robot over ground it may never
  // have seen, and a robot that drives such a ray turns into a bush it never looked at
  // (course2: 5 of 5 seeds). With seen_from_m > 0 the rays in view end at unseen ground, and
  // the others are marked unlooked. No allocation.
  //
  // A ray stops at the first lethal cell whose area comes within the corridor's half width of
  // the ray line (so a gap narrower than the robot blocks the ray, not just a cell on the line).
  // The search runs over the lethal cells (few) times the rays, not over corridor samples.
  void cast(const VehicleMap& vm, RayFan& out) const;

 private:
  RayCastParams p_;
};

}  // namespace nearfar
