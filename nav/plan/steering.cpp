#include "nav/plan/steering.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace nearfar {

Steering::Steering(const SteeringParams& params) : p_(params) {
  if (!(p_.min_free_m >= 0) || !(p_.max_curvature > 0) || !(p_.lookahead_m > 0) ||
      !(p_.max_speed_mps > 0) || !(p_.min_speed_mps >= 0 && p_.min_speed_mps <= p_.max_speed_mps) ||
      !(p_.slow_distance_m > p_.min_free_m) || !(p_.cost_slowdown >= 0 && p_.cost_slowdown <= 1) ||
      !(p_.turn_rate_radps > 0) || !(p_.cost_weight >= 0))
    throw std::invalid_argument(
        "steering: need min_free_m >= 0, slow_distance_m > min_free_m, max_curvature, "
        "lookahead_m, max_speed_mps, turn_rate_radps > 0, 0 <= min_speed_mps <= max_speed_mps, "
        "cost_slowdown in [0, 1], cost_weight >= 0");
}

void Steering::candidates(const RayFan& fan, const Pose2& pose, Candidates& out,
                          bool looked_only) const {
  out.count = 0;
  for (int i = 0; i < fan.count; ++i) {
    const Ray& r = fan.ray[i];
    if (r.free_m < p_.min_free_m || (looked_only && r.unlooked)) continue;
    const Pose2 w = pose.compose({r.end.x, r.end.y, 0.0});
    out.world[out.count] = {w.x, w.y};
    out.cost[out.count] = r.free_m * (1.0 + p_.cost_weight * r.mean_cost);
    out.ray[out.count] = i;
    ++out.count;
  }
}

DriveDecision Steering::decide(const RayFan& fan, const Candidates& c, int chosen,
                               double goal_bearing) const {
  DriveDecision d;
  if (fan.count == 0) return d;
  const auto off_goal = [&](int i) {
    return std::abs(wrap_angle(fan.ray[i].heading_rad - goal_bearing));
  };
  if (c.count == 0) {
    int best = 0;
    for (int i = 1; i < fan.count; ++i) {
      const double f = fan.ray[i].free_m, fb = fan.ray[best].free_m;
      if (f > fb || (f == fb && off_goal(i) < off_goal(best))) best = i;
    }
    d.ray = best;
    d.heading_rad = fan.ray[best].heading_rad;
    d.turn_rate_radps = d.heading_rad < 0 ? -p_.turn_rate_radps : p_.turn_rate_radps;
    return d;
  }
  if (chosen < 0 || chosen >= c.count) {
    chosen = 0;
    for (int k = 1; k < c.count; ++k)
      if (off_goal(c.ray[k]) < off_goal(c.ray[chosen])) chosen = k;
  }
  const Ray& r = fan.ray[c.ray[chosen]];
  d.blocked = false;
  d.ray = c.ray[chosen];
  d.heading_rad = r.heading_rad;
  if (r.unlooked) {  // look before driving: turn on the spot until the camera sees the way
    d.turn_rate_radps = r.heading_rad < 0 ? -p_.turn_rate_radps : p_.turn_rate_radps;
    return d;
  }
  // The arc tangent to the robot's heading through the ray's point at the lookahead.
  const double look = std::max(1e-3, std::min(p_.lookahead_m, r.free_m));
  d.curvature =
      std::clamp(2.0 * std::sin(r.heading_rad) / look, -p_.max_curvature, p_.max_curvature);
  const double room =
      std::clamp((r.free_m - p_.min_free_m) / (p_.slow_distance_m - p_.min_free_m), 0.0, 1.0);
  const double v = p_.min_speed_mps + (p_.max_speed_mps - p_.min_speed_mps) * room;
  d.speed_mps = std::max(p_.min_speed_mps, v * (1.0 - p_.cost_slowdown * r.mean_cost));
  return d;
}

WheelSpeeds to_wheels(const DriveDecision& d, double track_m, double max_wheel_mps) {
  if (!(track_m > 0) || !(max_wheel_mps > 0))
    throw std::invalid_argument("to_wheels: track_m and max_wheel_mps must be > 0");
  const double v = d.speed_mps;
  const double w = std::abs(v) > 1e-9 ? v * d.curvature : d.turn_rate_radps;
  WheelSpeeds s{v - 0.5 * w * track_m, v + 0.5 * w * track_m};
  const double peak = std::max(std::abs(s.left_mps), std::abs(s.right_mps));
  if (peak > max_wheel_mps) {
    s.left_mps *= max_wheel_mps / peak;
    s.right_mps *= max_wheel_mps / peak;
  }
  return s;
}

}  // namespace nearfar
