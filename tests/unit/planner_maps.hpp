#pragma once
// Vehicle maps for the planner tests (test_ray_caster, test_planner), robot frame.
#include <cmath>

#include "nav/map/vehicle_map.hpp"

namespace nearfar::planner_maps {

// Vehicle map seen out to `range`; `lethal(x, y)` (robot frame) marks the obstacles.
template <typename F>
VehicleMap seen(double range, F lethal) {
  VehicleMap vm;
  for (int a = 0; a < vm.angles(); ++a)
    for (int r = 0; r < vm.ranges() && vm.range_of(r) < range; ++r) {
      const Vec2 c = vm.centre_of(a, r);
      vm.write(a, r, lethal(c.x, c.y) ? 1.f : 0.f, 1.f);
    }
  return vm;
}

// What a camera with a 66-degree view (the fan is 100 degrees wide) saw: ground from 1.6 to
// 4 m; with post_ahead, a post 2.5 m dead ahead.
inline VehicleMap wedge_seen_by_the_camera(bool post_ahead) {
  VehicleMap vm;
  for (int a = 0; a < vm.angles(); ++a)
    for (int r = 0; r < vm.ranges() && vm.range_of(r) < 4.0; ++r) {
      const Vec2 c = vm.centre_of(a, r);
      const bool post = post_ahead && std::hypot(c.x - 2.5, c.y) < 0.1;
      if (vm.range_of(r) >= 1.6 && std::abs(std::atan2(c.y, c.x)) < deg2rad(33))
        vm.write(a, r, post ? 1.f : 0.f, 1.f);
    }
  return vm;
}

}  // namespace nearfar::planner_maps
