// fuzz_config: the robot configuration reader (firmware/robot_config.hpp parse_robot_config) on
// arbitrary text. yaml::Error and std::invalid_argument are the expected ways to refuse it; any
// other exception escaping is a finding, as is any sanitizer report. Beyond crashes:
// - every yaml::Error names the file and a line inside the text (yaml_checks.hpp);
// - an accepted config passes the validate() checks the reader itself runs on what it fills,
//   and its numbers are finite; the devices section keeps its cross-field rules.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "firmware/robot_config.hpp"
#include "nav/fastod/fastod.hpp"
#include "nav/fusion/fusion.hpp"
#include "nav/fusion/laser_map.hpp"
#include "nav/fusion/vision_map.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/vfh/vfh_plus.hpp"
#include "tests/fuzz/fuzz_check.hpp"
#include "tests/fuzz/yaml_checks.hpp"

namespace {

using nearfar::firmware::RobotConfig;

const std::string kFile = "fuzz_robot.yaml";

// Also require what the stages themselves refuse at start-up (ground, FAST-OD, laser map): a
// config that loads but whose navigator then throws std::invalid_argument would give an error
// without FILE:LINE. robot_config.cpp runs the stages' validate() on their sections.
constexpr bool kRequireRunnable = true;

template <typename F>
bool passes(const F& validate) {
  try {
    validate();
    return true;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "accepted config refused later: %s\n", e.what());
    return false;
  }
}

void check_accepted(const RobotConfig& c) {
  const auto& near = c.nav.near;
  FUZZ_CHECK(passes([&] { nearfar::validate(near.vision); }));
  FUZZ_CHECK(passes([&] { nearfar::validate(near.fusion); }));
  FUZZ_CHECK(passes([&] { nearfar::validate(near.vfh); }));
  FUZZ_CHECK(passes([&] { c.nav.disparity.validate(); }));
  if (kRequireRunnable) {
    FUZZ_CHECK(passes([&] { nearfar::validate(c.nav.ground); }));
    FUZZ_CHECK(passes([&] { nearfar::validate(c.nav.fastod); }));
    FUZZ_CHECK(passes([&] { nearfar::validate(near.laser); }));
  }
  const auto& s = c.sim;
  for (double v : {s.camera.hfov_deg, s.camera.baseline_m, s.camera.height_m, s.drive.track_m,
                   s.drive.max_speed_mps, s.physics_dt_s, c.control.period_s,
                   c.nav.global_map.resolution_m, c.nav.astar.heuristic_weight})
    FUZZ_CHECK(std::isfinite(v) && v > 0);
  FUZZ_CHECK(c.loop.budget_ns > 0 && c.loop.poll_ns > 0 && c.supervisor_timeout_ns > 0 &&
             c.supervisor_clear_ns >= 0);
  // The devices section's own cross-field rules.
  const auto& drive = c.devices.drive;
  FUZZ_CHECK(drive.left_node_id != drive.right_node_id &&
             drive.left_node_id != drive.master_node_id &&
             drive.right_node_id != drive.master_node_id);
  FUZZ_CHECK(std::isfinite(drive.counts_per_m) && drive.counts_per_m > 0);
  FUZZ_CHECK(c.devices.laser.first_step <= c.devices.laser.last_step);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    check_accepted(nearfar::firmware::parse_robot_config(text, kFile));
  } catch (const nearfar::yaml::Error& e) {
    nearfar::fuzz::check_error(e, text, kFile);
  } catch (const std::invalid_argument&) {
    // A stage's own refusal that the reader passes on: expected, if less helpful than an Error.
  }
  return 0;
}
