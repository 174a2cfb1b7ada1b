// Expansion of the world file's `obstacles` into primitives (format: hal/sim/worlds/README.md).
// Every obstacle stands on the lowest terrain point under its footprint so that it never floats
// on a slope; rows of trees and scrub are jittered with our own splitmix64 so that a world is
// the same with every standard library.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <utility>

#include "hal/sim/world_loader_internal.hpp"

namespace nearfar::sim::detail {
namespace {

constexpr std::uint64_t kGolden = 0x9e3779b97f4a7c15ull;

double uniform(std::uint64_t& state) {  // splitmix64 step: [0, 1)
  const std::uint64_t r = mix64(state);
  state += kGolden;
  return static_cast<double>(r >> 11) * 0x1p-53;
}

// What every obstacle parser needs: the world being built and where the entry came from.
struct Entry {
  World& w;
  const yaml::Node& n;
  std::string type;
  std::string name;  // the file's name or "TYPE@LINE"
  int index;         // position in the file's obstacle list (seeds the rows' jitter)
};

struct TreeParams {
  double trunk_radius, height, crown_radius, crown_height;
};
struct BushParams {
  double radius, height, density, leaf;
};

// Lowest terrain height at the centre and corners of a (possibly rotated) rectangle.
double ground_under(const HeightField& t, Vec2 c, double hx, double hy, double yaw) {
  const double cs = std::cos(yaw), sn = std::sin(yaw);
  double g = t.height(c.x, c.y);
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      const double x = c.x + cs * sx * hx - sn * sy * hy, y = c.y + sn * sx * hx + cs * sy * hy;
      g = std::min(g, static_cast<double>(t.height(x, y)));
    }
  }
  return g;
}

Primitive box(Vec2 c, double cz, V3 h, double yaw, std::uint8_t mat, int obstacle) {
  Primitive p;
  p.shape = Shape::box;
  p.c = {static_cast<float>(c.x), static_cast<float>(c.y), static_cast<float>(cz)};
  p.h = h;
  p.yaw = static_cast<float>(yaw);
  p.cos_yaw = static_cast<float>(std::cos(yaw));
  p.sin_yaw = static_cast<float>(std::sin(yaw));
  p.material = mat;
  p.obstacle = obstacle;
  return p;
}

V3 v3(double x, double y, double z) {
  return {static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)};
}

int begin(World& w, const std::string& type, const std::string& name, int line) {
  Obstacle o;
  o.type = type;
  o.name = name;
  o.line = line;
  o.first = static_cast<int>(w.primitives.size());
  w.obstacles.push_back(std::move(o));
  return static_cast<int>(w.obstacles.size()) - 1;
}

void end(World& w, int o) {
  w.obstacles[o].count = static_cast<int>(w.primitives.size()) - w.obstacles[o].first;
}

Vec2 position(const Entry& e) {
  const yaml::Node& at = e.n.at("at");
  const Vec2 p = vec2(at);
  check_inside(at, p, e.w.terrain);
  return p;
}

std::vector<Vec2> path(const Entry& e) {
  const yaml::Node& n = e.n.at("path");
  const std::vector<Vec2> pts = points(n, 2);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    check_inside(n[i], pts[i], e.w.terrain);
    if (i > 0 && pts[i].x == pts[i - 1].x && pts[i].y == pts[i - 1].y) {
      n[i].fail("repeats the previous point");
    }
  }
  return pts;
}

double yaw_of(const Entry& e) {
  return wrap_angle(deg2rad(number(e.n, "yaw_deg", 0.0)));
}

V3 size3(const Entry& e) {
  const yaml::Node& s = e.n.at("size");
  return vec3(s, kPositive);
}

TreeParams tree_params(const yaml::Node& n) {
  TreeParams p{number(n, "trunk_radius", 0.2, kPositive), number(n, "height", 6.0, kPositive),
               number(n, "crown_radius", 2.0, kPositive),
               number(n, "crown_height", 3.0, kPositive)};
  if (p.crown_height > p.height) {
    (n.has("crown_height") ? n.at("crown_height") : n).fail("crown_height must be <= height");
  }
  return p;
}

BushParams bush_params(const yaml::Node& n) {
  return {number(n, "radius", 0.8, kPositive), number(n, "height", 1.2, kPositive),
          number(n, "density", 0.4, kUnitOpenLow), number(n, "leaf", 0.08, kPositive)};
}

void emit_tree(World& w, Vec2 at, const TreeParams& p, const std::string& name, int line) {
  const int o = begin(w, "tree", name, line);
  const double g = ground_under(w.terrain, at, p.trunk_radius, p.trunk_radius, 0.0);
  // The trunk reaches the crown's centre so that no gap shows between them.
  const double trunk = p.height - p.crown_height / 2.0;
  Primitive t;
  t.shape = Shape::cylinder;
  t.c = v3(at.x, at.y, g + trunk / 2.0);
  t.h = v3(p.trunk_radius, p.trunk_radius, trunk / 2.0);
  t.material = static_cast<std::uint8_t>(w.material_index("bark"));
  t.obstacle = o;
  w.primitives.push_back(t);
  Primitive c;
  c.shape = Shape::ellipsoid;
  c.c = v3(at.x, at.y, g + p.height - p.crown_height / 2.0);
  c.h = v3(p.crown_radius, p.crown_radius, p.crown_height / 2.0);
  c.material = static_cast<std::uint8_t>(w.material_index("foliage"));
  c.obstacle = o;
  // A crown high enough to drive under is not an obstacle to the robot.
  c.collides = p.height - p.crown_height < 1.5;
  w.primitives.push_back(c);
  end(w, o);
}

void emit_bush(World& w, Vec2 at, const BushParams& p, const std::string& name, int line) {
  const int o = begin(w, "bush", name, line);
  const double g = ground_under(w.terrain, at, p.radius, p.radius, 0.0);
  Primitive b;
  b.shape = Shape::bush;
  b.c = v3(at.x, at.y, g + p.height / 2.0);
  b.h = v3(p.radius, p.radius, p.height / 2.0);
  b.material = static_cast<std::uint8_t>(w.material_index("foliage"));
  b.density = static_cast<float>(p.density);
  b.leaf = static_cast<float>(p.leaf);
  b.seed = static_cast<std::uint32_t>(hash2(w.seed, static_cast<std::uint64_t>(o)));
  b.obstacle = o;
  w.primitives.push_back(b);
  end(w, o);
}

void parse_box(const Entry& e) {
  e.n.expect_keys({"type", "name", "at", "size", "yaw_deg", "material"});
  const Vec2 at = position(e);
  const V3 s = size3(e);
  const double yaw = yaw_of(e);
  const std::uint8_t mat = material(e.n, "material", "concrete", e.w);
  const int o = begin(e.w, e.type, e.name, e.n.line());
  const double g = ground_under(e.w.terrain, at, s.x / 2.0, s.y / 2.0, yaw);
  e.w.primitives.push_back(box(at, g + s.z / 2.0, s * 0.5f, yaw, mat, o));
  end(e.w, o);
}

void parse_wall(const Entry& e) {
  e.n.expect_keys({"type", "name", "path", "thickness", "height", "material"});
  const std::vector<Vec2> pts = path(e);
  const double thick = number(e.n, "thickness", 0.3, kPositive);
  const double height = number(e.n, "height", 2.0, kPositive);
  const std::uint8_t mat = material(e.n, "material", "concrete", e.w);
  const int o = begin(e.w, e.type, e.name, e.n.line());
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Vec2 a = pts[i], b = pts[i + 1];
    const double len = std::hypot(b.x - a.x, b.y - a.y), yaw = std::atan2(b.y - a.y, b.x - a.x);
    const Vec2 mid{(a.x + b.x) / 2.0, (a.y + b.y) / 2.0};
    const double g = ground_under(e.w.terrain, mid, len / 2.0, thick / 2.0, yaw);
    e.w.primitives.push_back(
        box(mid, g + height / 2.0, v3(len / 2.0, thick / 2.0, height / 2.0), yaw, mat, o));
  }
  end(e.w, o);
}

void parse_tree(const Entry& e) {
  e.n.expect_keys({"type", "name", "at", "trunk_radius", "height", "crown_radius", "crown_height"});
  const Vec2 at = position(e);
  emit_tree(e.w, at, tree_params(e.n), e.name, e.n.line());
}

void parse_bush(const Entry& e) {
  e.n.expect_keys({"type", "name", "at", "radius", "height", "density", "leaf"});
  const Vec2 at = position(e);
  emit_bush(e.w, at, bush_params(e.n), e.name, e.n.line());
}

void parse_table(const Entry& e) {
  e.n.expect_keys({"type", "name", "at", "yaw_deg", "size", "top", "leg", "material"});
  const Vec2 at = position(e);
  const double yaw = yaw_of(e);
  const V3 s = size3(e);  // length, width, height
  const double top = number(e.n, "top", 0.04, kPositive);
  const double leg = number(e.n, "leg", 0.06, kPositive);
  if (top >= s.z) (e.n.has("top") ? e.n.at("top") : e.n).fail("top must be < the table's height");
  if (2.0 * leg > std::min(s.x, s.y)) {
    (e.n.has("leg") ? e.n.at("leg") : e.n).fail("two legs must fit in the table's width");
  }
  const std::uint8_t mat = material(e.n, "material", "wood", e.w);
  const int o = begin(e.w, e.type, e.name, e.n.line());
  const double g = ground_under(e.w.terrain, at, s.x / 2.0, s.y / 2.0, yaw);
  const double cs = std::cos(yaw), sn = std::sin(yaw);
  const double lx = s.x / 2.0 - leg / 2.0, ly = s.y / 2.0 - leg / 2.0, leg_h = s.z - top;
  // Legs counter-clockwise from the (-length, -width) corner, then the top.
  constexpr std::array<std::pair<double, double>, 4> kCorners{
      {{-1.0, -1.0}, {1.0, -1.0}, {1.0, 1.0}, {-1.0, 1.0}}};
  for (const auto& [sx, sy] : kCorners) {
    const Vec2 c{at.x + cs * sx * lx - sn * sy * ly, at.y + sn * sx * lx + cs * sy * ly};
    e.w.primitives.push_back(
        box(c, g + leg_h / 2.0, v3(leg / 2.0, leg / 2.0, leg_h / 2.0), yaw, mat, o));
  }
  e.w.primitives.push_back(
      box(at, g + s.z - top / 2.0, v3(s.x / 2.0, s.y / 2.0, top / 2.0), yaw, mat, o));
  end(e.w, o);
}

// Points every `spacing` metres along the polyline (from its start, up to its end), each
// moved by a uniform random offset in [-jitter, jitter] in x and in y.
std::vector<Vec2> along(const Entry& e, const std::vector<Vec2>& pts, double spacing,
                        double jitter) {
  double total = 0.0;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    total += std::hypot(pts[i + 1].x - pts[i].x, pts[i + 1].y - pts[i].y);
  }
  if (total / spacing > 1e5) e.n.at("spacing").fail("too small for the path: over 1e5 items");
  std::uint64_t rng = hash2(e.w.seed, hash2(0x726f77ull, static_cast<std::uint64_t>(e.index)));
  std::vector<Vec2> out;
  double s = 0.0;  // arc length of the next item from the start of the current segment
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Vec2 a = pts[i], b = pts[i + 1];
    const double len = std::hypot(b.x - a.x, b.y - a.y);
    const bool last = i + 2 == pts.size();
    for (; s < len || (last && s <= len + 1e-9); s += spacing) {
      const double f = std::min(s / len, 1.0);
      const double dx = jitter * (2.0 * uniform(rng) - 1.0);
      const double dy = jitter * (2.0 * uniform(rng) - 1.0);
      out.push_back({a.x + f * (b.x - a.x) + dx, a.y + f * (b.y - a.y) + dy});
    }
    s -= len;
  }
  return out;
}

void parse_tree_row(const Entry& e) {
  e.n.expect_keys({"type", "name", "path", "spacing", "jitter", "trunk_radius", "height",
                   "crown_radius", "crown_height"});
  const std::vector<Vec2> pts = path(e);
  const double spacing = number(e.n, "spacing", 4.0, kPositive);
  const double jitter = number(e.n, "jitter", 0.5, kNonNegative);
  const TreeParams p = tree_params(e.n);
  const std::vector<Vec2> at = along(e, pts, spacing, jitter);
  for (std::size_t k = 0; k < at.size(); ++k) {
    emit_tree(e.w, at[k], p, e.name + "#" + std::to_string(k), e.n.line());
  }
}

void parse_scrub(const Entry& e) {
  e.n.expect_keys(
      {"type", "name", "path", "spacing", "jitter", "radius", "height", "density", "leaf"});
  const std::vector<Vec2> pts = path(e);
  const double spacing = number(e.n, "spacing", 0.9, kPositive);
  const double jitter = number(e.n, "jitter", 0.3, kNonNegative);
  const BushParams p = bush_params(e.n);
  const std::vector<Vec2> at = along(e, pts, spacing, jitter);
  for (std::size_t k = 0; k < at.size(); ++k) {
    emit_bush(e.w, at[k], p, e.name + "#" + std::to_string(k), e.n.line());
  }
}

struct Parser {
  std::string_view type;
  void (*parse)(const Entry&);
};
constexpr Parser kParsers[] = {
    {"box", parse_box},           {"building", parse_box}, {"wall", parse_wall},
    {"tree", parse_tree},         {"bush", parse_bush},    {"table", parse_table},
    {"tree_row", parse_tree_row}, {"scrub", parse_scrub},
};

}  // namespace

void build_obstacles(const yaml::Node* obstacles, World& w) {
  if (obstacles == nullptr || obstacles->is_null()) return;
  const auto& items = sequence(*obstacles).items();
  for (std::size_t i = 0; i < items.size(); ++i) {
    const yaml::Node& n = mapping(items[i]);
    const yaml::Node& type_node = n.at("type");
    const std::string type = type_node.as_string();
    const Parser* parser = nullptr;
    std::vector<std::string> known;
    for (const Parser& p : kParsers) {
      if (p.type == type) parser = &p;
      known.emplace_back(p.type);
    }
    if (parser == nullptr) {
      std::string list;
      for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
      type_node.fail("unknown obstacle type '" + type + "'" + did_you_mean(type, known) +
                     " (valid: " + list + ")");
    }
    const yaml::Node* name = n.find("name");
    Entry e{w, n, type, name != nullptr ? name->as_string() : type + "@" + std::to_string(n.line()),
            static_cast<int>(i)};
    parser->parse(e);
  }
}

}  // namespace nearfar::sim::detail
