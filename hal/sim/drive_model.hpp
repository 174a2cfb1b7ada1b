#pragma once
// The simulated differential drive: two speed-controlled wheels with an acceleration ramp, a
// CiA 402 style quick stop, encoders, and wheel slip on loose ground. Pure: no clock, no
// threads; the simulator calls step() with its dt and composes the returned motion onto the
// robot's true pose.
#include <cstdint>
#include <random>

#include "hal/drive_base.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::sim {

struct DriveParams {
  double track_m = 0.6;
  double max_speed_mps = 1.3;  // per wheel
  double max_accel_mps2 = 1.0;
  double quick_stop_decel_mps2 = 3.0;
  double encoder_ticks_per_m = 2000;
  // Relative 1-sigma spread of the slip fraction, drawn per wheel per step: the ground does not
  // give way evenly, so slip also turns the robot. No effect where slip == 0.
  double wheel_speed_noise = 0.01;
};

class DiffDriveModel {
 public:
  explicit DiffDriveModel(const DriveParams& params = {});

  const DriveParams& params() const { return p_; }

  // Wheel surface speed targets, clamped to +-max_speed. Ignored while quick-stopped (the drive
  // holds at rest until release_quick_stop()), as a CiA 402 drive in quick-stop ignores
  // velocity set-points. Clears blocked().
  void set_target(double left_mps, double right_mps);
  // Wheels driven by drives that run their own ramps (the CiA 402 emulators of --hal mixed):
  // the speeds are reached within the next step, whatever the ramp, and quick stop does not
  // apply (the drives do it). Clears blocked().
  void follow(double left_mps, double right_mps);
  // A normal (ramped) stop: the same as set_target(0, 0).
  void stop() { set_target(0.0, 0.0); }
  // Ramps both wheels to rest at quick_stop_decel and holds them there.
  void quick_stop();
  // Leaves quick stop with zero targets; the wheels stay at rest until the next set_target().
  void release_quick_stop();
  bool quick_stopped() const { return quick_stop_; }
  // A collision: the wheels stop dead (no ramp) and the targets are zeroed, so the robot does
  // not push on into the obstacle. blocked() stays true until the next set_target().
  void halt();
  bool blocked() const { return blocked_; }

  // Advances by dt seconds on ground that loses the fraction `slip` of the wheel travel.
  // Returns the robot's TRUE motion over the step in its frame at the start of the step (the
  // arc through the wheels' true travel, exact when the curvature is constant over the step,
  // which holds at constant speed and for ramps that keep the wheel speed ratio).
  Pose2 step(double dt, double slip, std::mt19937_64& rng);

  double target_left_mps() const { return target_l_; }
  double target_right_mps() const { return target_r_; }
  // Wheel rotation speeds (what the encoders measure; not over-ground speeds).
  double left_mps() const { return v_l_; }
  double right_mps() const { return v_r_; }
  // Cumulative encoder counts and the travel they represent (quantised to whole ticks).
  std::int64_t left_ticks() const;
  std::int64_t right_ticks() const;
  double left_m() const;
  double right_m() const;
  // The encoder odometry as the drive reports it (seq left 0 for the caller to count).
  hal::WheelOdometry odometry(std::int64_t stamp_ns) const;

 private:
  std::int64_t ticks(double travel_m) const;

  DriveParams p_;
  double target_l_ = 0.0, target_r_ = 0.0;
  double v_l_ = 0.0, v_r_ = 0.0;
  double enc_l_ = 0.0, enc_r_ = 0.0;  // exact wheel rotation travel, metres
  bool quick_stop_ = false;
  bool follow_ = false;  // speeds come from follow(): no ramp of our own
  bool blocked_ = false;
};

}  // namespace nearfar::sim
