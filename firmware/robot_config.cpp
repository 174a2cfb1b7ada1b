#include "firmware/robot_config.hpp"

#include <cmath>
#include <filesystem>

#include "firmware/config_fields.hpp"
#include "firmware/shell/password.hpp"
#include "nav/core/yaml.hpp"

namespace nearfar::firmware {
namespace {

// nav.near: Kumar et al.'s fusion and VFH+ (--mode fused / laser).
void near_section(const yaml::Node& n, NearParams& p) {
  n.expect_keys(
      {"stereo_width", "picture_every", "laser_max_age_ms", "laser_range_m", "fusion", "vfh"});
  integer(n, "stereo_width", p.stereo_width, 80, 1280);
  integer(n, "picture_every", p.picture_every, 0, 100000);
  milliseconds(n, "laser_max_age_ms", p.laser_max_age_ns, 50, 5000);
  num(n, "laser_range_m", p.laser.max_range_m, 0.1, 60);
  try {
    validate(p.laser);
  } catch (const std::exception& e) {
    n.fail(e.what());
  }
  if (const yaml::Node* f = n.find("fusion")) {
    f->expect_keys({"range_tolerance_m", "range_m", "beta_min_per_m3", "beta_max_per_m3", "ground",
                    "ground_band_m", "min_obstacle_height_m"});
    num(*f, "ground_band_m", p.vision.ground_band_m, 0.0, 1.0);
    num(*f, "min_obstacle_height_m", p.vision.min_obstacle_height_m, 0.0, 2.0);
    num(*f, "range_tolerance_m", p.fusion.range_tolerance_m, 0.0, 5.0);
    num(*f, "range_m", p.vision.range_m, 0.5, 60);
    num(*f, "beta_min_per_m3", p.vision.beta_min_per_m3, 0.0, 1e6);
    num(*f, "beta_max_per_m3", p.vision.beta_max_per_m3, 0.0, 1e6);
    if (const yaml::Node* g = f->find("ground")) {
      const std::string v = g->as_string();
      if (v == "plane")
        p.vision.ground = GroundSource::plane;
      else if (v == "flat")
        p.vision.ground = GroundSource::flat;
      else
        g->fail("must be plane or flat, got '" + v + "'");
    }
    try {
      validate(p.vision);
      validate(p.fusion);
    } catch (const std::exception& e) {
      f->fail(e.what());
    }
  }
  if (const yaml::Node* v = n.find("vfh")) {
    v->expect_keys({"window_radius_m", "robot_radius_m", "safety_m", "tau_low", "tau_high",
                    "wide_valley_sectors", "mu_target", "mu_current", "mu_previous",
                    "max_speed_mps"});
    VfhParams& h = p.vfh;
    num(*v, "window_radius_m", h.window_radius_m, 0.5, 20);
    num(*v, "robot_radius_m", h.robot_radius_m, 0.05, 5);
    num(*v, "safety_m", h.safety_m, 0.0, 5);
    num(*v, "tau_low", h.tau_low, 0.0, 1e6);
    num(*v, "tau_high", h.tau_high, 0.0, 1e6);
    integer(*v, "wide_valley_sectors", h.wide_valley_sectors, 1, 72);
    num(*v, "mu_target", h.mu_target, 0.0, 100);
    num(*v, "mu_current", h.mu_current, 0.0, 100);
    num(*v, "mu_previous", h.mu_previous, 0.0, 100);
    num(*v, "max_speed_mps", h.max_speed_mps, 0.05, 5);
    try {
      validate(h);
    } catch (const std::exception& e) {
      v->fail(e.what());
    }
  }
}

// A relative file name in the config is relative to the config file, so that the shipped
// config names the shipped model wherever it is installed or checked out.
std::string relative_to(const std::string& base_dir, const std::string& path) {
  if (path.empty() || base_dir.empty() || std::filesystem::path(path).is_absolute()) return path;
  return (std::filesystem::path(base_dir) / path).lexically_normal().string();
}

// nav.farod: FAR-OD (--mode far / far-trained; firmware/farod_worker.hpp).
void farod_section(const yaml::Node& n, FarodConfig& p, const std::string& base_dir) {
  n.expect_keys({"model", "defaults", "trained_params", "width", "picture_every",
                 "lockstep_quantum_ms", "max_age_s", "epochs_per_frame", "learning_rate",
                 "weight_decay", "ring_per_class", "held_out_fraction", "window_stride",
                 "max_band_width", "min_period_ms"});
  text(n, "model", p.model);
  p.model = relative_to(base_dir, p.model);
  if (const yaml::Node* d = n.find("defaults"); d && !d->is_null())
    p.defaults = relative_to(base_dir, d->as_string());  // "" allowed: all-zero defaults
  text(n, "trained_params", p.trained_params);
  p.trained_params = relative_to(base_dir, p.trained_params);
  integer(n, "width", p.width, 80, 1280);
  integer(n, "picture_every", p.picture_every, 0, 100000);
  milliseconds(n, "lockstep_quantum_ms", p.lockstep_quantum_ns, 1, 1000);
  milliseconds(n, "min_period_ms", p.min_period_ns, 0, 10000);
  num(n, "max_age_s", p.farod.far_map.max_age_s, 0.1, 60);
  integer(n, "epochs_per_frame", p.farod.epochs_per_frame, 1, 100);
  double v = p.farod.classifier.learning_rate;
  num(n, "learning_rate", v, 0.0, 1.0);
  p.farod.classifier.learning_rate = static_cast<float>(v);
  v = p.farod.classifier.weight_decay;
  num(n, "weight_decay", v, 0.0, 100.0);
  p.farod.classifier.weight_decay = static_cast<float>(v);
  integer(n, "ring_per_class", p.farod.ring_per_class, 1, 100000);
  num(n, "held_out_fraction", p.farod.held_out_fraction, 0.0, 0.99);
  integer(n, "window_stride", p.farod.pyramid.window_stride, 1, 20);
  integer(n, "max_band_width", p.farod.pyramid.max_band_width, 0, 4096);
  try {
    validate(p.farod);
  } catch (const std::exception& e) {
    n.fail(e.what());
  }
}

// One reader for both entry points, so that a file and the same text in memory give the same
// config and the same errors.
RobotConfig from_root(const yaml::Node& root, RobotConfig c = {},
                      const std::string& base_dir = "") {
  if (root.is_null()) return c;
  if (!root.is_mapping()) root.fail("expected a mapping of sections");
  root.expect_keys(
      {"camera", "laser", "drive", "body", "sim", "control", "loop", "nav", "devices", "shell"});
  if (const yaml::Node* n = root.find("shell")) {
    n->expect_keys({"password_hash", "serial_baud", "unlock_timeout_s", "max_jog_s"});
    // "" is allowed: no password, a read-only shell.
    if (const yaml::Node* h = n->find("password_hash"); h && !h->is_null()) {
      c.shell.password_hash = h->as_string();
      if (!c.shell.password_hash.empty())
        if (const std::string why = shell::check_password_hash(c.shell.password_hash); !why.empty())
          h->fail(why);
    }
    integer(*n, "serial_baud", c.shell.serial_baud, 1200, 4000000);
    double s = static_cast<double>(c.shell.unlock_timeout_ns) * 1e-9;
    num(*n, "unlock_timeout_s", s, 10, 86400);
    c.shell.unlock_timeout_ns = static_cast<std::int64_t>(s * 1e9);
    s = static_cast<double>(c.shell.max_jog_ns) * 1e-9;
    num(*n, "max_jog_s", s, 0.1, 30);
    c.shell.max_jog_ns = static_cast<std::int64_t>(s * 1e9);
  }
  if (const yaml::Node* d = root.find("devices")) parse_device_config(*d, c.devices);
  auto& s = c.sim;
  if (const yaml::Node* n = root.find("camera")) {
    n->expect_keys({"width", "height", "hfov_deg", "baseline_m", "mount_x_m", "mount_y_m",
                    "height_m", "pitch_deg", "fps", "noise_sigma", "exposure_jitter",
                    "gain_mismatch"});
    integer(*n, "width", s.camera.width, 160, 640);
    integer(*n, "height", s.camera.height, 120, 480);
    num(*n, "hfov_deg", s.camera.hfov_deg, 20, 150);
    num(*n, "baseline_m", s.camera.baseline_m, 0.01, 2.0);
    num(*n, "mount_x_m", s.camera.mount_x_m, -2, 2);
    num(*n, "mount_y_m", s.camera.mount_y_m, -2, 2);
    num(*n, "height_m", s.camera.height_m, 0.1, 3);
    num(*n, "pitch_deg", s.camera.pitch_deg, -30, 60);
    num(*n, "fps", s.camera.fps, 1, 60);
    num(*n, "noise_sigma", s.camera.noise_sigma, 0, 50);
    num(*n, "exposure_jitter", s.camera.exposure_jitter, 0, 0.5);
    num(*n, "gain_mismatch", s.camera.gain_mismatch, -0.5, 0.5);
  }
  if (const yaml::Node* n = root.find("laser")) {
    n->expect_keys({"x_m", "height_m"});
    num(*n, "x_m", s.laser.mount.x, -2, 2);
    num(*n, "height_m", s.laser.mount.z, 0.05, 2);
  }
  if (const yaml::Node* n = root.find("drive")) {
    n->expect_keys({"track_m", "max_speed_mps", "max_accel_mps2", "quick_stop_decel_mps2",
                    "encoder_ticks_per_m"});
    num(*n, "track_m", s.drive.track_m, 0.1, 3);
    num(*n, "max_speed_mps", s.drive.max_speed_mps, 0.05, 10);
    num(*n, "max_accel_mps2", s.drive.max_accel_mps2, 0.05, 20);
    num(*n, "quick_stop_decel_mps2", s.drive.quick_stop_decel_mps2, 0.1, 50);
    num(*n, "encoder_ticks_per_m", s.drive.encoder_ticks_per_m, 10, 1e6);
  }
  if (const yaml::Node* n = root.find("body")) {
    n->expect_keys({"length_m", "width_m", "height_m", "clearance_m"});
    num(*n, "length_m", s.footprint.length, 0.1, 5);
    num(*n, "width_m", s.footprint.width, 0.1, 5);
    num(*n, "height_m", s.footprint.height, 0.1, 5);
    num(*n, "clearance_m", s.footprint.clearance, 0, 1);
  }
  // The planner's idea of the body is the simulator's: the ray corridors are as wide as the
  // robot, and a turn on the spot sweeps its corners.
  c.nav.rays.robot_half_width_m = 0.5 * s.footprint.width;
  c.nav.spin_radius_m = 0.5 * std::hypot(s.footprint.length, s.footprint.width);
  if (const yaml::Node* n = root.find("sim")) {
    n->expect_keys({"physics_dt_s", "compute_quantum_s"});
    num(*n, "physics_dt_s", s.physics_dt_s, 0.0005, 0.05);
    num(*n, "compute_quantum_s", s.compute_quantum_s, 0.0005, 1.0);
  }
  if (const yaml::Node* n = root.find("control")) {
    n->expect_keys({"period_s", "speed_mps", "lookahead_m", "pose_max_age_s"});
    num(*n, "period_s", c.control.period_s, 0.005, 1.0);
    num(*n, "speed_mps", c.control.speed_mps, 0.05, 5);
    num(*n, "lookahead_m", c.control.lookahead_m, 0.2, 20);
    num(*n, "pose_max_age_s", c.control.pose_max_age_s, 0.01, 10);
  }
  if (const yaml::Node* n = root.find("loop")) {
    n->expect_keys({"budget_ms", "camera_max_age_ms", "pose_max_age_ms", "poll_ms", "warmup_cycles",
                    "supervisor_timeout_ms", "supervisor_clear_ms"});
    milliseconds(*n, "budget_ms", c.loop.budget_ns, 10, 5000);
    milliseconds(*n, "camera_max_age_ms", c.loop.camera_max_age_ns, 10, 5000);
    milliseconds(*n, "pose_max_age_ms", c.loop.pose_max_age_ns, 10, 10000);
    milliseconds(*n, "poll_ms", c.loop.poll_ns, 1, 100);
    integer(*n, "warmup_cycles", c.loop.warmup_cycles, 1, 10000);
    milliseconds(*n, "supervisor_timeout_ms", c.supervisor_timeout_ns, 10, 5000);
    milliseconds(*n, "supervisor_clear_ms", c.supervisor_clear_ns, 0, 60000);
  }
  if (const yaml::Node* n = root.find("nav")) {
    n->expect_keys(
        {"fastod_width", "disparity", "ground", "fastod", "plan", "map", "near", "farod"});
    if (const yaml::Node* nr = n->find("near")) near_section(*nr, c.nav.near);
    if (const yaml::Node* fr = n->find("farod")) farod_section(*fr, c.nav.farod, base_dir);
    if (const yaml::Node* m = n->find("map")) {
      m->expect_keys({"resolution_m", "clear_rate"});
      num(*m, "resolution_m", c.nav.global_map.resolution_m, 0.05, 2.0);
      double clear = c.nav.global_map.clear_rate;
      num(*m, "clear_rate", clear, 0.01, 1.0);
      c.nav.global_map.clear_rate = static_cast<float>(clear);
    }
    integer(*n, "fastod_width", c.nav.fastod_width, 80, 640);
    if (const yaml::Node* d = n->find("disparity")) {
      d->expect_keys({"algorithm", "num_disparities", "block_size", "uniqueness"});
      if (const yaml::Node* a = d->find("algorithm")) {
        const std::string v = a->as_string();
        if (v == "rt_bm")
          c.nav.disparity.algo = DisparityParams::Algo::rt_bm;
        else if (v == "bm")
          c.nav.disparity.algo = DisparityParams::Algo::bm;
        else if (v == "sgbm")
          c.nav.disparity.algo = DisparityParams::Algo::sgbm;
        else
          a->fail("must be rt_bm, bm or sgbm, got '" + v + "'");
      }
      integer(*d, "num_disparities", c.nav.disparity.num_disparities, 16, 256);
      integer(*d, "block_size", c.nav.disparity.block_size, 1, 255);
      integer(*d, "uniqueness", c.nav.disparity.uniqueness, 0, 100);
      try {
        c.nav.disparity.validate();
      } catch (const std::exception& e) {
        d->fail(e.what());
      }
    }
    if (const yaml::Node* g = n->find("ground")) {
      g->expect_keys({"method", "inlier_threshold_m", "max_points", "track_frames"});
      integer(*g, "max_points", c.nav.ground.max_points, 0, 1000000);
      integer(*g, "track_frames", c.nav.ground.track_frames, 0, 1000);
      if (const yaml::Node* m = g->find("method")) {
        const std::string v = m->as_string();
        if (v == "hough")
          c.nav.ground.method = GroundParams::Method::hough;
        else if (v == "ransac")
          c.nav.ground.method = GroundParams::Method::ransac;
        else
          m->fail("must be hough or ransac, got '" + v + "'");
      }
      num(*g, "inlier_threshold_m", c.nav.ground.inlier_threshold_m, 0.005, 1.0);
      // The stage's own rules (found by fuzz_config: values the reader took, the stage refused
      // at start-up without a line number).
      try {
        validate(c.nav.ground);
      } catch (const std::exception& e) {
        g->fail(e.what());
      }
    }
    if (const yaml::Node* f = n->find("fastod")) {
      f->expect_keys({"range_m", "obstacle_min_height_m", "robot_height_m"});
      num(*f, "range_m", c.nav.fastod.range_m, 1, 20);
      num(*f, "obstacle_min_height_m", c.nav.fastod.obstacle_min_height_m, 0.02, 2);
      num(*f, "robot_height_m", c.nav.fastod.robot_height_m, 0.1, 5);
      try {
        validate(c.nav.fastod);
      } catch (const std::exception& e) {
        f->fail(e.what());
      }
    }
    if (const yaml::Node* pl = n->find("plan")) {
      pl->expect_keys({"max_speed_mps", "max_nodes", "heuristic_weight", "unknown_cost"});
      num(*pl, "max_speed_mps", c.nav.steering.max_speed_mps, 0.05, 5);
      integer(*pl, "max_nodes", c.nav.astar.max_nodes, 100, 1000000);
      num(*pl, "heuristic_weight", c.nav.astar.heuristic_weight, 1.0, 10.0);
      double unknown = c.nav.astar.unknown_cost;
      num(*pl, "unknown_cost", unknown, 0.0, 1.0);
      c.nav.astar.unknown_cost = static_cast<float>(unknown);
    }
  }
  return c;
}

}  // namespace

RobotConfig load_robot_config(const std::string& path) {
  if (path.empty()) return RobotConfig{};
  return from_root(yaml::load_file(path), {}, std::filesystem::path(path).parent_path().string());
}

RobotConfig parse_robot_config(std::string_view text, const std::string& name) {
  return from_root(yaml::parse(text, name));
}

RobotConfig apply_robot_config(RobotConfig base, std::string_view text, const std::string& name) {
  return from_root(yaml::parse(text, name), std::move(base));
}

}  // namespace nearfar::firmware

namespace nearfar::firmware {

RobotConfig apply_robot_config_file(RobotConfig base, const std::string& path) {
  if (path.empty() || !std::filesystem::exists(path)) return base;
  return from_root(yaml::load_file(path), std::move(base),
                   std::filesystem::path(path).parent_path().string());
}

}  // namespace nearfar::firmware
