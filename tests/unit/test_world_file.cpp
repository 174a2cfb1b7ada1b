// World files: parsing, primitive expansion, queries, error messages, --fault and name lookup.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "hal/sim/faults.hpp"
#include "hal/sim/world.hpp"
#include "nav/core/yaml.hpp"

namespace nearfar::sim {
namespace {

// gtest_main only (no gmock): a substring check that prints the whole message on failure.
#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << "in: " << (text)

// Ground is 1.0 everywhere except the hill at (20, 0), which is far enough from every
// obstacle (>= 8 m, i.e. 4 radii) that the obstacles stand at z = 1 to within 1e-4.
constexpr const char* kTiny = R"(name: tiny
seed: 7
terrain:
  origin: [-10, -10]
  size: [40, 20]
  resolution: 0.5
  height: 1.0
  hills: [{at: [20, 0], radius: 2, height: 3.0}]
  material: grass
materials:
  grass: {slip: 0.1}
  mud: {albedo: [0.3, 0.2, 0.1], pattern: gravel, slip: 0.3}
surfaces:
  - {material: dirt, path: [[-10, 0], [10, 0]], width: 2.0}
  - {material: concrete, polygon: [[0, 5], [4, 5], [4, 8], [0, 8]]}
  - {material: mud, circle: [-5, -5], radius: 1.0}
obstacles:
  - {type: box, name: crate, at: [2, -3], size: [1, 2, 0.5], yaw_deg: 90}
  - {type: building, at: [-6, 6], size: [4, 3, 3]}
  - {type: wall, path: [[0, -8], [4, -8], [4, -5]], thickness: 0.2, height: 1.0}
  - {type: tree, at: [8, 6], trunk_radius: 0.3, height: 5.0, crown_radius: 1.5, crown_height: 2.0}
  - {type: bush, at: [-2, 3]}
  - {type: table, at: [6, -4], size: [1.2, 0.8, 0.75], top: 0.05, leg: 0.1}
  - {type: tree_row, name: avenue, path: [[-8, -9], [0, -9]], spacing: 4.0, jitter: 0.0, height: 3, crown_height: 2}
  - {type: scrub, path: [[10, -9], [12, -9]], spacing: 1.0, jitter: 0.2}
regions:
  start: {pose: [-8, 0, 90]}
  goal: {at: [8, 0], radius: 1.5}
  dead_end: {polygon: [[0, 5], [4, 5], [4, 8], [0, 8]]}
  pond: {circle: [-5, -5], radius: 1.0}
  finish: {line: [[9, -2], [9, 2]]}
route: [[-8, 0], [8, 0]]
lighting: {sun_elevation_deg: 30, exposure: 1.2}
faults:
  - {device: camera, kind: drop, start: 10.0, duration: 2.0, probability: 0.5}
  - {device: drive, kind: fault, start: 20}
)";

// The smallest valid world; error tests add one bad thing to it.
constexpr const char* kMinimal = R"(name: bad
terrain:
  origin: [0, 0]
  size: [20, 10]
regions:
  start: {pose: [1, 1, 0]}
  goal: {at: [18, 5]}
)";

int line_of(const std::string& text, const std::string& marker) {
  const std::size_t at = text.find(marker);
  EXPECT_NE(at, std::string::npos) << marker;
  int line = 1;
  for (std::size_t i = 0; i < at && i < text.size(); ++i) line += text[i] == '\n';
  return line;
}

void expect_v3(V3 v, double x, double y, double z, const char* what) {
  EXPECT_NEAR(v.x, x, 1e-4) << what;
  EXPECT_NEAR(v.y, y, 1e-4) << what;
  EXPECT_NEAR(v.z, z, 1e-4) << what;
}

double hill(double x, double y) {
  return 1.0 + 3.0 * std::exp(-((x - 20) * (x - 20) + y * y) / 8.0);
}

TEST(WorldFile, TerrainHeightsAndHill) {
  const World w = parse_world(kTiny, "tiny.yaml");
  EXPECT_EQ(w.name, "tiny");
  EXPECT_EQ(w.file, "tiny.yaml");
  EXPECT_EQ(w.seed, 7u);
  const HeightField& t = w.terrain;
  EXPECT_EQ(t.nx, 81);
  EXPECT_EQ(t.ny, 41);
  EXPECT_NEAR(t.height(0, 0), 1.0, 1e-5);
  EXPECT_NEAR(t.height(20, 0), 4.0, 1e-5);
  EXPECT_NEAR(t.height(22, 0), hill(22, 0), 1e-5);
  // Between samples the surface is bilinear, not the hill's formula.
  EXPECT_NEAR(t.height(20.25, 0), (hill(20, 0) + hill(20.5, 0)) / 2, 1e-5);
  EXPECT_NEAR(t.height(20.25, 0.25),
              (hill(20, 0) + hill(20.5, 0) + hill(20, 0.5) + hill(20.5, 0.5)) / 4, 1e-5);
  // Clamped outside the grid.
  EXPECT_FLOAT_EQ(t.height(100, 0), t.height(30, 0));
  EXPECT_FLOAT_EQ(t.height(-50, -50), t.height(-10, -10));
  EXPECT_NEAR(t.max_z, 4.0, 1e-5);
  EXPECT_NEAR(t.min_z, 1.0, 1e-5);
  EXPECT_FALSE(t.flat());

  const Vec2 flat = t.gradient(0, 0);
  EXPECT_NEAR(flat.x, 0, 1e-6);
  EXPECT_NEAR(flat.y, 0, 1e-6);
  const Vec2 slope = t.gradient(21.25, 0.0);
  EXPECT_NEAR(slope.x, (hill(21.5, 0) - hill(21, 0)) / 0.5, 1e-4);
  EXPECT_LT(slope.x, 0.0);
  EXPECT_NEAR(t.gradient(20, -1.25).y, (hill(20, -1) - hill(20, -1.5)) / 0.5, 1e-4);
  EXPECT_NEAR(t.gradient(100, 0.25).x, 0.0, 1e-9);  // flat beyond the clamp
}

TEST(WorldFile, MaterialsAndGroundMap) {
  const World w = parse_world(kTiny, "tiny.yaml");
  ASSERT_EQ(w.materials.size(), 8u);
  const char* names[] = {"grass", "gravel", "dirt", "concrete", "foliage", "bark", "wood", "mud"};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(w.material_index(names[i]), i) << names[i];
  EXPECT_EQ(w.material_index("lava"), -1);
  // An override keeps the preset's other fields.
  EXPECT_FLOAT_EQ(w.materials[0].slip, 0.1f);
  EXPECT_FLOAT_EQ(w.materials[0].albedo.y, 0.42f);
  EXPECT_FLOAT_EQ(w.materials[0].contrast, 0.45f);
  EXPECT_EQ(w.materials[1].pattern, Pattern::gravel);
  EXPECT_EQ(w.materials[7].pattern, Pattern::gravel);
  EXPECT_FLOAT_EQ(w.materials[7].albedo.x, 0.3f);

  const MaterialMap& g = w.ground;
  EXPECT_DOUBLE_EQ(g.resolution, 0.1);
  EXPECT_EQ(g.nx, 400);
  EXPECT_EQ(g.ny, 200);
  EXPECT_EQ(g.fallback, 0);
  EXPECT_EQ(g.at(0, 0), 2);        // on the path
  EXPECT_EQ(g.at(-9.5, 0.85), 2);  // within width/2 of it
  EXPECT_EQ(g.at(0, 1.25), 0);     // beside it
  EXPECT_EQ(g.at(12, 0), 0);       // beyond its end
  EXPECT_EQ(g.at(2, 6.5), 3);      // in the polygon
  EXPECT_EQ(g.at(4.5, 6.5), 0);
  EXPECT_EQ(g.at(-5, -5.5), 7);  // in the circle
  EXPECT_EQ(g.at(-5, -6.5), 0);
  EXPECT_EQ(g.at(100, 100), 0);  // outside the map
  EXPECT_EQ(g.at(std::nan(""), 0), 0);
}

TEST(WorldFile, BoxesWallsAndTables) {
  const World w = parse_world(kTiny, "tiny.yaml");
  ASSERT_EQ(w.obstacles.size(), 12u);
  ASSERT_EQ(w.primitives.size(), 21u);
  for (std::size_t o = 0; o < w.obstacles.size(); ++o) {
    const Obstacle& ob = w.obstacles[o];
    for (int i = ob.first; i < ob.first + ob.count; ++i) {
      EXPECT_EQ(w.primitives[i].obstacle, static_cast<int>(o)) << ob.name;
    }
  }

  const Obstacle& crate = w.obstacles[0];
  EXPECT_EQ(crate.type, "box");
  EXPECT_EQ(crate.name, "crate");
  EXPECT_EQ(crate.line, line_of(kTiny, "{type: box"));
  ASSERT_EQ(crate.count, 1);
  const Primitive& b = w.primitives[crate.first];
  EXPECT_EQ(b.shape, Shape::box);
  expect_v3(b.c, 2, -3, 1.25, "crate c");
  expect_v3(b.h, 0.5, 1, 0.25, "crate h");
  EXPECT_NEAR(b.yaw, kPi / 2, 1e-6);
  EXPECT_NEAR(b.cos_yaw, 0, 1e-6);
  EXPECT_NEAR(b.sin_yaw, 1, 1e-6);
  EXPECT_EQ(b.material, 3);
  EXPECT_TRUE(b.collides);

  const Obstacle& bld = w.obstacles[1];
  EXPECT_EQ(bld.type, "building");
  EXPECT_EQ(bld.name, "building@" + std::to_string(line_of(kTiny, "{type: building")));
  expect_v3(w.primitives[bld.first].c, -6, 6, 2.5, "building c");
  expect_v3(w.primitives[bld.first].h, 2, 1.5, 1.5, "building h");

  const Obstacle& wall = w.obstacles[2];
  ASSERT_EQ(wall.count, 2);
  const Primitive& w0 = w.primitives[wall.first];
  const Primitive& w1 = w.primitives[wall.first + 1];
  expect_v3(w0.c, 2, -8, 1.5, "wall 0 c");
  expect_v3(w0.h, 2, 0.1, 0.5, "wall 0 h");
  EXPECT_NEAR(w0.yaw, 0, 1e-6);
  expect_v3(w1.c, 4, -6.5, 1.5, "wall 1 c");
  expect_v3(w1.h, 1.5, 0.1, 0.5, "wall 1 h");
  EXPECT_NEAR(w1.yaw, kPi / 2, 1e-6);
  EXPECT_EQ(w0.material, 3);

  const Obstacle& table = w.obstacles[5];
  EXPECT_EQ(table.type, "table");
  ASSERT_EQ(table.count, 5);
  const double legs[4][2] = {{5.45, -4.35}, {6.55, -4.35}, {6.55, -3.65}, {5.45, -3.65}};
  for (int i = 0; i < 4; ++i) {
    const Primitive& leg = w.primitives[table.first + i];
    EXPECT_EQ(leg.shape, Shape::box);
    expect_v3(leg.c, legs[i][0], legs[i][1], 1.35, "leg c");
    expect_v3(leg.h, 0.05, 0.05, 0.35, "leg h");
    EXPECT_EQ(leg.material, 6);
  }
  const Primitive& top = w.primitives[table.first + 4];
  expect_v3(top.c, 6, -4, 1.725, "top c");
  expect_v3(top.h, 0.6, 0.4, 0.025, "top h");
}

TEST(WorldFile, TreesBushesAndRows) {
  const World w = parse_world(kTiny, "tiny.yaml");
  ASSERT_EQ(w.obstacles.size(), 12u);
  const Obstacle& tree = w.obstacles[3];
  ASSERT_EQ(tree.count, 2);
  const Primitive& trunk = w.primitives[tree.first];
  const Primitive& crown = w.primitives[tree.first + 1];
  EXPECT_EQ(trunk.shape, Shape::cylinder);
  expect_v3(trunk.c, 8, 6, 3, "trunk c");  // trunk_len = 5 - 2/2 = 4
  expect_v3(trunk.h, 0.3, 0.3, 2, "trunk h");
  EXPECT_EQ(trunk.material, 5);
  EXPECT_TRUE(trunk.collides);
  EXPECT_EQ(crown.shape, Shape::ellipsoid);
  expect_v3(crown.c, 8, 6, 5, "crown c");
  expect_v3(crown.h, 1.5, 1.5, 1, "crown h");
  EXPECT_EQ(crown.material, 4);
  EXPECT_FALSE(crown.collides);  // its bottom is 3 m up

  const Obstacle& bush = w.obstacles[4];
  ASSERT_EQ(bush.count, 1);
  const Primitive& bp = w.primitives[bush.first];
  EXPECT_EQ(bp.shape, Shape::bush);
  expect_v3(bp.c, -2, 3, 1.6, "bush c");
  expect_v3(bp.h, 0.8, 0.8, 0.6, "bush h");
  EXPECT_FLOAT_EQ(bp.density, 0.4f);
  EXPECT_FLOAT_EQ(bp.leaf, 0.08f);
  EXPECT_EQ(bp.material, 4);

  // tree_row: 8 m at 4 m spacing without jitter gives trees at 0, 4 and 8 m.
  for (int k = 0; k < 3; ++k) {
    const Obstacle& o = w.obstacles[6 + k];
    EXPECT_EQ(o.type, "tree");
    EXPECT_EQ(o.name, "avenue#" + std::to_string(k));
    ASSERT_EQ(o.count, 2);
    expect_v3(w.primitives[o.first].c, -8 + 4 * k, -9, 2, "row trunk c");  // trunk_len 2
    expect_v3(w.primitives[o.first + 1].c, -8 + 4 * k, -9, 3, "row crown c");
    EXPECT_TRUE(w.primitives[o.first + 1].collides);  // its bottom is 1 m up
  }
  // scrub: bushes at 10, 11, 12 m, each moved by at most the jitter, each its own pattern.
  const std::string scrub = "scrub@" + std::to_string(line_of(kTiny, "{type: scrub"));
  for (int k = 0; k < 3; ++k) {
    const Obstacle& o = w.obstacles[9 + k];
    EXPECT_EQ(o.type, "bush");
    EXPECT_EQ(o.name, scrub + "#" + std::to_string(k));
    const Primitive& p = w.primitives[o.first];
    EXPECT_LE(std::abs(p.c.x - (10 + k)), 0.2f + 1e-5f);
    EXPECT_LE(std::abs(p.c.y + 9), 0.2f + 1e-5f);
    EXPECT_NE(p.seed, bp.seed);
  }
  EXPECT_NE(w.primitives[w.obstacles[9].first].seed, w.primitives[w.obstacles[10].first].seed);

  // Deterministic for a seed, different for another.
  const World again = parse_world(kTiny, "tiny.yaml");
  std::string other_text = kTiny;
  other_text.replace(other_text.find("seed: 7"), 7, "seed: 8");
  const World other = parse_world(other_text, "tiny.yaml");
  bool moved = false;
  for (int k = 9; k < 12; ++k) {
    const Primitive& a = w.primitives[w.obstacles[k].first];
    const Primitive& b = again.primitives[again.obstacles[k].first];
    const Primitive& c = other.primitives[other.obstacles[k].first];
    EXPECT_EQ(a.c.x, b.c.x);
    EXPECT_EQ(a.c.y, b.c.y);
    EXPECT_EQ(a.seed, b.seed);
    moved = moved || a.c.x != c.c.x || a.c.y != c.c.y;
  }
  EXPECT_TRUE(moved);
}

TEST(WorldFile, RegionsRouteLightingFaults) {
  const World w = parse_world(kTiny, "tiny.yaml");
  EXPECT_DOUBLE_EQ(w.start.x, -8);
  EXPECT_DOUBLE_EQ(w.start.y, 0);
  EXPECT_NEAR(w.start.yaw, kPi / 2, 1e-12);
  EXPECT_DOUBLE_EQ(w.goal.x, 8);
  ASSERT_EQ(w.regions.size(), 4u);
  EXPECT_EQ(w.regions[0].name, "goal");
  EXPECT_EQ(w.region("nowhere"), nullptr);

  const Region* goal = w.region("goal");
  ASSERT_NE(goal, nullptr);
  EXPECT_EQ(goal->type, Region::Type::circle);
  EXPECT_DOUBLE_EQ(goal->radius, 1.5);
  EXPECT_TRUE(goal->contains({9.4, 0}));
  EXPECT_FALSE(goal->contains({9.6, 0}));

  const Region* dead_end = w.region("dead_end");
  ASSERT_NE(dead_end, nullptr);
  EXPECT_TRUE(dead_end->contains({2, 6}));
  EXPECT_FALSE(dead_end->contains({5, 6}));
  EXPECT_FALSE(dead_end->contains({2, 9}));
  EXPECT_TRUE(dead_end->crossed({2, 4}, {2, 6}));  // entering an area crosses its boundary
  EXPECT_FALSE(dead_end->crossed({2, 6}, {3, 7}));

  const Region* pond = w.region("pond");
  ASSERT_NE(pond, nullptr);
  EXPECT_TRUE(pond->contains({-5, -5.5}));

  const Region* finish = w.region("finish");
  ASSERT_NE(finish, nullptr);
  EXPECT_EQ(finish->type, Region::Type::line);
  EXPECT_FALSE(finish->contains({9, 0}));
  EXPECT_TRUE(finish->crossed({8, 0}, {10, 0}));
  EXPECT_TRUE(finish->crossed({10, 1}, {8, 1}));
  EXPECT_FALSE(finish->crossed({8, 0}, {8.5, 0}));
  EXPECT_FALSE(finish->crossed({8, 3}, {10, 3}));  // past its end
  // Stopping exactly on the line and going on counts once, not twice or never.
  EXPECT_EQ(finish->crossed({8, 0}, {9, 0}) + finish->crossed({9, 0}, {10, 0}), 1);

  ASSERT_EQ(w.route.size(), 2u);
  EXPECT_DOUBLE_EQ(w.route[1].x, 8);
  EXPECT_FLOAT_EQ(w.lighting.sun_elevation_deg, 30);
  EXPECT_FLOAT_EQ(w.lighting.exposure, 1.2f);
  EXPECT_FLOAT_EQ(w.lighting.ambient, Lighting{}.ambient);

  ASSERT_EQ(w.faults.size(), 2u);
  EXPECT_EQ(w.faults[0].device, "camera");
  EXPECT_EQ(w.faults[0].kind, "drop");
  EXPECT_DOUBLE_EQ(w.faults[0].start_s, 10);
  EXPECT_DOUBLE_EQ(w.faults[0].duration_s, 2);
  EXPECT_DOUBLE_EQ(w.faults[0].probability, 0.5);
  EXPECT_EQ(w.faults[0].origin, "tiny.yaml:" + std::to_string(line_of(kTiny, "{device: camera")));
  EXPECT_TRUE(std::isinf(w.faults[1].duration_s));
  EXPECT_DOUBLE_EQ(w.faults[1].probability, 1.0);
}

TEST(WorldFile, MinimalDefaultsAndRoughness) {
  const World m = parse_world(kMinimal, "min.yaml");
  EXPECT_EQ(m.seed, 1u);
  EXPECT_TRUE(m.terrain.flat());
  EXPECT_DOUBLE_EQ(m.terrain.resolution, 0.5);
  EXPECT_TRUE(m.obstacles.empty());
  EXPECT_EQ(m.ground.at(5, 5), 0);
  EXPECT_DOUBLE_EQ(m.region("goal")->radius, 2.0);

  std::string text = kMinimal;
  text.insert(text.find("regions:"), "  roughness: {amplitude: 0.05, wavelength: 3.0}\n");
  const World a = parse_world(text, "r.yaml"), b = parse_world(text, "r.yaml");
  EXPECT_FALSE(a.terrain.flat());
  EXPECT_GE(a.terrain.min_z, -0.05f);
  EXPECT_LE(a.terrain.max_z, 0.05f);
  EXPECT_GT(a.terrain.max_z - a.terrain.min_z, 0.01f);
  EXPECT_EQ(a.terrain.z, b.terrain.z);
  text.insert(0, "seed: 2\n");
  EXPECT_NE(parse_world(text, "r.yaml").terrain.z, a.terrain.z);
}

// Parses `text`, expecting a yaml::Error at `line` for `path` whose message contains `what`.
void expect_error(const std::string& text, int line, const std::string& path,
                  const std::string& what) {
  try {
    parse_world(text, "bad.yaml");
    ADD_FAILURE() << "no error; expected " << what << "\n" << text;
  } catch (const yaml::Error& e) {
    EXPECT_EQ(e.file(), "bad.yaml") << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.path(), path) << e.what();
    const std::string prefix = "bad.yaml:" + std::to_string(line) + ": " + path + ": ";
    EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
    EXPECT_CONTAINS(e.what(), what);
  }
}

// kMinimal with `extra` appended (its first line is kExtra).
std::string with(const std::string& extra) {
  return std::string(kMinimal) + extra;
}
constexpr int kExtra = 8;  // first line after kMinimal

TEST(WorldFileErrors, UnknownKeySuggests) {
  std::string t = kMinimal;
  t.insert(t.find("regions:"), "  resolutoin: 0.25\n");
  expect_error(t, 5, "terrain.resolutoin", "did you mean 'resolution'");
  expect_error(with("lighting: {exposure: 1, sun_elevaton_deg: 20}\n"), kExtra,
               "lighting.sun_elevaton_deg", "did you mean 'sun_elevation_deg'");
  expect_error(with("obstacles:\n  - {type: box, at: [5, 5], size: [1, 1, 1], yaw: 3}\n"),
               kExtra + 1, "obstacles[0].yaw", "unknown key 'yaw'");
  expect_error(with("colour: red\n"), kExtra, "colour", "unknown key");
}

TEST(WorldFileErrors, MissingKey) {
  std::string t = kMinimal;
  t.erase(t.find("  goal:"));
  expect_error(t, 5, "regions", "missing key 'goal'");
  expect_error(with("obstacles:\n  - {type: tree, height: 4}\n"), kExtra + 1, "obstacles[0]",
               "missing key 'at'");
  expect_error(with("faults:\n  - {device: laser, kind: drop}\n"), kExtra + 1, "faults[0]",
               "missing key 'start'");
}

TEST(WorldFileErrors, WrongType) {
  std::string t = kMinimal;
  t.replace(t.find("[20, 10]"), 8, "[20, ten]");
  expect_error(t, 4, "terrain.size[1]", "expected a number");
  expect_error(with("seed: -3\n"), kExtra, "seed", ">= 0");
  expect_error(with("route: 5\n"), kExtra, "route", "points");
  expect_error(with("surfaces: {material: dirt}\n"), kExtra, "surfaces", "sequence");
}

TEST(WorldFileErrors, BadRange) {
  expect_error(with("obstacles:\n  - {type: bush, at: [5, 5], density: 1.5}\n"), kExtra + 1,
               "obstacles[0].density", "must be in (0, 1], got 1.5");
  expect_error(with("obstacles:\n  - {type: box, at: [5, 5], size: [1, 0, 1]}\n"), kExtra + 1,
               "obstacles[0].size[1]", "must be > 0");
  expect_error(with("faults:\n  - {device: laser, kind: drop, start: 0, probability: 2}\n"),
               kExtra + 1, "faults[0].probability", "[0, 1]");
  std::string t = kMinimal;
  t.insert(t.find("regions:"), "  resolution: -1\n");
  expect_error(t, 5, "terrain.resolution", "must be > 0");
  expect_error(with("materials:\n  mud: {albedo: [0.3, 1.2, 0.1]}\n"), kExtra + 1,
               "materials.mud.albedo[1]", "[0, 1]");
}

TEST(WorldFileErrors, UnknownMaterialAndType) {
  expect_error(with("surfaces:\n  - {material: gras, circle: [5, 5], radius: 1}\n"), kExtra + 1,
               "surfaces[0].material", "unknown material 'gras', did you mean 'grass'?");
  expect_error(with("obstacles:\n  - {type: box, at: [5, 5], size: [1, 1, 1], material: lava}\n"),
               kExtra + 1, "obstacles[0].material", "known: grass, gravel, dirt");
  expect_error(with("obstacles:\n  - {type: tre, at: [5, 5]}\n"), kExtra + 1, "obstacles[0].type",
               "unknown obstacle type 'tre', did you mean 'tree'?");
}

TEST(WorldFileErrors, BadFault) {
  expect_error(with("faults:\n  - {device: camra, kind: drop, start: 1}\n"), kExtra + 1,
               "faults[0].device", "valid: camera, laser, drive, pose, bumper");
  expect_error(with("faults:\n  - {device: drive, kind: drop, start: 1}\n"), kExtra + 1,
               "faults[0].kind", "valid for drive: fault, disconnect");
}

TEST(WorldFileErrors, OutsideTerrain) {
  expect_error(with("  pond: {circle: [25, 5], radius: 1}\n"), kExtra, "regions.pond.circle",
               "outside the terrain");
  expect_error(with("  finish: {line: [[5, 5], [5, 12]]}\n"), kExtra, "regions.finish.line[1]",
               "outside the terrain (x in [0, 20], y in [0, 10])");
  std::string t = kMinimal;
  t.replace(t.find("[18, 5]"), 7, "[18, -5]");
  expect_error(t, 7, "regions.goal.at", "outside the terrain");
  expect_error(with("obstacles:\n  - {type: tree, at: [30, 5]}\n"), kExtra + 1, "obstacles[0].at",
               "outside the terrain");
  expect_error(with("  odd: {circle: [5, 5]}\n"), kExtra, "regions.odd", "missing key 'radius'");
}

TEST(FaultArg, GoodForms) {
  FaultSpec f = parse_fault_arg("camera:freeze@10+2");
  EXPECT_EQ(f.device, "camera");
  EXPECT_EQ(f.kind, "freeze");
  EXPECT_DOUBLE_EQ(f.start_s, 10);
  EXPECT_DOUBLE_EQ(f.duration_s, 2);
  EXPECT_DOUBLE_EQ(f.probability, 1);
  EXPECT_DOUBLE_EQ(f.magnitude, 1);
  EXPECT_EQ(f.origin, "--fault");
  f = parse_fault_arg("laser:drop@0,p=0.3");
  EXPECT_DOUBLE_EQ(f.start_s, 0);
  EXPECT_TRUE(std::isinf(f.duration_s));
  EXPECT_DOUBLE_EQ(f.probability, 0.3);
  f = parse_fault_arg("drive:fault@20");
  EXPECT_EQ(f.kind, "fault");
  EXPECT_DOUBLE_EQ(f.start_s, 20);
  f = parse_fault_arg("pose:noise@1.5+0.5,x=3,p=1");
  EXPECT_DOUBLE_EQ(f.start_s, 1.5);
  EXPECT_DOUBLE_EQ(f.duration_s, 0.5);
  EXPECT_DOUBLE_EQ(f.magnitude, 3);
  f = parse_fault_arg("bumper:disconnect@1e+1");
  EXPECT_DOUBLE_EQ(f.start_s, 10);
}

TEST(FaultArg, BadForms) {
  const auto expect_bad = [](const std::string& arg, const std::string& what) {
    try {
      parse_fault_arg(arg);
      ADD_FAILURE() << arg << " parsed";
    } catch (const std::invalid_argument& e) {
      EXPECT_CONTAINS(e.what(), "'" + arg + "'");
      EXPECT_CONTAINS(e.what(), what);
    }
  };
  expect_bad("camera", "DEVICE:KIND@START");
  expect_bad("camera:drop", "DEVICE:KIND@START");
  expect_bad("camra:drop@1", "unknown device 'camra' (valid: camera, laser, drive, pose, bumper)");
  expect_bad("drive:drop@1", "valid for drive: fault, disconnect");
  expect_bad("bumper:noise@1", "valid for bumper: freeze, disconnect");
  expect_bad("camera:drop@soon", "START 'soon' is not a number");
  expect_bad("camera:drop@", "START");
  expect_bad("camera:drop@-1", "START must be >= 0");
  expect_bad("camera:drop@1+0", "DURATION must be > 0");
  expect_bad("camera:drop@1+x", "DURATION 'x'");
  expect_bad("laser:drop@0,p=1.5", "p must be in [0, 1]");
  expect_bad("laser:drop@0,q=1", "unknown option 'q=1'");
  expect_bad("laser:drop@0,p=0.1,p=0.2", "p= given twice");
  expect_bad("laser:noise@0,x=-1", "x must be >= 0");
}

TEST(FaultArg, KindTable) {
  for (const char* k : {"drop", "freeze", "noise", "disconnect"}) {
    EXPECT_TRUE(fault_kind_valid("camera", k));
    EXPECT_TRUE(fault_kind_valid("laser", k));
  }
  EXPECT_TRUE(fault_kind_valid("drive", "fault"));
  EXPECT_TRUE(fault_kind_valid("drive", "disconnect"));
  EXPECT_FALSE(fault_kind_valid("drive", "noise"));
  EXPECT_TRUE(fault_kind_valid("pose", "noise"));
  EXPECT_FALSE(fault_kind_valid("pose", "drop"));
  EXPECT_TRUE(fault_kind_valid("bumper", "freeze"));
  EXPECT_FALSE(fault_kind_valid("bumper", "drop"));
  EXPECT_FALSE(fault_kind_valid("camera", "fault"));
  EXPECT_FALSE(fault_kind_valid("radio", "drop"));
  EXPECT_FALSE(fault_kind_valid("camera", ""));
}

class ResolveWorld : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("nearfar_worlds_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    std::ofstream(dir_ / "course1.yaml") << kMinimal;
    std::ofstream(dir_ / "yard.yaml") << kMinimal;
    const char* old = std::getenv("NEARFAR_WORLDS");
    had_old_ = old != nullptr;
    if (had_old_) old_ = old;
    ::setenv("NEARFAR_WORLDS", dir_.c_str(), 1);
  }
  void TearDown() override {
    if (had_old_) {
      ::setenv("NEARFAR_WORLDS", old_.c_str(), 1);
    } else {
      ::unsetenv("NEARFAR_WORLDS");
    }
    std::filesystem::remove_all(dir_);
  }
  std::filesystem::path dir_;
  bool had_old_ = false;
  std::string old_;
};

TEST_F(ResolveWorld, NameFoundInEnvDir) {
  EXPECT_EQ(resolve_world("course1"), (dir_ / "course1.yaml").string());
  const World w = load_world(resolve_world("yard"));
  EXPECT_EQ(w.name, "bad");
  EXPECT_EQ(w.file, (dir_ / "yard.yaml").string());
}

TEST_F(ResolveWorld, PathsUsedAsGiven) {
  EXPECT_EQ(resolve_world("some/dir/x.yaml"), "some/dir/x.yaml");
  EXPECT_EQ(resolve_world("course1.yaml"), "course1.yaml");
  EXPECT_EQ(resolve_world("./course1"), "./course1");
}

TEST_F(ResolveWorld, NotFoundListsWhereAndWhat) {
  try {
    resolve_world("course9");
    ADD_FAILURE() << "found course9";
  } catch (const std::runtime_error& e) {
    EXPECT_CONTAINS(e.what(), "course9");
    EXPECT_CONTAINS(e.what(), dir_.string());
    EXPECT_CONTAINS(e.what(), "course1, yard");
  }
}

TEST(LoadWorld, MissingFileNamesIt) {
  try {
    load_world("/nonexistent/nowhere.yaml");
    ADD_FAILURE() << "loaded";
  } catch (const yaml::Error& e) {
    EXPECT_EQ(e.file(), "/nonexistent/nowhere.yaml");
  }
}

// Found by fuzz_world: one huge side passed the area bound and overflowed the cell count; a
// tiny terrain made a ground map with no cells that surfaces were then painted into.
TEST(WorldFileErrors, TerrainSidesAreBoundedOneByOne) {
  const std::string tail = "regions:\n  start: {pose: [0, 0, 0]}\n  goal: {at: [0, 0]}\n";
  expect_error(
      "name: long\nterrain: {origin: [0, 0], size: [1e12, 1e-12], resolution: 1e6}\n" + tail, 2,
      "terrain.size[0]", "each side must be in [1, 10000] m");
  expect_error("name: tiny\nterrain: {origin: [0, 0], size: [20, 1e-12], resolution: 0.5}\n" + tail,
               2, "terrain.size[1]", "each side must be in [1, 10000] m");
  expect_error("name: coarse\nterrain: {origin: [0, 0], size: [20, 10], resolution: 15}\n" + tail,
               2, "terrain.resolution", "must not exceed the terrain's shorter side");
}

}  // namespace
}  // namespace nearfar::sim
