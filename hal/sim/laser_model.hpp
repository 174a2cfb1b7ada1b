#pragma once
// The Hokuyo URG-04LX as the simulator measures it: a planar scanner whose mirror turns once per
// 100 ms, one range per SCIP step; each beam is taken at its own time, from where the robot is
// then, so a moving robot sees the world sheared across the scan as the real device does.
// Pure: the caller supplies the true trajectory and the random engine.
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include "hal/range_scanner.hpp"
#include "hal/sim/raycast.hpp"
#include "hal/sim/world.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::sim {

struct LaserParams {
  // SCIP steps: step s looks at (s - front_step) * 2 pi / steps_per_rev from the scanner's x.
  int first_step = 44, last_step = 725;
  int front_step = 384, steps_per_rev = 1024;
  double range_min_m = 0.02, range_max_m = 4.0;
  double revolution_s = 0.1;
  // 1-sigma range noise: noise_near_m up to noise_knee_m, noise_rel of the range beyond.
  double noise_near_m = 0.01, noise_knee_m = 1.0, noise_rel = 0.01;
  double noise_scale = 1.0;   // the `noise` fault's multiplier; 0 = exact ranges
  double quantum_m = 0.001;   // the device reports whole millimetres
  hal::ScannerMount mount{};  // robot frame; z above the ground under the robot

  int beams() const { return last_step - first_step + 1; }
  double angle_increment() const { return 2.0 * kPi / steps_per_rev; }
  double angle(int beam) const { return (first_step + beam - front_step) * angle_increment(); }
  // Time of beam `beam` after the start of the revolution (step 0), in ns (rounded).
  std::int64_t beam_offset_ns(int beam) const;
};

// The robot's TRUE world pose at time t (ns); called once per beam, in time order.
using PoseAt = std::function<Pose2(std::int64_t t_ns)>;

class LaserModel {
 public:
  explicit LaserModel(const LaserParams& params = {});

  const LaserParams& params() const { return p_; }
  void set_noise_scale(double scale) { p_.noise_scale = scale; }

  // One revolution starting (step 0) at t0_ns. Fills every field of `out` but seq; stamp_ns is
  // the time of beam 0 and time_increment_ns the per-step time rounded to whole ns (the exact
  // 97656.25 ns is used for the poses). Ranges per REP-117: no return within range_max -> +inf,
  // closer than range_min -> -inf. Beams are horizontal in the robot frame (the robot model is
  // planar: no pitch or roll on slopes), from the mount point at terrain(robot) + mount.z.
  void scan(const World& world, const PrimitiveIndex& index, const PoseAt& pose_at,
            std::int64_t t0_ns, std::mt19937_64& rng, hal::RangeScan& out) const;

 private:
  LaserParams p_;
  mutable std::vector<int> candidates_;  // reused between scans; the model is not thread-safe
};

}  // namespace nearfar::sim
