#include "firmware/navigator.hpp"

#include <algorithm>
#include <cmath>

#include "hal/clock.hpp"

namespace nearfar::firmware {

namespace {

// A remembered obstacle counts (brought back into the vehicle map, or keeping the robot from
// turning on the spot) when the global map is at least this sure of it.
constexpr float kTrustedMemory = 0.5f;

// Vision: the fan's rays in the camera's view end at ground nobody has seen, from a range step
// past where the camera's view of the ground begins (1.58 m for the shipped mount); the robot
// turns to look along the others before it drives them. Fused and laser: VFH+ on the laser's
// 240-degree grid does the tactics, and the fan only aims it. A camera that never sees the
// ground (its bottom row level or up) leaves the rule off: every ray would end at 0 m.
RayCastParams fan_params(const NavParams& p, const StereoCalibration& camera) {
  RayCastParams r = p.rays;
  const double from = seen_ground_from_m(camera);
  if (p.near.mode == NearMode::vision && camera.fx > 0 && from > 0) {
    r.seen_from_m = from + p.vehicle_map.range_step_m;
    r.view_half_deg = 0.5 * hfov_deg(camera);
  }
  return r;
}

}  // namespace

Navigator::Navigator(const NavParams& params, const StereoCalibration& camera, Vec2 goal_world)
    : p_(params),
      goal_(goal_world),
      rect_(camera,
            params.near.mode == NearMode::fused ? params.near.stereo_width : params.fastod_width),
      disparity_(params.disparity, {rect_.calibration().width, rect_.calibration().height}),
      // Points only as far as anyone reads them: the ground fit and FAST-OD (horizontal ranges;
      // the builder's is along the optical axis, hence the margin).
      cloud_builder_(rect_.calibration(), 1,
                     1.2 * std::max(params.ground.max_range_m, params.fastod.range_m)),
      ground_est_(params.ground, rect_.calibration()),
      fastod_(params.fastod, params.vehicle_map),
      vmap_(params.vehicle_map),
      gmap_(params.global_map),
      caster_(fan_params(params, camera)),
      astar_(params.astar),
      steering_(params.steering),
      maneuver_(params.maneuver) {
  const StereoCalibration& c = rect_.calibration();
  left_.create(c.height, c.width, CV_8UC3);
  right_.create(c.height, c.width, CV_8UC3);
  disp_.create(c.height, c.width, CV_32F);
  cloud_.reserve(cloud_builder_.max_points({c.width, c.height}));
  if (p_.near.mode != NearMode::vision) {
    near_ = std::make_unique<NearRange>(p_.near, c, p_.laser_mount, p_.vehicle_map);
    pictures_.prepare([&](FusionSnapshot& s) { near_->prepare(s, {c.width, c.height}); });
  }
  if (p_.farod.mode != FarodMode::off) {
    far_ =
        std::make_unique<FarodWorker>(p_.farod, camera, p_.vehicle_map, c.width, cloud_.capacity());
    moved_ = VehicleMap(p_.vehicle_map);
    merged_ = VehicleMap(p_.vehicle_map);
  }
}

VehicleMap* Navigator::far_merge(std::int64_t now_ns, bool pose_ok) {
  const FarodResult* r = far_->latest();
  if (!r) return &vmap_;
  move_map(r->map, vmap_.pose, moved_);
  merge_ = merge_near_far(vmap_, moved_, now_ns, p_.farod.farod.far_map, merged_);
  if (merge_.dropped) {
    ++stale_frames_;
    far_->count_dropped();
  }
  if (far_new_) {
    // Once per far map, at its own pose: written every frame, the same evidence would count
    // fifteen times over in the global map's running average.
    far_new_ = false;
    if (!merge_.dropped && pose_ok) gmap_.write(r->map, r->map.pose, MapLayer::kFar);
  }
  return merge_.dropped ? &vmap_ : &merged_;
}

void Navigator::far_view(FarodView& v) const {
  v.running = far_ != nullptr;
  if (!far_) return;
  v.mode = p_.farod.mode;
  v.status = far_->status();
  v.offered = far_->offered();
  const std::uint64_t seen = v.status.frames + 1;  // + the one in hand or waiting
  v.overwritten = v.offered > seen ? v.offered - seen : 0;
  v.stale_frames = stale_frames_;
  v.far_age_ms = far_->latest() ? merge_.far_age_ms : -1.0;
  v.far_used = far_->latest() && !merge_.dropped;
}

DriveDecision Navigator::avoid(DriveDecision d, double goal_bearing, bool pose_ok) {
  const double yaw_change = pose_ok ? wrap_angle(last_pose_.yaw - last_yaw_) : 0.0;
  last_yaw_ = last_pose_.yaw;
  // The planner's ray when it has one; the goal's bearing when the fan is blocked.
  const double target = d.blocked ? goal_bearing : d.heading_rad;
  const VfhResult v = near_->steer(target, last_speed_mps_, yaw_change);
  DriveDecision out = d;
  if (v.blocked) {
    // Every direction closed: turn on the spot towards the target, as the fan does.
    out.blocked = true;
    out.speed_mps = 0.0;
    out.curvature = 0.0;
    out.turn_rate_radps = target < 0 ? -p_.steering.turn_rate_radps : p_.steering.turn_rate_radps;
    return out;
  }
  out.blocked = false;
  out.heading_rad = v.direction_rad;
  out.speed_mps = v.speed_mps;
  out.curvature = std::clamp(2.0 * std::sin(v.direction_rad) / p_.near.lookahead_m,
                             -p_.steering.max_curvature, p_.steering.max_curvature);
  // VFH+ stops to turn sharply: a differential drive turns on the spot.
  out.turn_rate_radps =
      v.direction_rad < 0 ? -p_.steering.turn_rate_radps : p_.steering.turn_rate_radps;
  if (std::abs(v.direction_rad) < 0.05 && out.speed_mps <= 0.0) out.turn_rate_radps = 0.0;
  return out;
}

void Navigator::remember(const Pose2& pose, VehicleMap& into) {
  const double reach = p_.rays.max_range_m;
  const float lethal = p_.rays.lethal_cost;
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  for (int a = 0; a < vmap_.angles(); ++a) {
    for (int r = 0; r < vmap_.ranges() && vmap_.range_of(r) <= reach; ++r) {
      if (into.confidence(a, r) >= 0.3f) continue;  // the eyes see it: trust them
      const Vec2 v = vmap_.centre_of(a, r);
      int ix, iy;
      if (!gmap_.cell_of(pose.x + c * v.x - s * v.y, pose.y + s * v.x + c * v.y, ix, iy)) continue;
      if (gmap_.cost(ix, iy) >= lethal && gmap_.confidence(ix, iy) >= kTrustedMemory)
        into.write(a, r, gmap_.cost(ix, iy), gmap_.confidence(ix, iy) * p_.memory_confidence);
    }
  }
}

DriveDecision Navigator::drive(double goal_bearing, NavOutput& out) {
  // Tactics from the vehicle map (the eyes), strategy from the global map (the memory).
  caster_.cast(*plan_, fan_);
  const auto decide = [&](bool looked_only) {
    steering_.candidates(fan_, last_pose_, candidates_, looked_only);
    int chosen = -1;
    out.plan_reached = false;
    if (candidates_.count > 0) {
      const PlanResult plan = astar_.plan(gmap_, candidates_.points(), candidates_.costs(), goal_);
      chosen = plan.best_start;
      out.plan_reached = plan.reached;
    }
    return steering_.decide(fan_, candidates_, chosen, goal_bearing);
  };
  DriveDecision d = decide(false);
  const bool look = !d.blocked && d.ray >= 0 && fan_.ray[d.ray].unlooked;
  // Turning on the spot sweeps the body's corners round a circle the ray corridors never
  // checked. Measured on course2 (fast, seed 5): a turn to look up the next leg, 0.5 m from the
  // bush at the corner, pinned the robot's front corner in it for the rest of the run. Where the
  // memory knows an obstacle within that circle, the robot drives what it can see instead, and
  // with nothing in view it holds still as blocked, so that Maneuver backs it out.
  if (look &&
      gmap_.obstacle_within({last_pose_.x, last_pose_.y}, p_.spin_radius_m + p_.rays.margin_m,
                            p_.rays.lethal_cost, kTrustedMemory)) {
    d = decide(true);
    if (d.blocked) d.turn_rate_radps = 0.0;
  }
  return d;
}

void Navigator::mark_bump(const Pose2& pose) {
  // A strip as wide as the robot, just ahead of its bumper, becomes a known obstacle.
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  const double res = gmap_.resolution();
  for (double y = -0.45; y <= 0.45; y += res * 0.5) {
    for (double x = p_.bumper_ahead_m; x <= p_.bumper_ahead_m + 0.3; x += res * 0.5) {
      int ix, iy;
      if (gmap_.cell_of(pose.x + c * x - s * y, pose.y + s * x + c * y, ix, iy))
        gmap_.pin_obstacle(ix, iy);
    }
  }
}

NavOutput Navigator::step(const hal::StereoFrame& frame, const hal::PoseEstimate& pose,
                          bool pose_ok, const hal::BumperState& bumper, const hal::RangeScan* scan,
                          std::array<std::int64_t, kStageCount>& stage_ns) {
  NavOutput out;
  std::int64_t t = hal::wall_ns();
  auto lap = [&](Stage s) {
    const std::int64_t now = hal::wall_ns();
    stage_ns[s] = now - t;
    t = now;
  };
  const NearMode mode = p_.near.mode;
  vmap_.clear();
  rect_.rectify(frame.left, frame.right, left_, right_);
  lap(kRectify);
  if (mode != NearMode::laser) {
    disparity_.compute(left_, right_, disp_);
    lap(kDisparity);
    cloud_builder_.build(disp_, cloud_);
    lap(kCloud);
    ground_ = ground_est_.estimate(cloud_);
    out.ground_valid = ground_.valid;
    lap(kGround);
    fastod_.detect(cloud_, ground_, vmap_);
  } else {
    // The laser alone: the camera only paces the loop (and shows the scene in the pictures).
    for (Stage s : {kDisparity, kCloud, kGround}) lap(s);
  }
  vmap_.stamp_ns = frame.left_stamp_ns;
  if (pose_ok) last_pose_ = pose.pose;
  vmap_.pose = last_pose_;
  lap(kFastOd);
  if (near_) {
    out.laser_ok = near_->update(scan, cloud_, ground_);
    near_->write_into(vmap_);
    if (p_.near.picture_every > 0 &&
        frames_ % static_cast<std::uint64_t>(p_.near.picture_every) == 0)
      pictures_.try_push([&](FusionSnapshot& s) { near_->snapshot(left_, frames_, s); });
  }
  ++frames_;
  lap(kNear);
  plan_ = far_ ? far_merge(frame.left_stamp_ns, pose_ok) : &vmap_;
  if (pose_ok) gmap_.write(vmap_, pose.pose);
  const bool bump = bumper.pressed && !was_pressed_;
  was_pressed_ = bumper.pressed;
  if (bump && pose_ok) mark_bump(pose.pose);
  if (pose_ok) remember(pose.pose, *plan_);
  // FAR-OD gets the frame with this cycle's stereo; handed over after the cycle (far_handoff).
  if (far_ && pose_ok) far_->offer(frame, cloud_, ground_, last_pose_);
  lap(kMaps);
  const double goal_bearing =
      wrap_angle(std::atan2(goal_.y - last_pose_.y, goal_.x - last_pose_.x) - last_pose_.yaw);
  DriveDecision d = drive(goal_bearing, out);
  if (near_) d = avoid(d, goal_bearing, pose_ok);
  if (bump) maneuver_.bumped(frame.left_stamp_ns, last_pose_, goal_bearing >= 0 ? 1.0 : -1.0);
  d = maneuver_.update(d, frame.left_stamp_ns, last_pose_);
  lap(kPlan);
  last_speed_mps_ = d.speed_mps;
  out.decision = d;
  out.blocked = d.blocked;
  const WheelSpeeds w = to_wheels(d, p_.track_m, p_.max_wheel_mps);
  out.command = {w.left_mps, w.right_mps, frame.left_stamp_ns};
  return out;
}

}  // namespace nearfar::firmware
