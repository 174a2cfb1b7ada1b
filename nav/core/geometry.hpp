#pragma once
// Small value types shared by every layer. Frames follow REP-103: x forward, y left, z up,
// yaw counter-clockwise from +x. Times are nanoseconds on the injected Clock's timeline.
#include <cmath>
#include <cstdint>

namespace nearfar {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double deg2rad(double d) {
  return d * kPi / 180.0;
}
inline constexpr double rad2deg(double r) {
  return r * 180.0 / kPi;
}
// Wraps an angle to (-pi, pi].
inline double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

// A planar pose in some frame (world, odom, ...). Which one is always said by the field that
// holds it.
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
  // Composition this ∘ d: d expressed in this pose's frame.
  Pose2 compose(const Pose2& d) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {x + c * d.x - s * d.y, y + s * d.x + c * d.y, wrap_angle(yaw + d.yaw)};
  }
  // The pose p expressed in this pose's frame (inverse(this) ∘ p).
  Pose2 relative(const Pose2& p) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    const double dx = p.x - x, dy = p.y - y;
    return {c * dx + s * dy, -s * dx + c * dy, wrap_angle(p.yaw - yaw)};
  }
};

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

}  // namespace nearfar
