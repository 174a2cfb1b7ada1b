// World files (format: hal/sim/worlds/README.md) to World. Every check fails through the
// offending node so that the message names file, line and key path; the terrain, ground map
// and obstacle expansion are in world_generators.cpp.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "hal/sim/faults.hpp"
#include "hal/sim/world.hpp"
#include "hal/sim/world_loader_internal.hpp"
#include "nav/core/yaml.hpp"

namespace nearfar::sim {
namespace detail {
namespace {

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string describe(Range r) {
  const bool has_lo = std::isfinite(r.lo), has_hi = std::isfinite(r.hi);
  if (has_lo && has_hi) {
    return std::string("in ") + (r.lo_open ? "(" : "[") + fmt(r.lo) + ", " + fmt(r.hi) +
           (r.hi_open ? ")" : "]");
  }
  if (has_lo) return (r.lo_open ? "> " : ">= ") + fmt(r.lo);
  if (has_hi) return (r.hi_open ? "< " : "<= ") + fmt(r.hi);
  return "finite";
}

bool within(double v, Range r) {
  if (r.lo_open ? v <= r.lo : v < r.lo) return false;
  if (r.hi_open ? v >= r.hi : v > r.hi) return false;
  return true;
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] != b[j - 1] ? 1 : 0)});
      diag = up;
    }
  }
  return row[b.size()];
}

}  // namespace

const yaml::Node& mapping(const yaml::Node& n) {
  if (!n.is_mapping()) n.fail("expected a mapping ({key: value, ...})");
  return n;
}

const yaml::Node& sequence(const yaml::Node& n) {
  if (!n.is_sequence()) n.fail("expected a sequence ([...])");
  return n;
}

double number(const yaml::Node& n, Range r) {
  const double v = n.as_double();
  if (!std::isfinite(v)) n.fail("must be a finite number");
  if (!within(v, r)) n.fail("must be " + describe(r) + ", got " + fmt(v));
  return v;
}

double number(const yaml::Node& map, std::string_view key, double fallback, Range r) {
  const yaml::Node* n = map.find(key);
  return n == nullptr ? fallback : number(*n, r);
}

Vec2 vec2(const yaml::Node& n) {
  if (!n.is_sequence() || n.size() != 2) n.fail("expected [x, y]");
  return {number(n[0]), number(n[1])};
}

V3 vec3(const yaml::Node& n, Range r) {
  if (!n.is_sequence() || n.size() != 3) n.fail("expected a list of 3 numbers");
  return {static_cast<float>(number(n[0], r)), static_cast<float>(number(n[1], r)),
          static_cast<float>(number(n[2], r))};
}

std::vector<Vec2> points(const yaml::Node& n, std::size_t min_points) {
  if (!n.is_sequence()) n.fail("expected a list of [x, y] points");
  if (n.size() < min_points) {
    n.fail("needs at least " + std::to_string(min_points) + " points, got " +
           std::to_string(n.size()));
  }
  std::vector<Vec2> out;
  for (const yaml::Node& p : n.items()) out.push_back(vec2(p));
  return out;
}

std::string did_you_mean(std::string_view name, const std::vector<std::string>& known) {
  std::string best;
  std::size_t best_d = 3;
  for (const std::string& k : known) {
    const std::size_t d = edit_distance(name, k);
    if (d < best_d && d < k.size()) best_d = d, best = k;
  }
  return best.empty() ? "" : ", did you mean '" + best + "'?";
}

std::uint8_t material(const yaml::Node& map, std::string_view key, std::string_view fallback,
                      const World& world) {
  const yaml::Node* n = map.find(key);
  const std::string name = n == nullptr ? std::string(fallback) : n->as_string();
  const int i = world.material_index(name);
  if (i >= 0) return static_cast<std::uint8_t>(i);
  std::vector<std::string> known;
  std::string list;
  for (const Material& m : world.materials) {
    known.push_back(m.name);
    list += (list.empty() ? "" : ", ") + m.name;
  }
  (n != nullptr ? *n : map)
      .fail("unknown material '" + name + "'" + did_you_mean(name, known) + " (known: " + list +
            ")");
}

void check_inside(const yaml::Node& n, Vec2 p, const HeightField& t) {
  const double x1 = t.origin_x + (t.nx - 1) * t.resolution;
  const double y1 = t.origin_y + (t.ny - 1) * t.resolution;
  if (p.x < t.origin_x || p.x > x1 || p.y < t.origin_y || p.y > y1) {
    n.fail("(" + fmt(p.x) + ", " + fmt(p.y) + ") is outside the terrain (x in [" + fmt(t.origin_x) +
           ", " + fmt(x1) + "], y in [" + fmt(t.origin_y) + ", " + fmt(y1) + "])");
  }
}

std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace detail

namespace {

using detail::kNonNegative;
using detail::kPositive;
using detail::kUnit;
using detail::mapping;
using detail::number;

std::vector<Material> presets() {
  return {
      {"grass", {0.22f, 0.42f, 0.12f}, 0.45f, 0.25f, Pattern::noise, 0.04f},
      {"gravel", {0.48f, 0.45f, 0.42f}, 0.55f, 0.05f, Pattern::gravel, 0.08f},
      {"dirt", {0.42f, 0.31f, 0.20f}, 0.35f, 0.4f, Pattern::noise, 0.05f},
      {"concrete", {0.60f, 0.60f, 0.58f}, 0.22f, 0.8f, Pattern::noise, 0.0f},
      {"foliage", {0.12f, 0.30f, 0.08f}, 0.6f, 0.15f, Pattern::leaves, 0.0f},
      {"bark", {0.30f, 0.22f, 0.15f}, 0.5f, 0.1f, Pattern::grain, 0.0f},
      {"wood", {0.55f, 0.40f, 0.25f}, 0.3f, 0.3f, Pattern::grain, 0.0f},
  };
}

void parse_materials(const yaml::Node* section, World& w) {
  w.materials = presets();
  if (section == nullptr || section->is_null()) return;
  for (const auto& [name, n] : mapping(*section).entries()) {
    mapping(n).expect_keys({"albedo", "contrast", "scale", "pattern", "slip"});
    int i = w.material_index(name);
    if (i < 0) {
      // Indices are stored as uint8 in the ground map and primitives.
      if (w.materials.size() >= 255) n.fail("too many materials (at most 255)");
      w.materials.push_back(Material{});
      w.materials.back().name = name;
      i = static_cast<int>(w.materials.size()) - 1;
    }
    Material& m = w.materials[i];  // an override keeps the preset's values for absent keys
    if (const yaml::Node* a = n.find("albedo")) m.albedo = detail::vec3(*a, kUnit);
    m.contrast = static_cast<float>(number(n, "contrast", m.contrast, kUnit));
    m.scale_m = static_cast<float>(number(n, "scale", m.scale_m, kPositive));
    m.slip = static_cast<float>(number(n, "slip", m.slip, kUnit));
    if (const yaml::Node* p = n.find("pattern")) {
      const std::string s = p->as_string();
      if (s == "noise") {
        m.pattern = Pattern::noise;
      } else if (s == "gravel") {
        m.pattern = Pattern::gravel;
      } else if (s == "grain") {
        m.pattern = Pattern::grain;
      } else if (s == "leaves") {
        m.pattern = Pattern::leaves;
      } else {
        p->fail("unknown pattern '" + s + "' (valid: noise, gravel, grain, leaves)");
      }
    }
  }
}

Region parse_area(const std::string& name, const yaml::Node& n, const World& w) {
  mapping(n).expect_keys({"polygon", "circle", "radius", "line"});
  Region r;
  r.name = name;
  const int shapes = n.has("polygon") + n.has("circle") + n.has("line");
  if (shapes != 1) n.fail("needs exactly one of polygon, circle (with radius) or line");
  if (n.has("radius") && !n.has("circle")) n.at("radius").fail("radius is only for a circle");
  if (const yaml::Node* p = n.find("polygon")) {
    r.type = Region::Type::polygon;
    r.points = detail::points(*p, 3);
    for (std::size_t i = 0; i < r.points.size(); ++i)
      detail::check_inside((*p)[i], r.points[i], w.terrain);
  } else if (const yaml::Node* c = n.find("circle")) {
    r.type = Region::Type::circle;
    r.points = {detail::vec2(*c)};
    detail::check_inside(*c, r.points[0], w.terrain);
    r.radius = number(n.at("radius"), kPositive);
  } else {
    const yaml::Node& l = n.at("line");
    r.type = Region::Type::line;
    r.points = detail::points(l, 2);
    if (r.points.size() != 2) l.fail("a line has exactly 2 points");
    if (r.points[0].x == r.points[1].x && r.points[0].y == r.points[1].y) {
      l.fail("the line's two points are the same");
    }
    for (std::size_t i = 0; i < 2; ++i) detail::check_inside(l[i], r.points[i], w.terrain);
  }
  return r;
}

void parse_regions(const yaml::Node& section, World& w) {
  mapping(section);
  const yaml::Node& start = mapping(section.at("start"));
  start.expect_keys({"pose"});
  const yaml::Node& pose = start.at("pose");
  if (!pose.is_sequence() || pose.size() != 3) pose.fail("expected [x, y, yaw_deg]");
  w.start = {number(pose[0]), number(pose[1]), wrap_angle(deg2rad(number(pose[2])))};
  detail::check_inside(pose, {w.start.x, w.start.y}, w.terrain);
  mapping(section.at("goal"));  // required even though it is handled in file order below

  for (const auto& [name, n] : section.entries()) {
    if (name == "start") continue;
    if (name == "goal") {
      mapping(n).expect_keys({"at", "radius"});
      Region r;
      r.name = "goal";
      r.type = Region::Type::circle;
      w.goal = detail::vec2(n.at("at"));
      detail::check_inside(n.at("at"), w.goal, w.terrain);
      r.points = {w.goal};
      r.radius = number(n, "radius", 2.0, kPositive);
      w.regions.push_back(std::move(r));
      continue;
    }
    w.regions.push_back(parse_area(name, n, w));
  }
}

void parse_lighting(const yaml::Node& n, Lighting& l) {
  mapping(n).expect_keys({"sun_azimuth_deg", "sun_elevation_deg", "sun", "ambient", "sky_horizon",
                          "sky_zenith", "exposure"});
  l.sun_azimuth_deg = static_cast<float>(number(n, "sun_azimuth_deg", l.sun_azimuth_deg));
  l.sun_elevation_deg = static_cast<float>(
      number(n, "sun_elevation_deg", l.sun_elevation_deg, {-90.0, 90.0, false, false}));
  l.sun = static_cast<float>(number(n, "sun", l.sun, kNonNegative));
  l.ambient = static_cast<float>(number(n, "ambient", l.ambient, kNonNegative));
  if (const yaml::Node* c = n.find("sky_horizon")) l.sky_horizon = detail::vec3(*c, kNonNegative);
  if (const yaml::Node* c = n.find("sky_zenith")) l.sky_zenith = detail::vec3(*c, kNonNegative);
  l.exposure = static_cast<float>(number(n, "exposure", l.exposure, kPositive));
}

void parse_faults(const yaml::Node& section, World& w) {
  for (const yaml::Node& n : detail::sequence(section).items()) {
    mapping(n).expect_keys({"device", "kind", "start", "duration", "probability", "magnitude"});
    FaultSpec f;
    const yaml::Node& device = n.at("device");
    f.device = device.as_string();
    if (!fault_device_valid(f.device)) {
      device.fail("unknown device '" + f.device + "' (valid: " + fault_devices() + ")");
    }
    const yaml::Node& kind = n.at("kind");
    f.kind = kind.as_string();
    if (!fault_kind_valid(f.device, f.kind)) {
      kind.fail(f.device + " has no fault kind '" + f.kind + "' (valid for " + f.device + ": " +
                fault_kinds(f.device) + ")");
    }
    f.start_s = number(n.at("start"), kNonNegative);
    f.duration_s = number(n, "duration", f.duration_s, kPositive);
    f.probability = number(n, "probability", f.probability, kUnit);
    f.magnitude = number(n, "magnitude", f.magnitude, kNonNegative);
    f.origin = w.file + ":" + std::to_string(n.line());
    w.faults.push_back(std::move(f));
  }
}

World build_world(const yaml::Node& root, const std::string& file) {
  mapping(root).expect_keys({"name", "seed", "terrain", "materials", "surfaces", "obstacles",
                             "regions", "route", "lighting", "faults"});
  World w;
  w.file = file;
  const yaml::Node& name = root.at("name");
  w.name = name.as_string();
  if (w.name.empty()) name.fail("must not be empty");
  if (const yaml::Node* seed = root.find("seed")) {
    const std::int64_t s = seed->as_int();
    if (s < 0) seed->fail("must be >= 0, got " + std::to_string(s));
    w.seed = static_cast<std::uint64_t>(s);
  }
  // Materials first: the terrain, surfaces and obstacles refer to them by name.
  parse_materials(root.find("materials"), w);
  detail::build_terrain(root.at("terrain"), w);
  detail::paint_surfaces(root.find("surfaces"), w);
  detail::build_obstacles(root.find("obstacles"), w);
  parse_regions(root.at("regions"), w);
  if (const yaml::Node* route = root.find("route")) {
    w.route = detail::points(*route, 2);
    for (std::size_t i = 0; i < w.route.size(); ++i) {
      detail::check_inside((*route)[i], w.route[i], w.terrain);
    }
  }
  if (const yaml::Node* l = root.find("lighting")) parse_lighting(*l, w.lighting);
  if (const yaml::Node* f = root.find("faults"); f != nullptr && !f->is_null()) parse_faults(*f, w);
  return w;
}

}  // namespace

World parse_world(std::string_view text, const std::string& file) {
  return build_world(yaml::parse(text, file), file);
}

// load_file reports a missing or unreadable file as a yaml::Error naming it.
World load_world(const std::string& path) {
  return build_world(yaml::load_file(path), path);
}

}  // namespace nearfar::sim
