// fuzz_world: the world-file loader (hal/sim/world.hpp parse_world) on arbitrary text.
// yaml::Error and std::invalid_argument are the expected ways to refuse it; any other exception
// escaping is a finding, as is any sanitizer report. Beyond crashes:
// - every yaml::Error names the file and a line inside the text (yaml_checks.hpp);
// - an accepted world is consistent: grids as large as their dimensions say, every material
//   index (ground cells, primitives) inside the material table, obstacles' primitive ranges
//   inside the primitive list, start, goal and route on the terrain, height bounds that are the
//   heights' bounds, finite numbers.
//
// Speed: the loader allows terrains of up to 1e8 ground cells and 2e7 height samples (for
// memory), and one such input takes seconds, which would starve the fuzzer. Inputs whose
// terrain section asks for more than kMaxGroundCells / kMaxSampleWork are skipped, judged from
// the YAML alone (the same arithmetic as the loader's own bound, so that an input that slips
// past the loader's bound still runs).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "hal/sim/world.hpp"
#include "nav/core/yaml.hpp"
#include "tests/fuzz/fuzz_check.hpp"
#include "tests/fuzz/yaml_checks.hpp"

namespace {

using nearfar::sim::World;
namespace yaml = nearfar::yaml;

const std::string kFile = "fuzz_world.yaml";
constexpr double kMaxGroundCells = 2e6;  // course1.yaml: 125 x 75 m = 0.94e6 cells of 0.1 m
constexpr double kMaxSampleWork = 4e6;   // height samples x (1 + hills)

bool within_budget(std::string_view text) {
  try {
    const yaml::Node root = yaml::parse(text, kFile);
    const yaml::Node* t = root.is_mapping() ? root.find("terrain") : nullptr;
    if (t == nullptr || !t->is_mapping()) return true;
    const yaml::Node* size = t->find("size");
    if (size == nullptr || !size->is_sequence() || size->size() != 2) return true;
    const double sx = (*size)[0].as_double(), sy = (*size)[1].as_double();
    if ((sx / 0.1) * (sy / 0.1) > kMaxGroundCells) return false;
    const double res = t->get("resolution", 0.5);
    if (!(res > 0)) return true;
    const double samples = (std::ceil(sx / res) + 1) * (std::ceil(sy / res) + 1);
    const yaml::Node* hills = t->find("hills");
    const double n_hills = hills != nullptr && hills->is_sequence() ? hills->size() : 0;
    return !(samples * (1 + n_hills) > kMaxSampleWork);
  } catch (const yaml::Error&) {
    return true;  // the loader refuses it the same way, quickly
  }
}

bool inside(const nearfar::sim::HeightField& t, double x, double y) {
  return x >= t.origin_x && x <= t.origin_x + (t.nx - 1) * t.resolution && y >= t.origin_y &&
         y <= t.origin_y + (t.ny - 1) * t.resolution;
}

bool finite3(const nearfar::sim::V3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

void check_world(const World& w) {
  FUZZ_CHECK(!w.name.empty() && w.file == kFile);
  const std::size_t n_mat = w.materials.size();
  FUZZ_CHECK(n_mat >= 1 && n_mat <= 255);

  const auto& t = w.terrain;
  FUZZ_CHECK(t.nx >= 2 && t.ny >= 2 && t.resolution > 0 && std::isfinite(t.resolution));
  FUZZ_CHECK(t.z.size() == static_cast<std::size_t>(t.nx) * static_cast<std::size_t>(t.ny));
  for (float z : t.z) FUZZ_CHECK(std::isfinite(z));
  const auto [lo, hi] = std::minmax_element(t.z.begin(), t.z.end());
  FUZZ_CHECK(t.min_z == *lo && t.max_z == *hi);
  FUZZ_CHECK(std::isfinite(t.max_slope) && t.max_slope >= 0);

  const auto& g = w.ground;
  FUZZ_CHECK(g.nx >= 1 && g.ny >= 1);
  FUZZ_CHECK(g.id.size() == static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny));
  FUZZ_CHECK(g.fallback < n_mat);
  for (std::uint8_t id : g.id) FUZZ_CHECK(id < n_mat);
  // Ground lookups clamp, so any point answers with a valid material.
  FUZZ_CHECK(g.at(w.start.x, w.start.y) < n_mat && g.at(-1e30, 1e30) < n_mat);

  for (const auto& p : w.primitives) {
    FUZZ_CHECK(p.material < n_mat && finite3(p.c) && finite3(p.h));
    FUZZ_CHECK(p.obstacle >= -1 && p.obstacle < static_cast<int>(w.obstacles.size()));
    FUZZ_CHECK(std::abs(p.cos_yaw * p.cos_yaw + p.sin_yaw * p.sin_yaw - 1.f) < 1e-3f);
  }
  for (const auto& o : w.obstacles) {
    FUZZ_CHECK(o.first >= 0 && o.count >= 0 &&
               static_cast<std::size_t>(o.first) + o.count <= w.primitives.size());
  }

  FUZZ_CHECK(inside(t, w.start.x, w.start.y) && std::isfinite(w.start.yaw));
  FUZZ_CHECK(inside(t, w.goal.x, w.goal.y));
  FUZZ_CHECK(w.region("goal") != nullptr);
  for (const auto& r : w.regions) {
    FUZZ_CHECK(!r.points.empty());
    for (const auto& p : r.points) FUZZ_CHECK(std::isfinite(p.x) && std::isfinite(p.y));
  }
  for (const auto& p : w.route) FUZZ_CHECK(inside(t, p.x, p.y));
  FUZZ_CHECK(w.route.empty() || w.route.size() >= 2);
  const auto& l = w.lighting;
  FUZZ_CHECK(std::isfinite(l.sun) && std::isfinite(l.ambient) && std::isfinite(l.exposure) &&
             l.exposure > 0);
  for (const auto& f : w.faults)
    FUZZ_CHECK(f.start_s >= 0 && f.probability >= 0 && f.probability <= 1);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (!within_budget(text)) return -1;  // -1: not added to the corpus
  try {
    check_world(nearfar::sim::parse_world(text, kFile));
  } catch (const yaml::Error& e) {
    nearfar::fuzz::check_error(e, text, kFile);
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
