#include "nav/plan/maneuver.hpp"

#include <cmath>
#include <stdexcept>

namespace nearfar {

Maneuver::Maneuver(const ManeuverParams& params) : p_(params) {
  if (p_.blocked_frames < 0 || !(p_.backup_m >= 0) || !(p_.backup_speed_mps > 0) ||
      !(p_.backup_timeout_s > 0) || !(p_.turn_rad >= 0) || !(p_.turn_rate_radps > 0) ||
      !(p_.turn_timeout_s > 0))
    throw std::invalid_argument(
        "maneuver: blocked_frames, backup_m, turn_rad must be >= 0; speeds, rates and timeouts "
        "> 0");
}

void Maneuver::reset() {
  state_ = ManeuverState::drive;
  blocked_ = 0;
}

void Maneuver::enter(ManeuverState s, std::int64_t stamp_ns, const Pose2& odom) {
  state_ = s;
  since_ns_ = stamp_ns;
  from_ = odom;
  blocked_ = 0;
}

void Maneuver::bumped(std::int64_t stamp_ns, const Pose2& odom, double turn_sign) {
  if (state_ == ManeuverState::back_up) return;
  turn_sign_ = turn_sign < 0 ? -1.0 : 1.0;
  enter(ManeuverState::back_up, stamp_ns, odom);
}

DriveDecision Maneuver::update(const DriveDecision& d, std::int64_t stamp_ns, const Pose2& odom) {
  const double elapsed = 1e-9 * static_cast<double>(stamp_ns - since_ns_);
  if (state_ == ManeuverState::drive) {
    if (!d.blocked) {
      blocked_ = 0;
      return d;
    }
    if (++blocked_ <= p_.blocked_frames) return d;
    // Turn, after backing up, the way the blocked decision was already turning.
    turn_sign_ = d.turn_rate_radps < 0 ? -1.0 : 1.0;
    enter(ManeuverState::back_up, stamp_ns, odom);
  } else if (state_ == ManeuverState::back_up) {
    if (std::hypot(odom.x - from_.x, odom.y - from_.y) >= p_.backup_m ||
        elapsed >= p_.backup_timeout_s)
      enter(ManeuverState::turn, stamp_ns, odom);
  } else if (std::abs(wrap_angle(odom.yaw - from_.yaw)) >= p_.turn_rad ||
             elapsed >= p_.turn_timeout_s) {
    enter(ManeuverState::drive, stamp_ns, odom);
    return d;
  }
  DriveDecision out;
  out.blocked = true;
  if (state_ == ManeuverState::back_up) {
    out.speed_mps = -p_.backup_speed_mps;
  } else {
    out.turn_rate_radps = turn_sign_ * p_.turn_rate_radps;
  }
  return out;
}

}  // namespace nearfar
