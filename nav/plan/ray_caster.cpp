#include "nav/plan/ray_caster.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {

RayCaster::RayCaster(const RayCastParams& params) : p_(params) {
  if (p_.rays < 1 || p_.rays > RayFan::kMaxRays)
    throw std::invalid_argument("ray caster: rays must be 1.." + std::to_string(RayFan::kMaxRays) +
                                " (got " + std::to_string(p_.rays) + ")");
  if (!(p_.max_range_m > 0) || !(p_.robot_half_width_m >= 0) || !(p_.margin_m >= 0) ||
      !(p_.seen_from_m >= 0) || !(p_.min_seen_m >= 0) || !(p_.view_half_deg >= 0))
    throw std::invalid_argument(
        "ray caster: max_range_m must be > 0, robot_half_width_m, margin_m, seen_from_m, "
        "min_seen_m and view_half_deg >= 0");
  if (!(p_.lethal_cost > 0.f && p_.lethal_cost <= 1.f))
    throw std::invalid_argument("ray caster: lethal_cost must be in (0, 1]");
}

double seen_ground_from_m(const StereoCalibration& c) {
  if (!(c.fy > 0) || c.height < 1) return 0.0;
  const double down = deg2rad(c.camera_pitch_deg) + std::atan((c.height - 1 - c.cy) / c.fy);
  if (!(down > 1e-3) || !(c.camera_height_m > 0)) return 0.0;
  return c.mount_x_m + ground_line_m(c.camera_height_m, down);
}

void RayCaster::cast(const VehicleMap& vm, RayFan& out) const {
  const int n = p_.rays;
  const double fov = deg2rad(std::min(360.0, vm.params().fov_deg));
  const double range = std::min(p_.max_range_m, vm.params().range_m);
  const double hw = p_.robot_half_width_m + p_.margin_m;
  const double rstep = vm.params().range_step_m, astep = deg2rad(vm.params().angle_step_deg);
  const double view_half = deg2rad(p_.view_half_deg);
  std::array<double, RayFan::kMaxRays> cs{}, sn{};
  out.count = n;
  out.stamp_ns = vm.stamp_ns;
  for (int i = 0; i < n; ++i) {
    Ray& ray = out.ray[i];
    ray.heading_rad = (i + 0.5 - 0.5 * n) * fov / n;  // exactly 0 for the middle of an odd fan
    ray.free_m = range;
    ray.hit = false;
    cs[i] = std::cos(ray.heading_rad);
    sn[i] = std::sin(ray.heading_rad);
  }

  // Obstacle pass: each lethal cell shortens every ray whose corridor it reaches. A cell counts
  // as a disc of half its larger side around its centre.
  const int nr = std::min(vm.ranges(), static_cast<int>(std::ceil((range + hw) / rstep)) + 1);
  for (int a = 0; a < vm.angles(); ++a) {
    for (int r = 0; r < nr; ++r) {
      if (!(vm.confidence(a, r) > 0.f) || vm.cost(a, r) < p_.lethal_cost) continue;
      const Vec2 c = vm.centre_of(a, r);
      const double ext = 0.5 * std::max(rstep, vm.range_of(r) * astep);
      for (int i = 0; i < n; ++i) {
        const double along = c.x * cs[i] + c.y * sn[i];
        if (along < 0) continue;  // behind the ray's start
        const double lat = -c.x * sn[i] + c.y * cs[i];
        if (std::abs(lat) > hw + ext) continue;
        const double d = std::max(0.0, along - ext);
        Ray& ray = out.ray[i];
        if (d < ray.free_m) {
          ray.free_m = d;
          ray.hit = true;
        }
      }
    }
  }

  // Cost pass: the mean along each ray's line up to where it stops.
  for (int i = 0; i < n; ++i) {
    Ray& ray = out.ray[i];
    ray.unlooked = p_.seen_from_m > 0 && std::abs(ray.heading_rad) > view_half;
    for (double s = p_.seen_from_m; p_.seen_from_m > 0 && !ray.unlooked && s < ray.free_m;
         s += rstep) {
      int a, r;
      if (vm.cell_of(s * cs[i], s * sn[i], a, r) && vm.confidence(a, r) > 0.f) continue;
      ray.free_m = s < p_.seen_from_m + p_.min_seen_m ? 0.0 : s;
      break;
    }
    double sum_cost = 0, sum_conf = 0;
    int samples = 0;
    for (double s = 0.5 * rstep; s < ray.free_m; s += rstep) {
      int a, r;
      ++samples;
      if (!vm.cell_of(s * cs[i], s * sn[i], a, r)) continue;
      sum_cost += vm.cost(a, r);
      sum_conf += vm.confidence(a, r);
    }
    ray.mean_cost = samples ? static_cast<float>(sum_cost / samples) : 0.f;
    ray.mean_confidence = samples ? static_cast<float>(sum_conf / samples) : 0.f;
    ray.end = {ray.free_m * cs[i], ray.free_m * sn[i]};
  }
}

}  // namespace nearfar
