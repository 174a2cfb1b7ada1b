#include "hal/sim/raycast.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace nearfar::sim {
namespace {

// Local frame of a primitive rotated by yaw about z.
inline V3 to_local(const Primitive& p, V3 v) {
  return {p.cos_yaw * v.x + p.sin_yaw * v.y, -p.sin_yaw * v.x + p.cos_yaw * v.y, v.z};
}
inline V3 from_local(const Primitive& p, V3 v) {
  return {p.cos_yaw * v.x - p.sin_yaw * v.y, p.sin_yaw * v.x + p.cos_yaw * v.y, v.z};
}

inline void finish(const Primitive& prim, const Ray& ray, float t, V3 n, Hit& hit) {
  hit.t = t;
  hit.p = ray.o + ray.d * t;
  hit.n = dot(n, ray.d) > 0.f ? n * -1.f : n;
  hit.material = prim.material;
}

// Slab test in the box's frame; returns the entry interval [t0, t1] and the entry axis.
bool slab(V3 o, V3 d, V3 h, float& t0, float& t1, int& axis, float& sign) {
  t0 = -INFINITY;
  t1 = INFINITY;
  axis = 0;
  sign = 1.f;
  const float oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z}, hh[3] = {h.x, h.y, h.z};
  for (int a = 0; a < 3; ++a) {
    if (std::fabs(dd[a]) < 1e-12f) {
      if (oo[a] < -hh[a] || oo[a] > hh[a]) return false;
      continue;
    }
    const float inv = 1.f / dd[a];
    float ta = (-hh[a] - oo[a]) * inv, tb = (hh[a] - oo[a]) * inv;
    float s = -1.f;
    if (ta > tb) {
      std::swap(ta, tb);
      s = 1.f;
    }
    if (ta > t0) {
      t0 = ta;
      axis = a;
      sign = s;
    }
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

bool hit_box(const Primitive& p, const Ray& ray, float t_min, float t_max, Hit& hit) {
  const V3 o = to_local(p, ray.o - p.c), d = to_local(p, ray.d);
  float t0, t1, sign;
  int axis;
  if (!slab(o, d, p.h, t0, t1, axis, sign) || t0 <= t_min || t0 >= t_max) return false;
  V3 n{};
  (axis == 0 ? n.x : axis == 1 ? n.y : n.z) = sign;
  finish(p, ray, t0, from_local(p, n), hit);
  return true;
}

bool hit_cylinder(const Primitive& p, const Ray& ray, float t_min, float t_max, Hit& hit) {
  const V3 o = ray.o - p.c;
  const float r = p.h.x;
  // Side: |(o + t d)_xy| = r.
  const float a = ray.d.x * ray.d.x + ray.d.y * ray.d.y;
  const float b = o.x * ray.d.x + o.y * ray.d.y;
  const float c = o.x * o.x + o.y * o.y - r * r;
  float best = t_max;
  V3 n{};
  if (a > 1e-12f) {
    const float disc = b * b - a * c;
    if (disc >= 0.f) {
      const float t = (-b - std::sqrt(disc)) / a;
      const float z = o.z + t * ray.d.z;
      if (t > t_min && t < best && std::fabs(z) <= p.h.z) {
        best = t;
        n = {(o.x + t * ray.d.x) / r, (o.y + t * ray.d.y) / r, 0.f};
      }
    }
  }
  // Caps.
  if (std::fabs(ray.d.z) > 1e-12f) {
    for (float zc : {p.h.z, -p.h.z}) {
      const float t = (zc - o.z) / ray.d.z;
      if (t <= t_min || t >= best) continue;
      const float x = o.x + t * ray.d.x, y = o.y + t * ray.d.y;
      if (x * x + y * y <= r * r) {
        best = t;
        n = {0.f, 0.f, zc > 0.f ? 1.f : -1.f};
      }
    }
  }
  if (best >= t_max) return false;
  finish(p, ray, best, n, hit);
  return true;
}

// Ray against the ellipsoid with radii h: interval [t0, t1] in world units.
bool ellipsoid_interval(const Primitive& p, const Ray& ray, float& t0, float& t1) {
  const V3 o = ray.o - p.c;
  const V3 os{o.x / p.h.x, o.y / p.h.y, o.z / p.h.z};
  const V3 ds{ray.d.x / p.h.x, ray.d.y / p.h.y, ray.d.z / p.h.z};
  const float a = dot(ds, ds), b = dot(os, ds), c = dot(os, os) - 1.f;
  const float disc = b * b - a * c;
  if (disc < 0.f) return false;
  const float s = std::sqrt(disc);
  t0 = (-b - s) / a;
  t1 = (-b + s) / a;
  return true;
}

bool hit_ellipsoid(const Primitive& p, const Ray& ray, float t_min, float t_max, Hit& hit) {
  float t0, t1;
  if (!ellipsoid_interval(p, ray, t0, t1) || t0 <= t_min || t0 >= t_max) return false;
  const V3 q = ray.o + ray.d * t0 - p.c;
  const V3 n = normalized({q.x / (p.h.x * p.h.x), q.y / (p.h.y * p.h.y), q.z / (p.h.z * p.h.z)});
  finish(p, ray, t0, n, hit);
  return true;
}

inline std::uint32_t hash3(std::uint32_t seed, std::int32_t x, std::int32_t y, std::int32_t z) {
  std::uint32_t h = seed ^ 0x9e3779b9u;
  h ^= static_cast<std::uint32_t>(x) * 0x85ebca6bu;
  h = (h << 13) | (h >> 19);
  h ^= static_cast<std::uint32_t>(y) * 0xc2b2ae35u;
  h = (h << 17) | (h >> 15);
  h ^= static_cast<std::uint32_t>(z) * 0x27d4eb2fu;
  h ^= h >> 15;
  h *= 0x2c1b3c6du;
  h ^= h >> 12;
  return h;
}

// A bush is an ellipsoid of leaf voxels, a fraction `density` of them solid. Walking the voxel
// grid (3D DDA) gives exact, view-independent geometry: both cameras and the laser see the
// same leaves and the same holes between them.
bool hit_bush(const Primitive& p, const Ray& ray, float t_min, float t_max, Hit& hit) {
  float t0, t1;
  if (!ellipsoid_interval(p, ray, t0, t1)) return false;
  t0 = std::max(t0, t_min);
  t1 = std::min(t1, t_max);
  if (t0 >= t1) return false;
  const float s = p.leaf;
  const V3 start = ray.o + ray.d * t0 - p.c;  // bush-centred
  const float pos[3] = {start.x / s, start.y / s, start.z / s};
  const float dir[3] = {ray.d.x, ray.d.y, ray.d.z};
  int cell[3], step[3];
  float t_next[3], t_delta[3];
  for (int a = 0; a < 3; ++a) {
    cell[a] = static_cast<int>(std::floor(pos[a]));
    if (dir[a] > 0.f) {
      step[a] = 1;
      t_delta[a] = s / dir[a];
      t_next[a] = t0 + (static_cast<float>(cell[a] + 1) - pos[a]) * s / dir[a];
    } else if (dir[a] < 0.f) {
      step[a] = -1;
      t_delta[a] = -s / dir[a];
      t_next[a] = t0 + (pos[a] - static_cast<float>(cell[a])) * s / -dir[a];
    } else {
      step[a] = 0;
      t_delta[a] = INFINITY;
      t_next[a] = INFINITY;
    }
  }
  const std::uint32_t threshold = static_cast<std::uint32_t>(p.density * 4294967295.0);
  float t = t0;
  int entered = -1;  // axis through which the current voxel was entered; -1 = the start voxel
  const int max_steps = 3 * static_cast<int>((t1 - t0) / s) + 6;
  for (int i = 0; i < max_steps && t < t1; ++i) {
    // A voxel is a leaf if its centre lies inside the ellipsoid and its hash says solid.
    const float cx = (static_cast<float>(cell[0]) + 0.5f) * s / p.h.x;
    const float cy = (static_cast<float>(cell[1]) + 0.5f) * s / p.h.y;
    const float cz = (static_cast<float>(cell[2]) + 0.5f) * s / p.h.z;
    if (cx * cx + cy * cy + cz * cz <= 1.f &&
        hash3(p.seed, cell[0], cell[1], cell[2]) <= threshold && t > t_min) {
      V3 n{};
      if (entered < 0) {
        n = normalized(ray.d * -1.f);
      } else {
        (entered == 0 ? n.x : entered == 1 ? n.y : n.z) = static_cast<float>(-step[entered]);
      }
      finish(p, ray, t, n, hit);
      return true;
    }
    const int a =
        t_next[0] < t_next[1] ? (t_next[0] < t_next[2] ? 0 : 2) : (t_next[1] < t_next[2] ? 1 : 2);
    t = t_next[a];
    t_next[a] += t_delta[a];
    cell[a] += step[a];
    entered = a;
  }
  return false;
}

// Height and slope of the bilinear surface from one grid lookup, in float: the terrain marcher
// needs both at every step, and it runs for most pixels of every frame. Matches
// HeightField::height/gradient (clamped outside the grid, flat beyond it).
struct TerrainSample {
  float z, gx, gy;
};
inline TerrainSample sample(const HeightField& tf, float x, float y) {
  const float inv = static_cast<float>(1.0 / tf.resolution);
  float fx = (x - static_cast<float>(tf.origin_x)) * inv;
  float fy = (y - static_cast<float>(tf.origin_y)) * inv;
  const float hx = static_cast<float>(tf.nx - 1), hy = static_cast<float>(tf.ny - 1);
  bool in_x = true, in_y = true;
  if (!(fx > 0.f && fx < hx)) {
    in_x = false;
    fx = fx >= hx ? hx : 0.f;
  }
  if (!(fy > 0.f && fy < hy)) {
    in_y = false;
    fy = fy >= hy ? hy : 0.f;
  }
  const int ix = std::min(static_cast<int>(fx), tf.nx - 2);
  const int iy = std::min(static_cast<int>(fy), tf.ny - 2);
  const float tx = fx - static_cast<float>(ix), ty = fy - static_cast<float>(iy);
  const float* row = tf.z.data() + static_cast<std::size_t>(iy) * tf.nx + ix;
  const float z00 = row[0], z10 = row[1], z01 = row[tf.nx], z11 = row[tf.nx + 1];
  const float a = z00 + (z10 - z00) * tx, b = z01 + (z11 - z01) * tx;
  TerrainSample r{a + (b - a) * ty, 0.f, 0.f};
  if (in_x) r.gx = ((z10 - z00) * (1.f - ty) + (z11 - z01) * ty) * inv;
  if (in_y) r.gy = ((z01 - z00) * (1.f - tx) + (z11 - z10) * tx) * inv;
  return r;
}

}  // namespace

void HeightField::update_bounds() {
  if (z.empty()) return;
  const auto [lo, hi] = std::minmax_element(z.begin(), z.end());
  min_z = *lo;
  max_z = *hi;
  float slope = 0.f;
  const float inv = static_cast<float>(1.0 / resolution);
  for (int iy = 0; iy < ny; ++iy) {
    for (int ix = 0; ix < nx; ++ix) {
      const float here = z[static_cast<std::size_t>(iy) * nx + ix];
      if (ix + 1 < nx) slope = std::max(slope, std::fabs(z[iy * nx + ix + 1] - here) * inv);
      if (iy + 1 < ny) slope = std::max(slope, std::fabs(z[(iy + 1) * nx + ix] - here) * inv);
    }
  }
  // A bilinear patch's gradient can reach sqrt(2) times the steepest edge difference.
  max_slope = slope * 1.4143f;
}

bool intersect(const Primitive& prim, const Ray& ray, float t_min, float t_max, Hit& hit) {
  switch (prim.shape) {
    case Shape::box:
      return hit_box(prim, ray, t_min, t_max, hit);
    case Shape::cylinder:
      return hit_cylinder(prim, ray, t_min, t_max, hit);
    case Shape::ellipsoid:
      return hit_ellipsoid(prim, ray, t_min, t_max, hit);
    case Shape::bush:
      return hit_bush(prim, ray, t_min, t_max, hit);
  }
  return false;
}

// Marches the height field with steps that cannot skip the surface given its slope bound
// (|grad| <= max_slope), accelerated by Newton steps on the local slope; an overshoot is caught
// by the sign of the gap and refined by regula falsi.
bool intersect_terrain(const HeightField& terrain, const Ray& ray, float t_max, Hit& hit) {
  if (terrain.nx < 2 || terrain.ny < 2) return false;
  const V3 o = ray.o, d = ray.d;
  const float dxy = std::sqrt(d.x * d.x + d.y * d.y);
  float t = 0.f;
  if (o.z > terrain.max_z) {
    if (d.z >= 0.f) return false;
    t = (o.z - terrain.max_z) / -d.z;
  }
  const float bound = terrain.max_slope * dxy - d.z;  // fastest possible closing rate
  auto gap = [&](float tt) {
    return o.z + tt * d.z - sample(terrain, o.x + tt * d.x, o.y + tt * d.y).z;
  };
  TerrainSample s = sample(terrain, o.x + t * d.x, o.y + t * d.y);
  float g = o.z + t * d.z - s.z;
  if (g <= 0.f) {
    if (t <= 0.f) return false;  // origin under the surface: nothing sensible to see
    g = 0.f;  // entered the height band at or below the surface: the hit is right here
  }
  if (bound <= 1e-7f && g >= 1e-4f) return false;  // never closes in on the surface
  float t_prev = t, g_prev = g;
  for (int i = 0; i < 96 && g >= 1e-4f; ++i) {
    const float safe = g / bound;
    float step = safe;
    const float rate = d.z - (s.gx * d.x + s.gy * d.y);
    if (rate < 0.f) step = std::max(safe, std::min(g / -rate, 8.f * safe + 2.f));
    t_prev = t;
    g_prev = g;
    t += step;
    const float z = o.z + t * d.z;
    // Rising above everything the terrain holds: it can never be reached again.
    if (d.z >= 0.f && z > terrain.max_z) return false;
    s = sample(terrain, o.x + t * d.x, o.y + t * d.y);
    g = z - s.z;
    if (g <= 0.f) break;
    if (t >= t_max) return false;
    if (g < 1e-4f) {
      g_prev = g;
      t_prev = t;
      break;
    }
    if (i == 95) return false;
  }
  // Refine inside [t_prev (above), t (below)].
  float ta = t_prev, ga = g_prev, tb = t, gb = g;
  if (gb < 0.f && ga > 0.f) {
    for (int i = 0; i < 12; ++i) {
      const float tm = ta + (tb - ta) * ga / (ga - gb);
      const float gm = gap(tm);
      if (std::fabs(gm) < 1e-4f) {
        ta = tb = tm;
        break;
      }
      if (gm > 0.f) {
        ta = tm;
        ga = gm;
      } else {
        tb = tm;
        gb = gm;
      }
    }
    t = 0.5f * (ta + tb);
  } else {
    t = gb <= 0.f ? tb : ta;  // landed exactly on the surface, or converged from above
  }
  if (t >= t_max) return false;
  hit.t = t;
  hit.p = o + d * t;
  const Vec2 gr = terrain.gradient(hit.p.x, hit.p.y);
  hit.n = normalized({static_cast<float>(-gr.x), static_cast<float>(-gr.y), 1.f});
  hit.primitive = -1;
  hit.material = 0;  // the caller looks the ground material up from World::ground
  return true;
}

PrimitiveIndex::PrimitiveIndex(const World& world, double cell_m) : cell_(cell_m) {
  const HeightField& tf = world.terrain;
  ox_ = tf.origin_x - 10.0;
  oy_ = tf.origin_y - 10.0;
  nx_ = static_cast<int>(std::ceil(((tf.nx - 1) * tf.resolution + 20.0) / cell_)) + 1;
  ny_ = static_cast<int>(std::ceil(((tf.ny - 1) * tf.resolution + 20.0) / cell_)) + 1;
  cells_.assign(static_cast<std::size_t>(nx_) * ny_, {});
  stamp_.assign(world.primitives.size(), 0);
  for (std::size_t i = 0; i < world.primitives.size(); ++i) {
    const Primitive& p = world.primitives[i];
    const float r =
        p.shape == Shape::box ? std::sqrt(p.h.x * p.h.x + p.h.y * p.h.y) : std::max(p.h.x, p.h.y);
    const int x0 = std::clamp(static_cast<int>((p.c.x - r - ox_) / cell_), 0, nx_ - 1);
    const int x1 = std::clamp(static_cast<int>((p.c.x + r - ox_) / cell_), 0, nx_ - 1);
    const int y0 = std::clamp(static_cast<int>((p.c.y - r - oy_) / cell_), 0, ny_ - 1);
    const int y1 = std::clamp(static_cast<int>((p.c.y + r - oy_) / cell_), 0, ny_ - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        cells_[static_cast<std::size_t>(y) * nx_ + x].push_back(static_cast<int>(i));
  }
}

void PrimitiveIndex::query(double x0, double y0, double x1, double y1,
                           std::vector<int>& out) const {
  if (cells_.empty()) return;
  if (++epoch_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0);
    epoch_ = 1;
  }
  for (int v : out) stamp_[static_cast<std::size_t>(v)] = epoch_;
  const int cx0 = std::clamp(static_cast<int>((x0 - ox_) / cell_), 0, nx_ - 1);
  const int cx1 = std::clamp(static_cast<int>((x1 - ox_) / cell_), 0, nx_ - 1);
  const int cy0 = std::clamp(static_cast<int>((y0 - oy_) / cell_), 0, ny_ - 1);
  const int cy1 = std::clamp(static_cast<int>((y1 - oy_) / cell_), 0, ny_ - 1);
  for (int y = cy0; y <= cy1; ++y) {
    for (int x = cx0; x <= cx1; ++x) {
      for (int i : cells_[static_cast<std::size_t>(y) * nx_ + x]) {
        if (stamp_[static_cast<std::size_t>(i)] == epoch_) continue;
        stamp_[static_cast<std::size_t>(i)] = epoch_;
        out.push_back(i);
      }
    }
  }
}

bool raycast(const World& world, const std::vector<int>& candidates, const Ray& ray, float t_max,
             Hit& hit) {
  bool any = false;
  if (intersect_terrain(world.terrain, ray, t_max, hit)) {
    hit.material = world.ground.at(hit.p.x, hit.p.y);
    t_max = hit.t;
    any = true;
  }
  for (int i : candidates) {
    if (intersect(world.primitives[static_cast<std::size_t>(i)], ray, 1e-4f, t_max, hit)) {
      hit.primitive = i;
      t_max = hit.t;
      any = true;
    }
  }
  return any;
}

}  // namespace nearfar::sim
