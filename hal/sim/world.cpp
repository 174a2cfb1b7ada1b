// Queries on the loaded world (terrain height, ground material, regions) and the lookup of a
// world file by name. Loading itself is in world_loader.cpp.
#include "hal/sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace nearfar::sim {
namespace {

// Cell index and fraction along one axis of the height grid, clamped so that outside the grid
// the surface continues flat at the edge value. `inside` is false where the clamp applied, which
// makes the derivative along that axis 0.
struct Axis {
  int i = 0;
  double t = 0.0;
  bool inside = true;
};

Axis locate(double v, double origin, double resolution, int n) {
  Axis a;
  if (n < 2) {
    a.inside = false;
    return a;
  }
  const double f = (v - origin) / resolution;
  const double hi = static_cast<double>(n - 1);
  if (f <= 0.0 || f >= hi || !std::isfinite(f)) {
    a.inside = false;
    a.i = f >= hi ? n - 2 : 0;
    a.t = f >= hi ? 1.0 : 0.0;
    return a;
  }
  a.i = std::min(static_cast<int>(f), n - 2);
  a.t = f - a.i;
  return a;
}

double cross2(Vec2 o, Vec2 a, Vec2 b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

}  // namespace

float HeightField::height(double x, double y) const {
  if (z.empty()) return 0.f;
  if (nx == 1 && ny == 1) return z[0];
  const Axis ax = locate(x, origin_x, resolution, nx);
  const Axis ay = locate(y, origin_y, resolution, ny);
  // A one-sample-wide grid is a line: interpolate along the other axis only.
  const int x1 = nx > 1 ? ax.i + 1 : ax.i, y1 = ny > 1 ? ay.i + 1 : ay.i;
  const double z00 = z[ay.i * nx + ax.i], z10 = z[ay.i * nx + x1];
  const double z01 = z[y1 * nx + ax.i], z11 = z[y1 * nx + x1];
  const double a = z00 + (z10 - z00) * ax.t;
  const double b = z01 + (z11 - z01) * ax.t;
  return static_cast<float>(a + (b - a) * ay.t);
}

Vec2 HeightField::gradient(double x, double y) const {
  if (z.empty() || nx < 2 || ny < 2) return {};
  const Axis ax = locate(x, origin_x, resolution, nx);
  const Axis ay = locate(y, origin_y, resolution, ny);
  const double z00 = z[ay.i * nx + ax.i], z10 = z[ay.i * nx + ax.i + 1];
  const double z01 = z[(ay.i + 1) * nx + ax.i], z11 = z[(ay.i + 1) * nx + ax.i + 1];
  Vec2 g;
  if (ax.inside) g.x = ((z10 - z00) * (1.0 - ay.t) + (z11 - z01) * ay.t) / resolution;
  if (ay.inside) g.y = ((z01 - z00) * (1.0 - ax.t) + (z11 - z10) * ax.t) / resolution;
  return g;
}

std::uint8_t MaterialMap::at(double x, double y) const {
  const double fx = std::floor((x - origin_x) / resolution);
  const double fy = std::floor((y - origin_y) / resolution);
  // Compare as doubles first: a far-away or NaN coordinate must not overflow the int cast.
  if (!(fx >= 0.0 && fy >= 0.0 && fx < nx && fy < ny)) return fallback;
  const std::size_t i = static_cast<std::size_t>(fy) * nx + static_cast<std::size_t>(fx);
  return i < id.size() ? id[i] : fallback;
}

bool Region::contains(Vec2 p) const {
  switch (type) {
    case Type::circle: {
      if (points.empty()) return false;
      const double dx = p.x - points[0].x, dy = p.y - points[0].y;
      return dx * dx + dy * dy <= radius * radius;
    }
    case Type::polygon: {
      // Even-odd rule: count edges that straddle the horizontal through p, right of p.
      bool in = false;
      for (std::size_t i = 0, j = points.size() - 1; i < points.size(); j = i++) {
        const Vec2 a = points[i], b = points[j];
        if ((a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y)) {
          in = !in;
        }
      }
      return in;
    }
    case Type::line:
      return false;
  }
  return false;
}

bool Region::crossed(Vec2 from, Vec2 to) const {
  if (type != Type::line) {
    // An area is "crossed" by a step that enters or leaves it.
    return contains(from) != contains(to);
  }
  if (points.size() < 2) return false;
  const Vec2 a = points[0], b = points[1];
  // The step's end points are classified half-open (on the line counts as the positive side)
  // so that a robot stopping exactly on the line is counted once, not zero or two times.
  const bool s_from = cross2(a, b, from) >= 0.0, s_to = cross2(a, b, to) >= 0.0;
  if (s_from == s_to) return false;
  // The line's own end points may touch the step (closed): grazing an end still crosses.
  const double e1 = cross2(from, to, a), e2 = cross2(from, to, b);
  return (e1 <= 0.0 && e2 >= 0.0) || (e1 >= 0.0 && e2 <= 0.0);
}

const Region* World::region(std::string_view region_name) const {
  for (const Region& r : regions) {
    if (r.name == region_name) return &r;
  }
  return nullptr;
}

int World::material_index(std::string_view material_name) const {
  for (std::size_t i = 0; i < materials.size(); ++i) {
    if (materials[i].name == material_name) return static_cast<int>(i);
  }
  return -1;
}

std::string resolve_world(const std::string& name_or_path) {
  namespace fs = std::filesystem;
  const bool is_path =
      name_or_path.find('/') != std::string::npos ||
      (name_or_path.size() >= 5 && name_or_path.compare(name_or_path.size() - 5, 5, ".yaml") == 0);
  if (is_path) return name_or_path;
  if (name_or_path.empty()) throw std::runtime_error("resolve_world: empty world name");

  std::vector<std::string> dirs;
  if (const char* env = std::getenv("NEARFAR_WORLDS"); env != nullptr && *env != '\0') {
    // Like PATH: several directories separated by ':'.
    std::string_view rest = env;
    while (!rest.empty()) {
      const std::size_t colon = rest.find(':');
      const std::string_view dir = rest.substr(0, colon);
      if (!dir.empty()) dirs.emplace_back(dir);
      rest = colon == std::string_view::npos ? std::string_view{} : rest.substr(colon + 1);
    }
  }
#ifdef NEARFAR_WORLDS_SOURCE_DIR
  dirs.emplace_back(NEARFAR_WORLDS_SOURCE_DIR);
#endif
#ifdef NEARFAR_WORLDS_INSTALL_DIR
  dirs.emplace_back(NEARFAR_WORLDS_INSTALL_DIR);
#endif

  std::error_code ec;
  for (const std::string& dir : dirs) {
    const fs::path candidate = fs::path(dir) / (name_or_path + ".yaml");
    if (fs::is_regular_file(candidate, ec)) return candidate.string();
  }

  // Not found: say where we looked and what is there, so a typo is obvious.
  std::string msg =
      "world '" + name_or_path + "' not found; looked for " + name_or_path + ".yaml in:";
  if (dirs.empty()) msg += " (no directories: set NEARFAR_WORLDS)";
  for (const std::string& dir : dirs) {
    msg += "\n  " + dir;
    std::vector<std::string> found;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      if (it->path().extension() == ".yaml") found.push_back(it->path().stem().string());
    }
    if (!fs::is_directory(dir, ec)) {
      msg += " (does not exist)";
      continue;
    }
    std::sort(found.begin(), found.end());
    msg += found.empty() ? " (no worlds)" : " (worlds:";
    for (std::size_t i = 0; i < found.size(); ++i) msg += (i ? ", " : " ") + found[i];
    if (!found.empty()) msg += ")";
  }
  throw std::runtime_error(msg);
}

}  // namespace nearfar::sim
