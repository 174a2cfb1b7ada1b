#include "hal/sim/collision.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace nearfar::sim {
namespace {

using Corners = std::array<Vec2, 4>;

// Counter-clockwise corners of the rectangle.
Corners corners(const Rect2& r) {
  const double c = std::cos(r.yaw), s = std::sin(r.yaw);
  const Vec2 ax{c * r.half_length, s * r.half_length}, ay{-s * r.half_width, c * r.half_width};
  return {{{r.c.x + ax.x + ay.x, r.c.y + ax.y + ay.y},
           {r.c.x - ax.x + ay.x, r.c.y - ax.y + ay.y},
           {r.c.x - ax.x - ay.x, r.c.y - ax.y - ay.y},
           {r.c.x + ax.x - ay.x, r.c.y + ax.y - ay.y}}};
}

// Separating axis test of two oriented rectangles: only their four edge normals are candidates.
bool rects_overlap(const Rect2& a, const Rect2& b) {
  const Rect2* rs[2] = {&a, &b};
  for (const Rect2* r : rs) {
    const double c = std::cos(r->yaw), s = std::sin(r->yaw);
    const Vec2 axes[2] = {{c, s}, {-s, c}};
    for (const Vec2& u : axes) {
      auto radius = [&](const Rect2& q) {
        const double qc = std::cos(q.yaw), qs = std::sin(q.yaw);
        return q.half_length * std::fabs(u.x * qc + u.y * qs) +
               q.half_width * std::fabs(-u.x * qs + u.y * qc);
      };
      const double dist = std::fabs(u.x * (b.c.x - a.c.x) + u.y * (b.c.y - a.c.y));
      if (dist >= radius(a) + radius(b)) return false;
    }
  }
  return true;
}

// Whether the convex polygon (counter-clockwise) overlaps the unit circle at the origin.
bool polygon_meets_unit_circle(const Corners& p) {
  bool inside = true;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec2 a = p[i], b = p[(i + 1) % p.size()];
    const double ex = b.x - a.x, ey = b.y - a.y;
    // Origin to the left of every edge of a CCW polygon = inside.
    if (ex * (-a.y) - ey * (-a.x) < 0.0) inside = false;
    const double len2 = ex * ex + ey * ey;
    const double t = len2 > 0.0 ? std::clamp(-(a.x * ex + a.y * ey) / len2, 0.0, 1.0) : 0.0;
    const double qx = a.x + t * ex, qy = a.y + t * ey;
    if (qx * qx + qy * qy < 1.0) return true;
  }
  return inside;
}

// The footprint against the axis-aligned ellipse with centre c and radii rx, ry: scaling by
// (1/rx, 1/ry) keeps overlap and convexity and keeps the corners' orientation (both scales > 0).
bool ellipse_overlaps(const Rect2& rect, double cx, double cy, double rx, double ry) {
  if (!(rx > 0.0 && ry > 0.0)) return false;
  Corners k = corners(rect);
  for (Vec2& v : k) v = {(v.x - cx) / rx, (v.y - cy) / ry};
  return polygon_meets_unit_circle(k);
}

}  // namespace

Rect2 footprint_rect(const Pose2& pose, const Footprint& fp) {
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  return {{pose.x + c * fp.x_offset, pose.y + s * fp.x_offset},
          pose.yaw,
          0.5 * fp.length,
          0.5 * fp.width};
}

bool overlaps(const Primitive& prim, const Rect2& rect, double z_lo, double z_hi) {
  const double cz = prim.c.z, hz = prim.h.z;
  if (cz + hz <= z_lo || cz - hz >= z_hi) return false;
  switch (prim.shape) {
    case Shape::box: {
      const Rect2 b{{prim.c.x, prim.c.y}, prim.yaw, prim.h.x, prim.h.y};
      return rects_overlap(rect, b);
    }
    case Shape::cylinder:
      return ellipse_overlaps(rect, prim.c.x, prim.c.y, prim.h.x, prim.h.x);
    case Shape::ellipsoid:
    case Shape::bush: {
      // The widest slice within the band: at the centre, or else at the band edge nearest it.
      const double dz = cz < z_lo ? z_lo - cz : cz > z_hi ? cz - z_hi : 0.0;
      const double f = hz > 0.0 ? 1.0 - (dz / hz) * (dz / hz) : 0.0;
      if (f <= 0.0) return false;
      const double k = std::sqrt(f);
      return ellipse_overlaps(rect, prim.c.x, prim.c.y, k * prim.h.x, k * prim.h.y);
    }
  }
  return false;
}

namespace {

int first_overlap(const World& world, const PrimitiveIndex& index, const Rect2& rect, double z_lo,
                  double z_hi, std::vector<int>& scratch) {
  const double r = std::hypot(rect.half_length, rect.half_width);
  scratch.clear();
  index.query(rect.c.x - r, rect.c.y - r, rect.c.x + r, rect.c.y + r, scratch);
  // The lowest index, so that the answer does not depend on the index's bucket order.
  int best = -1;
  for (int i : scratch) {
    const Primitive& p = world.primitives[static_cast<std::size_t>(i)];
    if (!p.collides || (best >= 0 && i > best)) continue;
    if (overlaps(p, rect, z_lo, z_hi)) best = i;
  }
  return best;
}

}  // namespace

int first_collision(const World& world, const PrimitiveIndex& index, const Pose2& pose,
                    const Footprint& fp, std::vector<int>& scratch) {
  const double ground = world.terrain.height(pose.x, pose.y);
  return first_overlap(world, index, footprint_rect(pose, fp), ground + fp.clearance,
                       ground + fp.height, scratch);
}

bool front_contact(const World& world, const PrimitiveIndex& index, const Pose2& pose,
                   const Footprint& fp, std::vector<int>& scratch, double depth_m) {
  Footprint strip = fp;
  strip.x_offset = fp.x_offset + 0.5 * fp.length + 0.5 * depth_m;
  strip.length = depth_m;
  const double ground = world.terrain.height(pose.x, pose.y);
  return first_overlap(world, index, footprint_rect(pose, strip), ground + fp.clearance,
                       ground + fp.height, scratch) >= 0;
}

}  // namespace nearfar::sim
