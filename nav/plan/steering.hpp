#pragma once
// Where the local and global planners meet. The ray fan (vehicle map) proposes candidate
// waypoints, the global planner says which one leads best to the goal, and the wheels follow
// that candidate's ray in the robot frame ("trust our eyes"): pose error can pick a worse
// route but cannot steer the robot into an obstacle it sees.
#include <array>
#include <span>

#include "nav/core/geometry.hpp"
#include "nav/plan/ray_caster.hpp"

namespace nearfar {

struct SteeringParams {
  double min_free_m = 1.5;     // rays free for less than this are not candidates
  double max_curvature = 1.0;  // steering limit, 1/m
  double lookahead_m = 2.0;    // curvature aims at the point this far along the chosen ray
  double max_speed_mps = 1.0;
  double min_speed_mps = 0.2;    // when the chosen ray is free just min_free_m
  double slow_distance_m = 4.0;  // full speed when the chosen ray is free this far
  double cost_slowdown = 0.5;    // speed *= 1 - cost_slowdown * the ray's mean cost
  double turn_rate_radps = 0.8;  // in-place turns when blocked
  // A candidate's start cost is free_m * (1 + cost_weight * mean cost): keep it equal to the
  // global planner's cost_weight so that both halves of a route are in the same units.
  double cost_weight = 4.0;
};

// The candidate waypoints handed to the global planner (world frame), with the ray each came
// from. Fixed capacity.
struct Candidates {
  std::array<Vec2, RayFan::kMaxRays> world;
  std::array<double, RayFan::kMaxRays> cost;
  std::array<int, RayFan::kMaxRays> ray;
  int count = 0;
  std::span<const Vec2> points() const { return {world.data(), static_cast<std::size_t>(count)}; }
  std::span<const double> costs() const { return {cost.data(), static_cast<std::size_t>(count)}; }
};

struct DriveDecision {
  double heading_rad = 0.0;      // direction chosen, robot frame, + = left
  double curvature = 0.0;        // 1/m, + = left
  double speed_mps = 0.0;        // forward; negative backs up
  double turn_rate_radps = 0.0;  // in-place turn (+ = left) when speed is 0
  bool blocked = true;           // no ray free for min_free_m
  int ray = -1;                  // fan index of the ray followed (or faced, when blocked)
};

struct WheelSpeeds {
  double left_mps = 0.0;
  double right_mps = 0.0;
};

class Steering {
 public:
  explicit Steering(const SteeringParams& params = {});
  const SteeringParams& params() const { return p_; }

  // The ends of the rays free for at least min_free_m, placed at the robot's world pose.
  // looked_only leaves out the unlooked rays (the robot may not turn on the spot to look).
  void candidates(const RayFan& fan, const Pose2& robot_world, Candidates& out,
                  bool looked_only = false) const;

  // Follows candidate `chosen` (the global planner's best_start; -1 when there is no plan:
  // then the free ray closest to goal_bearing_rad, robot frame). Speed grows with the ray's
  // free length and falls with its cost. An unlooked ray is turned to on the spot, not driven. With
  // no candidate the robot is blocked: it turns in place towards the ray that is free the longest
  // (ties: nearest the goal bearing), left when that ray is straight ahead. Maneuver handles being
  // blocked for long.
  DriveDecision decide(const RayFan& fan, const Candidates& c, int chosen,
                       double goal_bearing_rad) const;

 private:
  SteeringParams p_;
};

// Differential drive: the wheel speeds that drive the decision's speed and curvature (or turn
// in place), both scaled down together when one would exceed max_wheel_mps, so the curvature
// is kept.
WheelSpeeds to_wheels(const DriveDecision& d, double track_m, double max_wheel_mps);

}  // namespace nearfar
