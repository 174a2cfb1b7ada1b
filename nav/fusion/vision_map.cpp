#include "nav/fusion/vision_map.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "nav/core/geometry.hpp"

namespace nearfar {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

void require(bool ok, const char* name, const std::string& what, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("vision map params: ") + name + " must be " + what +
                                ", got " + std::to_string(got));
}

}  // namespace

ShadowFan::ShadowFan(const GridGeometry& grid, double view_x_m, double view_y_m)
    : g_(grid), vx_(view_x_m), vy_(view_y_m) {
  g_.validate();
  double far = 0.0;
  for (double x : {g_.x_min_m, g_.x_max_m})
    for (double y : {g_.y_min_m, g_.y_max_m}) far = std::max(far, std::hypot(x - vx_, y - vy_));
  const double want = 0.5 * g_.resolution_m / std::max(far, g_.resolution_m);
  const int bins = std::min(1 << 20, static_cast<int>(std::ceil(2.0 * kPi / want)));
  bin_rad_ = 2.0 * kPi / bins;
  from_.assign(static_cast<std::size_t>(bins), kInf);
  to_.assign(static_cast<std::size_t>(bins), -kInf);
}

void ShadowFan::clear() {
  std::fill(from_.begin(), from_.end(), kInf);
  std::fill(to_.begin(), to_.end(), -kInf);
}

int ShadowFan::bin_of(double bearing) const {
  const int n = static_cast<int>(from_.size());
  const int b = static_cast<int>(std::floor((wrap_angle(bearing) + kPi) / bin_rad_));
  return std::clamp(b, 0, n - 1);
}

double ShadowFan::distance(int ix, int iy) const {
  const Vec2 c = g_.centre_of(ix, iy);
  return std::hypot(c.x - vx_, c.y - vy_);
}

void ShadowFan::cast(int ix, int iy, float from_m, float to_m) {
  const Vec2 c = g_.centre_of(ix, iy);
  const double h = 0.5 * g_.resolution_m;
  if (std::fabs(c.x - vx_) <= h && std::fabs(c.y - vy_) <= h) return;
  const double bc = std::atan2(c.y - vy_, c.x - vx_);
  double lo = 0.0, hi = 0.0;
  for (double sx : {-h, h}) {
    for (double sy : {-h, h}) {
      const double b = wrap_angle(std::atan2(c.y + sy - vy_, c.x + sx - vx_) - bc);
      lo = std::min(lo, b);
      hi = std::max(hi, b);
    }
  }
  const int n = static_cast<int>(from_.size());
  const int b1 = bin_of(bc + hi);
  for (int b = bin_of(bc + lo);; b = (b + 1) % n) {
    from_[static_cast<std::size_t>(b)] = std::min(from_[static_cast<std::size_t>(b)], from_m);
    to_[static_cast<std::size_t>(b)] = std::max(to_[static_cast<std::size_t>(b)], to_m);
    if (b == b1) break;
  }
}

bool ShadowFan::shadowed(int ix, int iy) const {
  const Vec2 c = g_.centre_of(ix, iy);
  const double d = std::hypot(c.x - vx_, c.y - vy_);
  const std::size_t b = static_cast<std::size_t>(bin_of(std::atan2(c.y - vy_, c.x - vx_)));
  return from_[b] < d && d < to_[b];
}

VisionMapParams vision_params_for(VisionMapParams v, const StereoCalibration& c) {
  v.camera_x_m = c.mount_x_m;
  v.camera_y_m = c.mount_y_m;
  v.camera_height_m = c.camera_height_m;
  v.camera_pitch_deg = c.camera_pitch_deg;
  v.hfov_deg = hfov_deg(c);
  v.vfov_deg = vfov_deg(c);
  return v;
}

void validate(const VisionMapParams& p) {
  require(p.ground_band_m > 0, "ground_band_m", "> 0", p.ground_band_m);
  require(p.min_obstacle_height_m >= p.ground_band_m, "min_obstacle_height_m",
          ">= ground_band_m (" + std::to_string(p.ground_band_m) + ")", p.min_obstacle_height_m);
  require(p.robot_height_m > p.min_obstacle_height_m, "robot_height_m",
          "> min_obstacle_height_m (" + std::to_string(p.min_obstacle_height_m) + ")",
          p.robot_height_m);
  require(p.range_m > 0 && std::isfinite(p.range_m), "range_m", "finite and > 0", p.range_m);
  require(p.beta_min_per_m3 > 0, "beta_min_per_m3", "> 0", p.beta_min_per_m3);
  require(p.beta_max_per_m3 > p.beta_min_per_m3, "beta_max_per_m3",
          "> beta_min_per_m3 (" + std::to_string(p.beta_min_per_m3) + ")", p.beta_max_per_m3);
  require(std::isfinite(p.camera_x_m), "camera_x_m", "finite", p.camera_x_m);
  require(std::isfinite(p.camera_y_m), "camera_y_m", "finite", p.camera_y_m);
  require(std::isfinite(p.camera_yaw_deg), "camera_yaw_deg", "finite", p.camera_yaw_deg);
  require(p.hfov_deg > 0 && p.hfov_deg <= 360, "hfov_deg", "in (0, 360]", p.hfov_deg);
  require(p.vfov_deg > 0 && p.vfov_deg < 180, "vfov_deg", "in (0, 180)", p.vfov_deg);
  require(p.camera_height_m > 0 && std::isfinite(p.camera_height_m), "camera_height_m",
          "finite and > 0", p.camera_height_m);
  require(p.camera_pitch_deg > -90 && p.camera_pitch_deg < 90, "camera_pitch_deg", "in (-90, 90)",
          p.camera_pitch_deg);
}

VisionMap::VisionMap(const GridGeometry& grid, const VisionMapParams& params)
    : p_(params), grid_(grid) {
  validate(p_);
  const GridGeometry& g = grid_.geometry();
  int cix = 0, ciy = 0;
  if (!g.cell_of(p_.camera_x_m, p_.camera_y_m, cix, ciy))
    throw std::invalid_argument("vision map params: camera_x_m, camera_y_m must lie in the grid");
  shadows_ = ShadowFan(g, p_.camera_x_m, p_.camera_y_m);
  // The bottom image row's depression below the horizon.
  near_m_ = ground_line_m(p_.camera_height_m, deg2rad(p_.camera_pitch_deg + 0.5 * p_.vfov_deg));
  const int cols = grid_.cols(), rows = grid_.rows();
  const std::size_t cells = static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows);
  visible_.assign(cells, 0);
  front_.assign(cells, -1);
  std::vector<double> dist(cells, 0.0);
  const double yaw = deg2rad(p_.camera_yaw_deg), half_fov = 0.5 * deg2rad(p_.hfov_deg);
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  for (int ix = 0; ix < cols; ++ix) {
    for (int iy = 0; iy < rows; ++iy) {
      const std::size_t i = index(ix, iy);
      const Vec2 c = g.centre_of(ix, iy);
      const double dx = c.x - p_.camera_x_m, dy = c.y - p_.camera_y_m;
      const double d = std::hypot(dx, dy);
      dist[i] = d;
      const double bearing = wrap_angle(std::atan2(dy, dx) - yaw);
      visible_[i] =
          std::fabs(bearing) <= half_fov + 1e-9 && d <= p_.range_m && dx * cy + dy * sy >= near_m_;
      if (d <= 0.0) continue;
      // One cell size back towards the camera: offsets floor(0.5 + u) in {-1, 0, 1}.
      const int fx = ix + static_cast<int>(std::floor(0.5 - dx / d));
      const int fy = iy + static_cast<int>(std::floor(0.5 - dy / d));
      if (fx < 0 || fy < 0 || fx >= cols || fy >= rows) continue;
      const Vec2 f = g.centre_of(fx, fy);
      if (std::hypot(f.x - p_.camera_x_m, f.y - p_.camera_y_m) < d)
        front_[i] = static_cast<std::int32_t>(index(fx, fy));
    }
  }
  order_.resize(cells);
  std::iota(order_.begin(), order_.end(), 0);
  std::stable_sort(order_.begin(), order_.end(), [&](std::int32_t a, std::int32_t b) {
    return dist[static_cast<std::size_t>(a)] < dist[static_cast<std::size_t>(b)];
  });
  count_.assign(cells, 0);
  range_sum_.assign(cells, 0.0);
  top_.assign(cells, -kInf);
}

void VisionMap::build(const PointCloud& cloud, const GroundPlane& ground) {
  std::fill(count_.begin(), count_.end(), 0);
  std::fill(range_sum_.begin(), range_sum_.end(), 0.0);
  std::fill(top_.begin(), top_.end(), -kInf);
  const bool plane = p_.ground == GroundSource::plane && ground.valid;
  // h = n . p + o, the plane's or z = 0's.
  const double nx = plane ? ground.normal.x() : 0.0, ny = plane ? ground.normal.y() : 0.0,
               nz = plane ? ground.normal.z() : 1.0, o = plane ? ground.offset_m : 0.0;
  const double r2 = p_.range_m * p_.range_m, hc = p_.camera_height_m;
  const GridGeometry& g = grid_.geometry();
  for (const CloudPoint& c : cloud) {
    const double x = c.x, y = c.y, z = c.z;
    const double dx = x - p_.camera_x_m, dy = y - p_.camera_y_m;
    if (!(dx * dx + dy * dy <= r2)) continue;  // (c); also drops NaN
    const double h = nx * x + ny * y + nz * z + o;
    if (!std::isfinite(h) || std::fabs(h) <= p_.ground_band_m) continue;  // (a)
    if (h > p_.ground_band_m && h < p_.min_obstacle_height_m) continue;   // (d)
    int ix = 0, iy = 0;
    if (!g.cell_of(x, y, ix, iy)) continue;
    const std::size_t i = index(ix, iy);
    // Shadows come from anything below the camera, counted or not.
    if (h < hc) top_[i] = std::max(top_[i], static_cast<float>(h));
    if (h > p_.robot_height_m) continue;  // (b)
    ++count_[i];
    range_sum_[i] += std::hypot(x, y);
  }

  grid_.reset();
  shadows_.clear();
  const int rows = grid_.rows();
  const double volume = g.resolution_m * g.resolution_m * p_.robot_height_m;
  for (const std::int32_t k : order_) {
    const std::size_t i = static_cast<std::size_t>(k);
    const int ix = k / rows, iy = k % rows;
    const double sigma = count_[i] / volume;
    Occupancy flag = Occupancy::unoccupied;
    if (sigma > p_.beta_max_per_m3) {
      flag = Occupancy::occupied;
    } else if (!visible_[i]) {
      flag = Occupancy::unidentified;
    } else if (sigma >= p_.beta_min_per_m3) {
      const std::int32_t f = front_[i];
      flag = f < 0 ? Occupancy::unidentified : grid_.at(f / rows, f % rows).flag;
    }
    if (flag == Occupancy::unoccupied && shadows_.shadowed(ix, iy)) flag = Occupancy::unidentified;
    GridCell& cell = grid_.at(ix, iy);
    cell.flag = flag;
    if (flag != Occupancy::occupied) continue;
    cell.range_m = static_cast<float>(range_sum_[i] / count_[i]);
    const float t = top_[i];
    if (!(t > -kInf)) continue;
    const double d = shadows_.distance(ix, iy);
    const double end = t >= hc ? std::numeric_limits<double>::infinity() : d * hc / (hc - t);
    if (end > d) shadows_.cast(ix, iy, static_cast<float>(d), static_cast<float>(end));
  }
}

}  // namespace nearfar
