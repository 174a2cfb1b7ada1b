#include "nav/map/vehicle_map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace nearfar {

VehicleMap::VehicleMap(const VehicleMapParams& params) : p_(params) {
  if (!(p_.fov_deg > 0 && p_.fov_deg <= 360 && p_.range_m > 0 && p_.angle_step_deg > 0 &&
        p_.range_step_m > 0))
    throw std::invalid_argument("vehicle map: fov, range and steps must be > 0 (fov <= 360)");
  na_ = static_cast<int>(std::lround(p_.fov_deg / p_.angle_step_deg));
  nr_ = static_cast<int>(std::lround(p_.range_m / p_.range_step_m));
  half_fov_ = deg2rad(p_.fov_deg) * 0.5;
  astep_ = deg2rad(p_.fov_deg) / na_;
  cost_.assign(static_cast<std::size_t>(na_) * nr_, 0.f);
  conf_.assign(cost_.size(), 0.f);
}

bool VehicleMap::cell_of(double x, double y, int& a, int& r) const {
  const double range = std::hypot(x, y);
  if (range >= p_.range_m) return false;
  const double ang = std::atan2(y, x);
  if (ang < -half_fov_ || ang >= half_fov_) return false;
  a = std::min(na_ - 1, static_cast<int>((ang + half_fov_) / astep_));
  r = std::min(nr_ - 1, static_cast<int>(range / p_.range_step_m));
  return true;
}

Vec2 VehicleMap::centre_of(int a, int r) const {
  const double ang = angle_of(a), range = range_of(r);
  return {range * std::cos(ang), range * std::sin(ang)};
}

void VehicleMap::clear() {
  std::fill(cost_.begin(), cost_.end(), 0.f);
  std::fill(conf_.begin(), conf_.end(), 0.f);
}

void VehicleMap::write(int a, int r, float cost, float confidence) {
  if (a < 0 || a >= na_ || r < 0 || r >= nr_ || !(confidence > 0.f)) return;
  cost = std::clamp(cost, 0.f, 1.f);
  confidence = std::min(confidence, 1.f);
  const std::size_t i = idx(a, r);
  const float c0 = conf_[i];
  cost_[i] = (cost_[i] * c0 + cost * confidence) / (c0 + confidence);
  conf_[i] = std::max(c0, confidence);
}

}  // namespace nearfar
