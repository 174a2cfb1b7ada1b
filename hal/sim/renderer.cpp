#include "hal/sim/renderer.hpp"

#include <algorithm>
#include <cmath>

#include "hal/sim/texture.hpp"

namespace nearfar::sim {
namespace {

constexpr float kHazeDistance = 220.f;  // metres: aerial perspective towards the horizon colour
constexpr int kGammaSize = 4096;
constexpr float kGammaMax = 1.5f;  // linear values above this saturate

std::uint64_t splitmix(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

float bounding_radius(const Primitive& p) {
  switch (p.shape) {
    case Shape::box:
      return norm(p.h);
    case Shape::cylinder:
      return std::sqrt(p.h.x * p.h.x + p.h.z * p.h.z);
    case Shape::ellipsoid:
    case Shape::bush:
      return std::max({p.h.x, p.h.y, p.h.z});
  }
  return norm(p.h);
}

}  // namespace

StereoCalibration CameraParams::calibration() const {
  StereoCalibration c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = 0.5 * width / std::tan(deg2rad(hfov_deg) * 0.5);
  c.cx = 0.5 * (width - 1);
  c.cy = 0.5 * (height - 1);
  c.baseline_m = baseline_m;
  c.mount_x_m = mount_x_m;
  c.mount_y_m = mount_y_m + 0.5 * baseline_m;
  c.camera_height_m = height_m;
  c.camera_pitch_deg = pitch_deg;
  return c;
}

StereoRenderer::StereoRenderer(const World& world, const CameraParams& params)
    : world_(world), params_(params), calib_(params.calibration()), index_(world, 4.0) {
  const float az = static_cast<float>(deg2rad(world.lighting.sun_azimuth_deg));
  const float el = static_cast<float>(deg2rad(world.lighting.sun_elevation_deg));
  sun_dir_ = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
  const int w = calib_.width, h = calib_.height;
  ray_a_.resize(static_cast<std::size_t>(w));
  ray_b_.resize(static_cast<std::size_t>(h));
  for (int u = 0; u < w; ++u) ray_a_[u] = static_cast<float>((u - calib_.cx) / calib_.fx);
  for (int v = 0; v < h; ++v) ray_b_[v] = static_cast<float>((v - calib_.cy) / calib_.fy);
  tiles_x_ = (w + kTile - 1) / kTile;
  tiles_y_ = (h + kTile - 1) / kTile;
  tile_prims_.assign(static_cast<std::size_t>(tiles_x_) * tiles_y_, {});
  // A fixed table of normal deviates (Box-Muller on our own generator): identical on every
  // standard library, so a seed gives the same frames everywhere.
  gauss_.resize(1 << 16);
  std::uint64_t s = 0x1234abcdull;
  for (std::size_t i = 0; i < gauss_.size(); i += 2) {
    const double u1 = (static_cast<double>(splitmix(s) >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = static_cast<double>(splitmix(s) >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    gauss_[i] = static_cast<float>(r * std::cos(2 * kPi * u2));
    gauss_[i + 1] = static_cast<float>(r * std::sin(2 * kPi * u2));
  }
  gamma_.resize(kGammaSize);
  for (int i = 0; i < kGammaSize; ++i) {
    const double lin = std::min(1.0, i * (static_cast<double>(kGammaMax) / (kGammaSize - 1)));
    gamma_[i] = static_cast<std::uint8_t>(std::lround(255.0 * std::pow(lin, 1.0 / 2.2)));
  }
}

CameraPose StereoRenderer::camera_pose(const Pose2& robot) const {
  const HeightField& tf = world_.terrain;
  const float cy = static_cast<float>(std::cos(robot.yaw)),
              sy = static_cast<float>(std::sin(robot.yaw));
  const Vec2 g = tf.gradient(robot.x, robot.y);
  // Chassis axes following the ground: forward and left along the slope, up their cross.
  const V3 fwd = normalized({cy, sy, static_cast<float>(g.x * cy + g.y * sy)});
  const V3 left0 = normalized({-sy, cy, static_cast<float>(-g.x * sy + g.y * cy)});
  const V3 up = normalized(cross(fwd, left0));
  const V3 left = cross(up, fwd);
  const V3 base{static_cast<float>(robot.x), static_cast<float>(robot.y),
                tf.height(robot.x, robot.y)};
  const float pitch = static_cast<float>(deg2rad(calib_.camera_pitch_deg));
  CameraPose cam;
  cam.origin = base + fwd * static_cast<float>(calib_.mount_x_m) +
               left * static_cast<float>(calib_.mount_y_m) +
               up * static_cast<float>(calib_.camera_height_m);
  cam.z = fwd * std::cos(pitch) - up * std::sin(pitch);
  cam.x = left * -1.f;
  cam.y = cross(cam.z, cam.x);
  return cam;
}

void StereoRenderer::render(const Pose2& robot, cv::Mat& left, cv::Mat& right, cv::Mat* depth_mm,
                            float gain_left, float gain_right, float noise_sigma,
                            std::uint64_t noise_seed) {
  const CameraPose cam = camera_pose(robot);
  render_view(cam, left, depth_mm, gain_left, noise_sigma, noise_seed);
  render_view(right_of(cam), right, nullptr, gain_right, noise_sigma, right_noise_seed(noise_seed));
}

CameraPose StereoRenderer::right_of(const CameraPose& left) const {
  CameraPose cam = left;
  cam.origin = cam.origin + cam.x * static_cast<float>(calib_.baseline_m);
  return cam;
}

void StereoRenderer::bin_primitives(const CameraPose& cam) {
  for (auto& t : tile_prims_) t.clear();
  near_.clear();
  const double r = params_.max_range_m;
  index_.query(cam.origin.x - r, cam.origin.y - r, cam.origin.x + r, cam.origin.y + r, near_);
  // Nearest first in every tile: the first hit shortens the ray for all the others (and cuts a
  // hidden bush's voxel walk short).
  std::sort(near_.begin(), near_.end(), [&](int a, int b) {
    const V3 da = world_.primitives[static_cast<std::size_t>(a)].c - cam.origin;
    const V3 db = world_.primitives[static_cast<std::size_t>(b)].c - cam.origin;
    return dot(da, da) < dot(db, db);
  });
  const float fx = static_cast<float>(calib_.fx), fy = static_cast<float>(calib_.fy);
  const float cx = static_cast<float>(calib_.cx), cyy = static_cast<float>(calib_.cy);
  const int w = calib_.width, h = calib_.height;
  for (int i : near_) {
    const Primitive& p = world_.primitives[static_cast<std::size_t>(i)];
    const V3 q = p.c - cam.origin;
    const float zc = dot(q, cam.z);
    const float rad = bounding_radius(p);
    if (zc + rad < 0.01f || zc - rad > static_cast<float>(r)) continue;
    int u0 = 0, u1 = w - 1, v0 = 0, v1 = h - 1;
    // Image box of the primitive's axis-aligned bounding box: much tighter than its bounding
    // sphere for tall thin things (trunks, legs), which matters because every pixel of a tile
    // tests every primitive binned to it.
    const V3 e = p.shape == Shape::box
                     ? V3{std::fabs(p.cos_yaw) * p.h.x + std::fabs(p.sin_yaw) * p.h.y,
                          std::fabs(p.sin_yaw) * p.h.x + std::fabs(p.cos_yaw) * p.h.y, p.h.z}
                     : p.h;
    // Corners in camera coordinates; the box is clipped by the near plane, so that something
    // beside or behind the camera costs only the tiles it can really cover.
    constexpr float kNear = 0.05f;
    V3 cc[8];
    for (int k = 0; k < 8; ++k) {
      const V3 corner = q + V3{(k & 1) ? e.x : -e.x, (k & 2) ? e.y : -e.y, (k & 4) ? e.z : -e.z};
      cc[k] = {dot(corner, cam.x), dot(corner, cam.y), dot(corner, cam.z)};
    }
    float ua = INFINITY, ub = -INFINITY, va = INFINITY, vb = -INFINITY;
    auto add = [&](V3 c) {
      const float iz = 1.f / c.z;
      ua = std::min(ua, c.x * iz);
      ub = std::max(ub, c.x * iz);
      va = std::min(va, c.y * iz);
      vb = std::max(vb, c.y * iz);
    };
    for (int k = 0; k < 8; ++k) {
      if (cc[k].z >= kNear) add(cc[k]);
      for (int bit = 1; bit < 8; bit <<= 1) {
        if (k & bit) continue;
        const V3 a = cc[k], b = cc[k | bit];
        if ((a.z >= kNear) == (b.z >= kNear)) continue;
        add(a + (b - a) * ((kNear - a.z) / (b.z - a.z)));  // where the edge crosses the plane
      }
    }
    if (!(ua <= ub)) continue;  // wholly behind the near plane
    u0 = static_cast<int>(std::floor(cx + fx * std::max(ua, -1e4f))) - 1;
    u1 = static_cast<int>(std::ceil(cx + fx * std::min(ub, 1e4f))) + 1;
    v0 = static_cast<int>(std::floor(cyy + fy * std::max(va, -1e4f))) - 1;
    v1 = static_cast<int>(std::ceil(cyy + fy * std::min(vb, 1e4f))) + 1;
    if (u1 < 0 || v1 < 0 || u0 >= w || v0 >= h) continue;
    u0 = std::max(u0, 0);
    v0 = std::max(v0, 0);
    u1 = std::min(u1, w - 1);
    v1 = std::min(v1, h - 1);
    for (int ty = v0 / kTile; ty <= v1 / kTile; ++ty)
      for (int tx = u0 / kTile; tx <= u1 / kTile; ++tx)
        tile_prims_[static_cast<std::size_t>(ty) * tiles_x_ + tx].push_back(i);
  }
}

V3 StereoRenderer::sky(V3 d) const {
  const float k = std::clamp(d.z * 2.5f, 0.f, 1.f);
  const Lighting& L = world_.lighting;
  return L.sky_horizon + (L.sky_zenith - L.sky_horizon) * k;
}

V3 StereoRenderer::shade(const Hit& hit, float pixel_angle) const {
  const Material& m = world_.materials[hit.material];
  // Footprint of one pixel on the surface, across the image rows: the two views sample the same
  // surface shifted along the baseline (along the rows), so detail finer than this would differ
  // between them. Foreshortening down the columns is left alone: it is the same in both views.
  const float footprint = hit.t * pixel_angle;
  const V3 albedo = material_albedo(m, hit.p, hit.n, footprint, hit.primitive < 0);
  const Lighting& L = world_.lighting;
  const float lambert = std::max(0.f, dot(hit.n, sun_dir_));
  // Ambient light reaches upward-facing surfaces more than vertical ones (sky dome).
  const float light = L.ambient * (0.75f + 0.25f * hit.n.z) + L.sun * lambert;
  V3 c = albedo * light;
  const float haze = 1.f - std::exp(-hit.t / kHazeDistance);
  return c + (L.sky_horizon - c) * haze;
}

void StereoRenderer::render_view(const CameraPose& cam, cv::Mat& bgr, cv::Mat* depth_mm, float gain,
                                 float noise_sigma, std::uint64_t noise_seed) {
  const int w = calib_.width, h = calib_.height;
  bgr.create(h, w, CV_8UC3);
  if (depth_mm) depth_mm->create(h, w, CV_16UC1);
  bin_primitives(cam);
  const float t_max = static_cast<float>(params_.max_range_m);
  const float pixel_angle = static_cast<float>(1.0 / calib_.fx);
  const float exposure = world_.lighting.exposure * gain;
  const float gscale = (kGammaSize - 1) / kGammaMax;
  std::uint64_t ns = noise_seed;
  const std::size_t gmask = gauss_.size() - 1;
  std::size_t gi = static_cast<std::size_t>(splitmix(ns)) & gmask;
  const std::size_t gstride = (static_cast<std::size_t>(splitmix(ns)) | 1u) & gmask;
  const float noise_lin = noise_sigma / 255.f;
  for (int ty = 0; ty < tiles_y_; ++ty) {
    for (int tx = 0; tx < tiles_x_; ++tx) {
      const std::vector<int>& prims = tile_prims_[static_cast<std::size_t>(ty) * tiles_x_ + tx];
      const int v_end = std::min(h, (ty + 1) * kTile), u_end = std::min(w, (tx + 1) * kTile);
      for (int v = ty * kTile; v < v_end; ++v) {
        std::uint8_t* row = bgr.ptr<std::uint8_t>(v);
        std::uint16_t* drow = depth_mm ? depth_mm->ptr<std::uint16_t>(v) : nullptr;
        const V3 base = cam.z + cam.y * ray_b_[v];
        for (int u = tx * kTile; u < u_end; ++u) {
          const V3 dir_unnorm = base + cam.x * ray_a_[u];
          const float inv_len = 1.f / norm(dir_unnorm);
          const Ray ray{cam.origin, dir_unnorm * inv_len};
          Hit hit;
          float limit = t_max;
          bool any = false;
          if (intersect_terrain(world_.terrain, ray, limit, hit)) {
            hit.material = world_.ground.at(hit.p.x, hit.p.y);
            limit = hit.t;
            any = true;
          }
          for (int i : prims) {
            if (intersect(world_.primitives[static_cast<std::size_t>(i)], ray, 1e-3f, limit, hit)) {
              hit.primitive = i;
              limit = hit.t;
              any = true;
            }
          }
          const V3 c = any ? shade(hit, pixel_angle) : sky(ray.d);
          // Sensor: exposure, then additive noise, then the camera's gamma curve.
          const float n = noise_lin * gauss_[gi];
          gi = (gi + gstride) & gmask;
          auto encode = [&](float lin) {
            const float x = std::clamp((lin * exposure + n) * gscale, 0.f, gscale * kGammaMax);
            if (!(x >= 0.f)) return gamma_[0];  // NaN: never index with it
            return gamma_[static_cast<std::size_t>(x)];
          };
          std::uint8_t* px = row + 3 * u;
          px[0] = encode(c.z);
          px[1] = encode(c.y);
          px[2] = encode(c.x);
          if (drow) {
            // Depth along the optical axis: t * cos(angle to the axis) = t / |unnormalised dir|.
            // Beyond 65.535 m a 16-bit millimetre value cannot hold it: 0, like the sky.
            const float z_mm = any ? hit.t * inv_len * 1000.f + 0.5f : 0.f;
            drow[u] = z_mm < 65535.f ? static_cast<std::uint16_t>(z_mm) : 0;
          }
        }
      }
    }
  }
}

}  // namespace nearfar::sim
