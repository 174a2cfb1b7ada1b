#include "hal/sim/laser_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nearfar::sim {
namespace {

// Our own Box-Muller on raw engine output: std::normal_distribution differs between standard
// libraries, and runs must replay bit for bit from a seed.
double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}
double gaussian(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform01(rng);  // (0, 1]: log stays finite
  const double u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

// How far the robot can get from its beam-0 position during one revolution, with room to spare
// (1.3 m/s for 0.1 s is 0.13 m).
constexpr double kMotionMargin_m = 0.5;

}  // namespace

std::int64_t LaserParams::beam_offset_ns(int beam) const {
  return std::llround((first_step + beam) * revolution_s * 1e9 / steps_per_rev);
}

LaserModel::LaserModel(const LaserParams& params) : p_(params) {}

void LaserModel::scan(const World& world, const PrimitiveIndex& index, const PoseAt& pose_at,
                      std::int64_t t0_ns, std::mt19937_64& rng, hal::RangeScan& out) const {
  const int n = std::min(p_.beams(), hal::RangeScan::kMaxBeams);
  out.stamp_ns = t0_ns + p_.beam_offset_ns(0);
  out.time_increment_ns = std::llround(p_.revolution_s * 1e9 / p_.steps_per_rev);
  out.angle_min = static_cast<float>(p_.angle(0));
  out.angle_increment = static_cast<float>(p_.angle_increment());
  out.range_min = static_cast<float>(p_.range_min_m);
  out.range_max = static_cast<float>(p_.range_max_m);
  out.count = n;

  const hal::ScannerMount& m = p_.mount;
  const Pose2 mount{m.x, m.y, m.yaw};
  Pose2 robot = pose_at(out.stamp_ns);
  // One index query for the whole revolution; the beams' origins stay inside the margin.
  const double reach = p_.range_max_m + kMotionMargin_m + std::hypot(m.x, m.y);
  candidates_.clear();
  index.query(robot.x - reach, robot.y - reach, robot.x + reach, robot.y + reach, candidates_);

  const float t_max = static_cast<float>(p_.range_max_m);
  for (int i = 0; i < n; ++i) {
    if (i > 0) robot = pose_at(t0_ns + p_.beam_offset_ns(i));
    const Pose2 sensor = robot.compose(mount);
    const double ground = world.terrain.height(robot.x, robot.y);
    const double a = sensor.yaw + p_.angle(i);
    Ray ray;
    ray.o = {static_cast<float>(sensor.x), static_cast<float>(sensor.y),
             static_cast<float>(ground + m.z)};
    ray.d = {static_cast<float>(std::cos(a)), static_cast<float>(std::sin(a)), 0.f};
    // Drawn for every beam so that one beam's return does not shift the next beams' noise.
    const double z = gaussian(rng);
    Hit hit;
    float range = std::numeric_limits<float>::infinity();
    if (raycast(world, candidates_, ray, t_max, hit)) {
      const double r = hit.t;
      const double sigma = r <= p_.noise_knee_m ? p_.noise_near_m : p_.noise_rel * r;
      double measured = r + p_.noise_scale * sigma * z;
      if (p_.quantum_m > 0.0) measured = std::round(measured / p_.quantum_m) * p_.quantum_m;
      // Noise does not turn a return into "nothing there", nor push it past the device's limit.
      measured = std::min(measured, p_.range_max_m);
      range = measured < p_.range_min_m ? -std::numeric_limits<float>::infinity()
                                        : static_cast<float>(measured);
    }
    out.ranges[static_cast<std::size_t>(i)] = range;
  }
}

}  // namespace nearfar::sim
