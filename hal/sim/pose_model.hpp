#pragma once
// The pose a LAGR-style IMU + GPS filter reports, made from the true pose: a bias that wanders
// (random walk) and that GPS fixes pull back towards zero (an Ornstein-Uhlenbeck process with
// time constant correction_tau_s), plus white noise on every report. Pure: the caller passes dt.
#include <cstdint>
#include <random>

#include "hal/pose_source.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::sim {

struct PoseNoiseParams {
  double bias_walk_xy = 0.02;    // m/sqrt(s), per axis
  double bias_walk_yaw = 0.002;  // rad/sqrt(s)
  double white_xy = 0.03;        // m, per axis per report
  double white_yaw = 0.005;      // rad per report
  // Time constant of the GPS pull on the bias; +inf (or <= 0) = no GPS, the bias walks freely.
  double correction_tau_s = 30.0;
  // Multiplies every noise term (the `noise` fault). The filter does not know: reported sigma
  // stays what the nominal noise would give, as a filter fed bad GPS stays confident.
  double scale = 1.0;
};

class DriftingPose {
 public:
  explicit DriftingPose(const PoseNoiseParams& params = {});

  const PoseNoiseParams& params() const { return p_; }
  void set_scale(double scale) { p_.scale = scale; }
  // Bias and claimed variance back to zero (a filter re-initialised at a surveyed point).
  void reset();

  // Advances the bias by dt seconds and returns the report for the true pose `truth` (seq left
  // 0 for the caller to count).
  hal::PoseEstimate step(const Pose2& truth, double dt, std::int64_t stamp_ns,
                         std::mt19937_64& rng);

  // The current bias (reported minus true, before white noise), world frame.
  Pose2 bias() const { return {bx_, by_, byaw_}; }

 private:
  PoseNoiseParams p_;
  double bx_ = 0.0, by_ = 0.0, byaw_ = 0.0;
  double var_xy_ = 0.0, var_yaw_ = 0.0;  // nominal variance of the bias, per axis
};

}  // namespace nearfar::sim
