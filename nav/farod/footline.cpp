#include "nav/farod/footline.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

#include "nav/core/geometry.hpp"

namespace nearfar {
namespace {

// Below this gradient (pixels of disparity per pixel) the plane is taken as unsloped: it is
// then either not ground or seen edge-on, and its lines are meaningless.
constexpr double kMinSlope = 1e-12;

void require_distance(double distance_m, const char* who, const char* name = "distance_m") {
  if (!(distance_m > 0.0))
    throw std::invalid_argument(std::string(who) + ": " + name + " must be > 0, got " +
                                std::to_string(distance_m));
}

// The line a u + b v = rhs clipped to the image rectangle of pixel centres, by intersecting
// the parameter intervals of the line inside each pair of edges (Liang-Barsky).
Footline clip_line(double a, double b, double rhs, int width, int height) {
  Footline f;
  const double n = std::hypot(a, b);
  if (!(n > kMinSlope) || width <= 0 || height <= 0) return f;
  // Direction along the line, left to right (downwards if vertical), and its closest point
  // to the origin.
  double tx = b / n, ty = -a / n;
  if (tx < 0.0 || (tx == 0.0 && ty < 0.0)) {
    tx = -tx;
    ty = -ty;
  }
  const double px = a * rhs / (n * n), py = b * rhs / (n * n);
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  const auto slab = [&](double p, double t, double max) {
    if (std::abs(t) < 1e-15) return p >= 0.0 && p <= max;
    double s0 = (0.0 - p) / t, s1 = (max - p) / t;
    if (s0 > s1) std::swap(s0, s1);
    lo = std::max(lo, s0);
    hi = std::min(hi, s1);
    return true;
  };
  if (!slab(px, tx, width - 1.0) || !slab(py, ty, height - 1.0) || lo > hi) return f;
  f.valid = true;
  f.x0 = px + lo * tx;
  f.y0 = py + lo * ty;
  f.x1 = px + hi * tx;
  f.y1 = py + hi * ty;
  return f;
}

}  // namespace

Footline footline_at_disparity(const GroundPlane& g, double disparity, int width, int height) {
  Footline f;
  if (g.valid && disparity > 0.0)
    f = clip_line(g.disparity[0], g.disparity[1], disparity - g.disparity[2], width, height);
  f.disparity = disparity;
  return f;
}

double disparity_at_distance(const StereoCalibration& cal, double distance_m) {
  require_distance(distance_m, "disparity_at_distance");
  return cal.fx * cal.baseline_m / distance_m;
}

Footline footline_at_distance(const GroundPlane& g, const StereoCalibration& cal,
                              double distance_m) {
  require_distance(distance_m, "footline_at_distance");
  Footline f =
      footline_at_disparity(g, disparity_at_distance(cal, distance_m), cal.width, cal.height);
  f.distance_m = distance_m;
  return f;
}

Footline horizon_line(const GroundPlane& g, int width, int height) {
  if (!g.valid) return {};
  return clip_line(g.disparity[0], g.disparity[1], -g.disparity[2], width, height);
}

double horizon_roll_rad(const GroundPlane& g) {
  const double a = g.disparity[0], b = g.disparity[1];
  if (!g.valid || !(std::hypot(a, b) > kMinSlope)) return 0.0;
  // Along a footline a du + b dv = 0, so its slope is dv/du = -a / b: it rises to the right
  // (dv < 0, rows grow downwards) when a / b > 0.
  return std::atan2(a, b);
}

std::optional<Eigen::Vector3d> ground_point_camera(const GroundPlane& g,
                                                   const StereoCalibration& cal, double u,
                                                   double v) {
  if (!g.valid) return std::nullopt;
  const double d = g.disparity[0] * u + g.disparity[1] * v + g.disparity[2];
  if (!(d > 0.0)) return std::nullopt;
  const double z = cal.fx * cal.baseline_m / d;
  return Eigen::Vector3d((u - cal.cx) * z / cal.fx, (v - cal.cy) * z / cal.fy, z);
}

Eigen::Vector3d camera_to_robot(const StereoCalibration& cal, const Eigen::Vector3d& p) {
  const double pitch = deg2rad(cal.camera_pitch_deg);
  const double c = std::cos(pitch), s = std::sin(pitch);
  return {cal.mount_x_m + p.z() * c - p.y() * s, cal.mount_y_m - p.x(),
          cal.camera_height_m - p.z() * s - p.y() * c};
}

std::optional<Eigen::Vector3d> ground_point_robot(const GroundPlane& g,
                                                  const StereoCalibration& cal, double u,
                                                  double v) {
  const auto p = ground_point_camera(g, cal, u, v);
  if (!p) return std::nullopt;
  return camera_to_robot(cal, *p);
}

std::array<double, kPaperBands> band_distances(double nearest_m, double ratio) {
  require_distance(nearest_m, "band_distances", "nearest_m");
  if (!(ratio > 1.0))
    throw std::invalid_argument("band_distances: ratio must be > 1, got " + std::to_string(ratio));
  std::array<double, kPaperBands> z{};
  for (int k = 0; k < kPaperBands; ++k) z[k] = nearest_m * std::pow(ratio, k);
  return z;
}

}  // namespace nearfar
