#include "hal/sim/pose_model.hpp"

#include <cmath>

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

}  // namespace

DriftingPose::DriftingPose(const PoseNoiseParams& params) : p_(params) {}

void DriftingPose::reset() {
  bx_ = by_ = byaw_ = 0.0;
  var_xy_ = var_yaw_ = 0.0;
}

hal::PoseEstimate DriftingPose::step(const Pose2& truth, double dt, std::int64_t stamp_ns,
                                     std::mt19937_64& rng) {
  if (!(dt > 0.0)) dt = 0.0;
  const double tau = p_.correction_tau_s;
  const bool gps = tau > 0.0 && std::isfinite(tau);
  // Exact discretisation of db = -b/tau dt + sigma dW, so the statistics do not depend on dt:
  // b' = a b + sigma sqrt(g) N with a = exp(-dt/tau), g = tau/2 (1 - a^2); g -> dt without GPS.
  const double a = gps ? std::exp(-dt / tau) : 1.0;
  const double g = gps ? 0.5 * tau * (1.0 - a * a) : dt;
  const double sg = std::sqrt(g);
  const double s = p_.scale;
  // Always draw all six normals (in this order), so the random stream does not depend on the
  // parameters.
  double n[6];
  for (double& v : n) v = gaussian(rng);
  bx_ = a * bx_ + s * p_.bias_walk_xy * sg * n[0];
  by_ = a * by_ + s * p_.bias_walk_xy * sg * n[1];
  byaw_ = a * byaw_ + s * p_.bias_walk_yaw * sg * n[2];
  var_xy_ = a * a * var_xy_ + p_.bias_walk_xy * p_.bias_walk_xy * g;
  var_yaw_ = a * a * var_yaw_ + p_.bias_walk_yaw * p_.bias_walk_yaw * g;

  hal::PoseEstimate e;
  e.stamp_ns = stamp_ns;
  e.pose.x = truth.x + bx_ + s * p_.white_xy * n[3];
  e.pose.y = truth.y + by_ + s * p_.white_xy * n[4];
  e.pose.yaw = wrap_angle(truth.yaw + byaw_ + s * p_.white_yaw * n[5]);
  e.sigma_xy_m = std::sqrt(var_xy_ + p_.white_xy * p_.white_xy);
  e.sigma_yaw_rad = std::sqrt(var_yaw_ + p_.white_yaw * p_.white_yaw);
  return e;
}

}  // namespace nearfar::sim
