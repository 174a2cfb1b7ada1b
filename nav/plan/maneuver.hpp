#pragma once
// Getting out of dead ends. The ray fan only looks forward, so a robot facing a wall with no
// free ray cannot plan its way out: turning in place first (Steering's blocked decision), and
// when that has not freed a ray for a while, backing up and turning away. Times come in as
// stamps and distances from odometry, so the state machine is pure and replayable.
#include <cstdint>

#include "nav/core/geometry.hpp"
#include "nav/plan/steering.hpp"

namespace nearfar {

struct ManeuverParams {
  int blocked_frames = 10;  // blocked for more frames than this in a row: back up
  double backup_m = 1.0;
  double backup_speed_mps = 0.3;
  double backup_timeout_s = 8.0;    // give up backing (stuck wheels) after this long
  double turn_rad = deg2rad(90.0);  // then turn this far in place...
  double turn_rate_radps = 0.8;
  double turn_timeout_s = 8.0;  // ...or for at most this long
};

enum class ManeuverState { drive, back_up, turn };

class Maneuver {
 public:
  explicit Maneuver(const ManeuverParams& params = {});
  const ManeuverParams& params() const { return p_; }
  ManeuverState state() const { return state_; }

  // The command for this frame: the steering decision itself while driving (including its
  // in-place turn when blocked), or the back-up / turn command. odom is the robot's pose in
  // any frame that is continuous over a few seconds (odometry).
  DriveDecision update(const DriveDecision& d, std::int64_t stamp_ns, const Pose2& odom);
  // The bumper hit something the eyes missed: back up now, then turn (+1 left, -1 right).
  void bumped(std::int64_t stamp_ns, const Pose2& odom, double turn_sign);
  void reset();

 private:
  void enter(ManeuverState s, std::int64_t stamp_ns, const Pose2& odom);

  ManeuverParams p_;
  ManeuverState state_ = ManeuverState::drive;
  int blocked_ = 0;
  double turn_sign_ = 1.0;
  std::int64_t since_ns_ = 0;
  Pose2 from_;
};

}  // namespace nearfar
