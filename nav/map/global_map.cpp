#include "nav/map/global_map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {

GlobalMap::GlobalMap(const GlobalMapParams& params) : p_(params) {
  if (!(p_.resolution_m > 0) || p_.width <= 0 || p_.height <= 0)
    throw std::invalid_argument("global map: resolution_m, width and height must be > 0 (got " +
                                std::to_string(p_.resolution_m) + ", " + std::to_string(p_.width) +
                                ", " + std::to_string(p_.height) + ")");
  if (!std::isfinite(p_.origin_x) || !std::isfinite(p_.origin_y))
    throw std::invalid_argument("global map: origin must be finite");
  if (!(p_.alpha > 0.f && p_.alpha <= 1.f) ||
      !(p_.confidence_decay >= 0.f && p_.confidence_decay <= 1.f) ||
      !(p_.clear_rate > 0.f && p_.clear_rate <= 1.f))
    throw std::invalid_argument(
        "global map: alpha and clear_rate must be in (0, 1], confidence_decay in [0, 1]");
  inv_res_ = 1.0 / p_.resolution_m;
  const std::size_t n = static_cast<std::size_t>(p_.width) * p_.height;
  cost_.assign(n, 0.f);
  conf_.assign(n, 0.f);
  far_cost_.assign(n, 0.f);
  far_conf_.assign(n, 0.f);
  obs_cost_.assign(n, 0.f);
  obs_conf_.assign(n, 0.f);
  frame_.assign(n, 0u);
  pinned_.assign(n, 0);
}

bool GlobalMap::cell_of(double x, double y, int& ix, int& iy) const {
  const double fx = std::floor((x - p_.origin_x) * inv_res_);
  const double fy = std::floor((y - p_.origin_y) * inv_res_);
  // Compared as doubles first: a far-away point must not overflow the int conversion.
  if (!(fx >= 0 && fy >= 0 && fx < p_.width && fy < p_.height)) return false;
  ix = static_cast<int>(fx);
  iy = static_cast<int>(fy);
  return true;
}

void GlobalMap::clear() {
  std::fill(cost_.begin(), cost_.end(), 0.f);
  std::fill(conf_.begin(), conf_.end(), 0.f);
  std::fill(far_cost_.begin(), far_cost_.end(), 0.f);
  std::fill(far_conf_.begin(), far_conf_.end(), 0.f);
  std::fill(pinned_.begin(), pinned_.end(), std::uint8_t{0});
}

bool GlobalMap::shown(int ix, int iy, float& cost, float& confidence) const {
  const std::size_t i = idx(ix, iy);
  if (conf_[i] > 0.f) {
    cost = cost_[i];
    confidence = conf_[i];
    return true;
  }
  if (far_conf_[i] > 0.f) {
    cost = far_cost_[i];
    confidence = far_conf_[i];
    return true;
  }
  return false;
}

void GlobalMap::pin_obstacle(int ix, int iy) {
  if (!contains(ix, iy)) return;
  set_cell(ix, iy, 1.f, 1.f);
  pinned_[idx(ix, iy)] = 1;
}

bool GlobalMap::obstacle_within(Vec2 centre, double radius_m, float min_cost,
                                float min_confidence) const {
  const double half = 0.5 * p_.resolution_m;
  const int ix0 = static_cast<int>(std::floor((centre.x - radius_m - p_.origin_x) * inv_res_));
  const int iy0 = static_cast<int>(std::floor((centre.y - radius_m - p_.origin_y) * inv_res_));
  const int ix1 = static_cast<int>(std::floor((centre.x + radius_m - p_.origin_x) * inv_res_));
  const int iy1 = static_cast<int>(std::floor((centre.y + radius_m - p_.origin_y) * inv_res_));
  for (int iy = std::max(0, iy0); iy <= std::min(p_.height - 1, iy1); ++iy) {
    for (int ix = std::max(0, ix0); ix <= std::min(p_.width - 1, ix1); ++ix) {
      const std::size_t i = idx(ix, iy);
      if (cost_[i] < min_cost || conf_[i] < min_confidence || !(conf_[i] > 0.f)) continue;
      // The nearest point of the cell's square to the centre.
      const Vec2 c = centre_of(ix, iy);
      const double dx = std::max(0.0, std::abs(centre.x - c.x) - half);
      const double dy = std::max(0.0, std::abs(centre.y - c.y) - half);
      if (dx * dx + dy * dy <= radius_m * radius_m) return true;
    }
  }
  return false;
}

void GlobalMap::set_cell(int ix, int iy, float cost, float confidence, MapLayer layer) {
  if (!contains(ix, iy)) return;
  costs(layer)[idx(ix, iy)] = std::clamp(cost, 0.f, 1.f);
  confidences(layer)[idx(ix, iy)] = std::clamp(confidence, 0.f, 1.f);
}

void GlobalMap::splat(double x, double y, float cost, float conf) {
  int ix, iy;
  if (!cell_of(x, y, ix, iy)) return;
  const std::size_t i = idx(ix, iy);
  if (frame_[i] != frame_id_) {
    frame_[i] = frame_id_;
    obs_cost_[i] = cost;
    obs_conf_[i] = conf;
    min_ix_ = std::min(min_ix_, ix);
    max_ix_ = std::max(max_ix_, ix);
    min_iy_ = std::min(min_iy_, iy);
    max_iy_ = std::max(max_iy_, iy);
  } else if (cost > obs_cost_[i] || (cost == obs_cost_[i] && conf > obs_conf_[i])) {
    obs_cost_[i] = cost;
    obs_conf_[i] = conf;
  }
}

void GlobalMap::write(const VehicleMap& vm, const Pose2& pose, MapLayer layer) {
  if (++frame_id_ == 0) {  // wrapped (after 2^32 frames): stale stamps could alias
    std::fill(frame_.begin(), frame_.end(), 0u);
    frame_id_ = 1;
  }
  stamp_ns_ = vm.stamp_ns;
  min_ix_ = p_.width;
  min_iy_ = p_.height;
  max_ix_ = -1;
  max_iy_ = -1;

  const double rstep = vm.params().range_step_m;
  const double astep = deg2rad(vm.params().angle_step_deg);
  const double spacing = 0.5 * p_.resolution_m;
  const int nr_sub = std::max(1, static_cast<int>(std::ceil(rstep / spacing)));
  // World-frame directions of the current bin's sub-angles, recomputed only when the number of
  // sub-angles changes along the bin (a few times out to 40 m), not per cell.
  constexpr int kMaxSub = 64;
  double dir_x[kMaxSub], dir_y[kMaxSub];
  for (int a = 0; a < vm.angles(); ++a) {
    const double a0 = pose.yaw + vm.angle_of(a) - 0.5 * astep;
    int na_cached = 0;
    for (int r = 0; r < vm.ranges(); ++r) {
      const float conf = vm.confidence(a, r);
      if (!(conf > 0.f)) continue;
      const float cost = vm.cost(a, r);
      const double r0 = vm.range_of(r) - 0.5 * rstep;
      // Enough samples along the arc that neighbours are <= spacing apart at its outer edge
      // (capped: a bin wider than 64 half world cells would leave gaps).
      const double arc = (r0 + rstep) * astep;
      const int na_sub = std::clamp(static_cast<int>(std::ceil(arc / spacing)), 1, kMaxSub);
      if (na_sub != na_cached) {
        for (int i = 0; i < na_sub; ++i) {
          const double ang = a0 + (i + 0.5) * astep / na_sub;
          dir_x[i] = std::cos(ang);
          dir_y[i] = std::sin(ang);
        }
        na_cached = na_sub;
      }
      for (int i = 0; i < na_sub; ++i)
        for (int j = 0; j < nr_sub; ++j) {
          const double range = r0 + (j + 0.5) * rstep / nr_sub;
          splat(pose.x + range * dir_x[i], pose.y + range * dir_y[i], cost, conf);
        }
    }
  }

  // Merge pass over the update bounds.
  const bool near = layer == MapLayer::kNear;
  std::vector<float>& cost = costs(layer);
  std::vector<float>& conf = confidences(layer);
  const float decay = p_.confidence_decay, alpha = p_.alpha, clear = near ? p_.clear_rate : 1.f;
  for (int iy = min_iy_; iy <= max_iy_; ++iy) {
    for (int ix = min_ix_; ix <= max_ix_; ++ix) {
      const std::size_t i = idx(ix, iy);
      if (frame_[i] != frame_id_ || (near && pinned_[i])) continue;
      const float nc = obs_cost_[i], nconf = obs_conf_[i];
      if (conf[i] > 0.f) {
        // Obstacles are sticky: evidence that clears a cell counts clear_rate as much as evidence
        // that fills it, so a wall seen through the holes of a bush stays a wall.
        const float w = std::min(1.f, alpha * nconf * (nc < cost[i] ? clear : 1.f));
        cost[i] += w * (nc - cost[i]);
        conf[i] = std::max(conf[i] * decay, nconf);
      } else {
        cost[i] = nc;
        conf[i] = nconf;
      }
    }
  }
}

}  // namespace nearfar
