#include "hal/sim/drive_model.hpp"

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

// sin(x)/x without the 0/0.
double sinc(double x) {
  return std::fabs(x) < 1e-4 ? 1.0 - x * x / 6.0 : std::sin(x) / x;
}

// A counter of whole ticks (floor, also backwards). The slack keeps summed float travel that
// should land on a tick edge (2.5 m = 5000 ticks) from reading one tick short.
constexpr double kTickSlack = 1e-6;

}  // namespace

std::int64_t DiffDriveModel::ticks(double travel_m) const {
  return static_cast<std::int64_t>(std::floor(travel_m * p_.encoder_ticks_per_m + kTickSlack));
}

DiffDriveModel::DiffDriveModel(const DriveParams& params) : p_(params) {}

void DiffDriveModel::set_target(double left_mps, double right_mps) {
  blocked_ = false;
  if (quick_stop_) return;
  target_l_ = std::clamp(left_mps, -p_.max_speed_mps, p_.max_speed_mps);
  target_r_ = std::clamp(right_mps, -p_.max_speed_mps, p_.max_speed_mps);
}

void DiffDriveModel::follow(double left_mps, double right_mps) {
  blocked_ = false;
  follow_ = true;
  quick_stop_ = false;
  target_l_ = std::clamp(left_mps, -p_.max_speed_mps, p_.max_speed_mps);
  target_r_ = std::clamp(right_mps, -p_.max_speed_mps, p_.max_speed_mps);
}

void DiffDriveModel::quick_stop() {
  quick_stop_ = true;
  target_l_ = target_r_ = 0.0;
}

void DiffDriveModel::release_quick_stop() {
  quick_stop_ = false;
  target_l_ = target_r_ = 0.0;
}

void DiffDriveModel::halt() {
  v_l_ = v_r_ = 0.0;
  target_l_ = target_r_ = 0.0;
  blocked_ = true;
}

Pose2 DiffDriveModel::step(double dt, double slip, std::mt19937_64& rng) {
  if (!(dt > 0.0)) return {};
  const double rate = follow_       ? std::numeric_limits<double>::infinity()
                      : quick_stop_ ? p_.quick_stop_decel_mps2
                                    : p_.max_accel_mps2;
  const double dl = target_l_ - v_l_, dr = target_r_ - v_r_;
  const double change = std::max(std::fabs(dl), std::fabs(dr));
  // Both wheels change in proportion, so that they reach their targets together: from rest (or
  // down to rest) the speed ratio, and with it the curvature, stays constant.
  double travel_l, travel_r;
  if (change == 0.0) {
    travel_l = v_l_ * dt;
    travel_r = v_r_ * dt;
  } else if (change <= rate * dt) {
    const double t_ramp = change / rate;
    travel_l = (v_l_ + 0.5 * dl) * t_ramp + target_l_ * (dt - t_ramp);
    travel_r = (v_r_ + 0.5 * dr) * t_ramp + target_r_ * (dt - t_ramp);
    v_l_ = target_l_;
    v_r_ = target_r_;
  } else {
    const double k = rate * dt / change;
    const double l1 = v_l_ + k * dl, r1 = v_r_ + k * dr;
    travel_l = 0.5 * (v_l_ + l1) * dt;
    travel_r = 0.5 * (v_r_ + r1) * dt;
    v_l_ = l1;
    v_r_ = r1;
  }
  enc_l_ += travel_l;
  enc_r_ += travel_r;

  // Always draw, so that the random stream does not depend on the surface.
  const double n_l = p_.wheel_speed_noise * gaussian(rng);
  const double n_r = p_.wheel_speed_noise * gaussian(rng);
  const double true_l = travel_l * (1.0 - slip * (1.0 + n_l));
  const double true_r = travel_r * (1.0 - slip * (1.0 + n_r));

  const double dyaw = (true_r - true_l) / p_.track_m;
  const double ds = 0.5 * (true_l + true_r);
  // The chord of the arc, at half the heading change.
  const double chord = ds * sinc(0.5 * dyaw);
  return {chord * std::cos(0.5 * dyaw), chord * std::sin(0.5 * dyaw), dyaw};
}

std::int64_t DiffDriveModel::left_ticks() const {
  return ticks(enc_l_);
}
std::int64_t DiffDriveModel::right_ticks() const {
  return ticks(enc_r_);
}
double DiffDriveModel::left_m() const {
  return static_cast<double>(left_ticks()) / p_.encoder_ticks_per_m;
}
double DiffDriveModel::right_m() const {
  return static_cast<double>(right_ticks()) / p_.encoder_ticks_per_m;
}

hal::WheelOdometry DiffDriveModel::odometry(std::int64_t stamp_ns) const {
  hal::WheelOdometry o;
  o.stamp_ns = stamp_ns;
  o.left_m = left_m();
  o.right_m = right_m();
  o.left_mps = v_l_;
  o.right_mps = v_r_;
  return o;
}

}  // namespace nearfar::sim
