// The generated parts of a world: terrain samples (hills, seeded roughness), the ground material
// map painted from `surfaces`, and the expansion of `obstacles` into primitives. Randomness is
// our own splitmix64 (not <random> distributions) so a world is identical with every toolchain.
#include <algorithm>
#include <cmath>
#include <functional>
#include <string>

#include "hal/sim/world_loader_internal.hpp"

namespace nearfar::sim::detail {
namespace {

constexpr double kGroundResolution = 0.1;  // metres per MaterialMap cell
double smoothstep(double t) {
  return t * t * (3.0 - 2.0 * t);
}

// Value noise: a seeded random value in [-1, 1] at each lattice point, smoothstep-interpolated.
double value_noise(std::uint64_t seed, double u, double v) {
  const double fu = std::floor(u), fv = std::floor(v);
  const auto i = static_cast<std::int64_t>(fu), j = static_cast<std::int64_t>(fv);
  const auto lattice = [seed](std::int64_t a, std::int64_t b) {
    const std::uint64_t h =
        hash2(hash2(seed, static_cast<std::uint64_t>(a)), static_cast<std::uint64_t>(b));
    return static_cast<double>(h >> 11) * 0x1p-52 - 1.0;
  };
  const double su = smoothstep(u - fu), sv = smoothstep(v - fv);
  const double a = lattice(i, j) + (lattice(i + 1, j) - lattice(i, j)) * su;
  const double b = lattice(i, j + 1) + (lattice(i + 1, j + 1) - lattice(i, j + 1)) * su;
  return a + (b - a) * sv;
}

struct Hill {
  Vec2 at;
  double radius = 1.0, height = 0.0;
};

double segment_distance2(Vec2 p, Vec2 a, Vec2 b) {
  const double dx = b.x - a.x, dy = b.y - a.y, len2 = dx * dx + dy * dy;
  double t = len2 > 0.0 ? ((p.x - a.x) * dx + (p.y - a.y) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double ex = a.x + t * dx - p.x, ey = a.y + t * dy - p.y;
  return ex * ex + ey * ey;
}

// Sets every ground cell whose centre lies in the box [x0, x1] x [y0, y1] and satisfies `in`.
void paint(MaterialMap& g, double x0, double y0, double x1, double y1, std::uint8_t id,
           const std::function<bool(Vec2)>& in) {
  const auto cell = [&](double v, double o, int n) {
    return static_cast<int>(std::clamp(std::floor((v - o) / g.resolution), 0.0, n - 1.0));
  };
  const int ix0 = cell(x0, g.origin_x, g.nx), ix1 = cell(x1, g.origin_x, g.nx);
  const int iy0 = cell(y0, g.origin_y, g.ny), iy1 = cell(y1, g.origin_y, g.ny);
  for (int iy = iy0; iy <= iy1; ++iy) {
    for (int ix = ix0; ix <= ix1; ++ix) {
      const Vec2 c{g.origin_x + (ix + 0.5) * g.resolution, g.origin_y + (iy + 0.5) * g.resolution};
      if (in(c)) g.id[static_cast<std::size_t>(iy) * g.nx + ix] = id;
    }
  }
}

}  // namespace

void build_terrain(const yaml::Node& n, World& w) {
  mapping(n).expect_keys(
      {"origin", "size", "resolution", "height", "hills", "roughness", "material"});
  const Vec2 origin = vec2(n.at("origin"));
  const yaml::Node& size = n.at("size");
  if (!size.is_sequence() || size.size() != 2) size.fail("expected [sx, sy] in metres");
  const double sx = number(size[0], kPositive), sy = number(size[1], kPositive);
  const double res = number(n, "resolution", 0.5, kPositive);
  // Each side on its own, so that the cell counts below fit an int and the ground map has cells.
  for (std::size_t i = 0; i < 2; ++i) {
    const double side = i == 0 ? sx : sy;
    if (!(side >= 1.0 && side <= 10000.0))
      size[i].fail("each side must be in [1, 10000] m, got " + size[i].scalar());
  }
  if (res > std::min(sx, sy)) n.at("resolution").fail("must not exceed the terrain's shorter side");
  // Bounds that keep a typo ("size: [10000, 10000]") from exhausting memory.
  if ((sx / kGroundResolution) * (sy / kGroundResolution) > 1e8) {
    size.fail("terrain too large: at most 1e8 ground cells of 0.1 m (e.g. 1000 x 1000 m)");
  }
  const double nxd = std::ceil(sx / res - 1e-9) + 1.0, nyd = std::ceil(sy / res - 1e-9) + 1.0;
  if (nxd * nyd > 2e7) n.at("resolution").fail("too fine for this size: at most 2e7 samples");

  HeightField& t = w.terrain;
  t.origin_x = origin.x;
  t.origin_y = origin.y;
  t.resolution = res;
  t.nx = static_cast<int>(nxd);
  t.ny = static_cast<int>(nyd);
  const double base = number(n, "height", 0.0);

  std::vector<Hill> hills;
  if (const yaml::Node* hs = n.find("hills"); hs != nullptr && !hs->is_null()) {
    for (const yaml::Node& h : sequence(*hs).items()) {
      mapping(h).expect_keys({"at", "radius", "height"});
      hills.push_back(
          {vec2(h.at("at")), number(h.at("radius"), kPositive), number(h.at("height"))});
    }
  }
  double amplitude = 0.0, wavelength = 1.0;
  if (const yaml::Node* r = n.find("roughness")) {
    mapping(*r).expect_keys({"amplitude", "wavelength"});
    amplitude = number(*r, "amplitude", 0.05, kNonNegative);
    wavelength = number(*r, "wavelength", 3.0, kPositive);
  }
  const std::uint64_t noise_seed = hash2(w.seed, 0x726f756768ull);  // "rough"

  t.z.assign(static_cast<std::size_t>(t.nx) * t.ny, 0.f);
  for (int iy = 0; iy < t.ny; ++iy) {
    for (int ix = 0; ix < t.nx; ++ix) {
      const double x = t.origin_x + ix * res, y = t.origin_y + iy * res;
      double z = base;
      for (const Hill& h : hills) {
        const double dx = x - h.at.x, dy = y - h.at.y;
        z += h.height * std::exp(-(dx * dx + dy * dy) / (2.0 * h.radius * h.radius));
      }
      if (amplitude > 0.0) z += amplitude * value_noise(noise_seed, x / wavelength, y / wavelength);
      t.z[static_cast<std::size_t>(iy) * t.nx + ix] = static_cast<float>(z);
    }
  }
  t.update_bounds();

  MaterialMap& g = w.ground;
  g.origin_x = t.origin_x;
  g.origin_y = t.origin_y;
  g.resolution = kGroundResolution;
  g.nx = static_cast<int>(std::ceil((t.nx - 1) * res / kGroundResolution - 1e-9));
  g.ny = static_cast<int>(std::ceil((t.ny - 1) * res / kGroundResolution - 1e-9));
  g.fallback = material(n, "material", "grass", w);
  g.id.assign(static_cast<std::size_t>(g.nx) * g.ny, g.fallback);
}

void paint_surfaces(const yaml::Node* surfaces, World& w) {
  if (surfaces == nullptr || surfaces->is_null()) return;
  for (const yaml::Node& s : sequence(*surfaces).items()) {
    mapping(s).expect_keys({"material", "path", "width", "polygon", "circle", "radius"});
    s.at("material");  // required: "missing key" is clearer than a default here
    const std::uint8_t id = material(s, "material", "", w);
    if (s.has("path") + s.has("polygon") + s.has("circle") != 1) {
      s.fail("needs exactly one of path (with width), polygon or circle (with radius)");
    }
    if (s.has("width") && !s.has("path")) s.at("width").fail("width is only for a path");
    if (s.has("radius") && !s.has("circle")) s.at("radius").fail("radius is only for a circle");

    if (const yaml::Node* p = s.find("path")) {
      const std::vector<Vec2> pts = points(*p, 2);
      const double r = number(s.at("width"), kPositive) / 2.0;
      for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
        const Vec2 a = pts[i], b = pts[i + 1];
        paint(w.ground, std::min(a.x, b.x) - r, std::min(a.y, b.y) - r, std::max(a.x, b.x) + r,
              std::max(a.y, b.y) + r, id,
              [&](Vec2 c) { return segment_distance2(c, a, b) <= r * r; });
      }
    } else if (const yaml::Node* poly = s.find("polygon")) {
      Region r;
      r.type = Region::Type::polygon;
      r.points = points(*poly, 3);
      double x0 = r.points[0].x, x1 = x0, y0 = r.points[0].y, y1 = y0;
      for (const Vec2& q : r.points) {
        x0 = std::min(x0, q.x), x1 = std::max(x1, q.x);
        y0 = std::min(y0, q.y), y1 = std::max(y1, q.y);
      }
      paint(w.ground, x0, y0, x1, y1, id, [&](Vec2 c) { return r.contains(c); });
    } else {
      const Vec2 c = vec2(s.at("circle"));
      const double r = number(s.at("radius"), kPositive);
      paint(w.ground, c.x - r, c.y - r, c.x + r, c.y + r, id,
            [&](Vec2 q) { return (q.x - c.x) * (q.x - c.x) + (q.y - c.y) * (q.y - c.y) <= r * r; });
    }
  }
}

}  // namespace nearfar::sim::detail
