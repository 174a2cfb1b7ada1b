#pragma once
// Pure pursuit along a polyline: the curvature that brings the robot onto the path a
// lookahead distance ahead. Used by the scripted drive (follow a list of waypoints).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "nav/core/geometry.hpp"

namespace nearfar {

struct PursuitResult {
  double curvature = 0.0;    // 1/m, + = left
  double remaining_m = 0.0;  // along the path from the projection to the end
  std::size_t segment = 0;   // segment the robot is on (monotonic when `from_segment` is fed back)
};

inline PursuitResult pure_pursuit(const std::vector<Vec2>& path, const Pose2& pose,
                                  double lookahead, std::size_t from_segment = 0) {
  PursuitResult r;
  if (path.size() < 2) return r;
  // Projection onto the path, searching forward from the last segment so loops don't confuse it.
  double best = INFINITY, best_s = 0.0;
  std::size_t best_seg = from_segment;
  for (std::size_t i = from_segment; i + 1 < path.size() && i < from_segment + 8; ++i) {
    const Vec2 a = path[i], b = path[i + 1];
    const double dx = b.x - a.x, dy = b.y - a.y, len2 = dx * dx + dy * dy;
    const double k =
        len2 > 0 ? std::clamp(((pose.x - a.x) * dx + (pose.y - a.y) * dy) / len2, 0.0, 1.0) : 0.0;
    const double d = std::hypot(a.x + k * dx - pose.x, a.y + k * dy - pose.y);
    if (d < best) {
      best = d;
      best_seg = i;
      best_s = k * std::sqrt(len2);
    }
  }
  // Walk `lookahead` metres along the path from the projection.
  double left = lookahead + best_s;
  Vec2 target = path.back();
  double remaining = -best_s;
  bool found = false;
  for (std::size_t i = best_seg; i + 1 < path.size(); ++i) {
    const double len = std::hypot(path[i + 1].x - path[i].x, path[i + 1].y - path[i].y);
    remaining += len;
    if (!found && left <= len && len > 0) {
      const double k = left / len;
      target = {path[i].x + k * (path[i + 1].x - path[i].x),
                path[i].y + k * (path[i + 1].y - path[i].y)};
      found = true;
    }
    left -= len;
  }
  const Pose2 rel = pose.relative({target.x, target.y, 0.0});
  const double d2 = rel.x * rel.x + rel.y * rel.y;
  r.curvature = d2 > 1e-9 ? 2.0 * rel.y / d2 : 0.0;
  r.remaining_m = std::max(0.0, remaining);
  r.segment = best_seg;
  return r;
}

}  // namespace nearfar
