#pragma once
// The perception and planning pipeline of one control cycle, wired from the nav/ stages:
// rectify (and scale to FAST-OD's resolution) -> disparity -> point cloud -> ground plane ->
// FAST-OD into the vehicle map -> global map -> ray fan -> A* on rays to the goal -> steering.
// With FAR-OD (NavParams::farod, --mode far / far-trained) the frame is also offered to the
// FAR-OD worker, and the newest far map, moved to the current pose, is merged with the near map
// (near within 5 m, beyond it the costlier) into the map the rays are cast in; each far map is
// written into the global map's far layer once, when it arrives, so that A* prices the route
// with it (never walls it: MapLayer): strategy from far, tactics from near (Hadsell et al.
// sec. 6).
// Everything is allocated at construction; step() does not allocate.
#include <array>
#include <cstdint>
#include <memory>
#include <string_view>
#include <vector>

#include "firmware/farod_worker.hpp"
#include "firmware/near_range.hpp"
#include "hal/bumper.hpp"
#include "hal/drive_base.hpp"
#include "hal/pose_source.hpp"
#include "hal/spsc_ring.hpp"
#include "hal/stereo_camera.hpp"
#include "nav/core/ground_plane.hpp"
#include "nav/core/point_cloud.hpp"
#include "nav/fastod/fastod.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "nav/map/global_map.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/plan/maneuver.hpp"
#include "nav/plan/ray_astar.hpp"
#include "nav/plan/ray_caster.hpp"
#include "nav/plan/steering.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"
#include "nav/stereo/rectifier.hpp"

namespace nearfar::firmware {

enum Stage : int {
  kRectify,
  kDisparity,
  kCloud,
  kGround,
  kFastOd,
  kNear,
  kMaps,
  kPlan,
  kStageCount
};
inline constexpr std::array<std::string_view, kStageCount> kStageNames = {
    "rectify", "disparity", "cloud", "ground", "fastod", "near", "maps", "plan"};

struct NavParams {
  int fastod_width = 160;  // FAST-OD runs on the pair scaled to this width (paper: 160x120)
  DisparityParams disparity;
  GroundParams ground;
  FastOdParams fastod;
  VehicleMapParams vehicle_map;
  GlobalMapParams global_map;
  RayCastParams rays;
  RayAStarParams astar;
  SteeringParams steering;
  ManeuverParams maneuver;
  double track_m = 0.6;
  double max_wheel_mps = 1.3;
  // Obstacles the global map remembers, within the ray caster's reach, are added to the vehicle
  // map where the eyes currently see little: the robot does not forget a wall it just backed
  // away from. Remembered cells carry this fraction of their confidence.
  float memory_confidence = 0.5f;
  double bumper_ahead_m = 0.6;  // where a bump marks an obstacle, robot frame
  // The circle the body sweeps turning on the spot: hypot(length, width) / 2 (robot_config sets
  // it from body:). The look-before-driving turn is made only where the global map knows no
  // obstacle within it plus the ray corridor's margin (Navigator::drive).
  double spin_radius_m = 0.61;
  NearParams near;  // --mode fused / laser (near_range.hpp)
  hal::ScannerMount laser_mount;
  FarodConfig farod;  // --mode far / far-trained (farod_worker.hpp); mode off: FAST-OD only
};

// What the shell's `farod` shows (OperatorView::farod).
struct FarodView {
  bool running = false;
  FarodMode mode = FarodMode::off;
  FarodStatus status;
  std::uint64_t offered = 0, overwritten = 0, stale_frames = 0;
  double far_age_ms = -1;  // the newest far map's age at the last frame; -1: none yet
  bool far_used = false;   // merged into the last frame's plan (not too old)
};

struct NavOutput {
  hal::WheelCommand command;
  DriveDecision decision;
  bool blocked = false;
  bool plan_reached = false;
  bool ground_valid = false;
  bool laser_ok = true;  // fused / laser: the cycle had a usable scan (else the loop stops)
};

class Navigator {
 public:
  Navigator(const NavParams& params, const StereoCalibration& camera, Vec2 goal_world);

  // One cycle on a new frame. With pose_ok false the global map is not written (a stale pose
  // would smear it) and the plan falls back to the goal bearing from the last good pose.
  // scan: the latest laser scan at or before the frame (fused and laser modes; nullptr: none).
  NavOutput step(const hal::StereoFrame& frame, const hal::PoseEstimate& pose, bool pose_ok,
                 const hal::BumperState& bumper, const hal::RangeScan* scan,
                 std::array<std::int64_t, kStageCount>& stage_ns);
  NearMode mode() const { return p_.near.mode; }
  std::int64_t laser_max_age_ns() const { return p_.near.laser_max_age_ns; }
  // Fusion pictures, taken every near.picture_every frames; a non-real-time thread pops them.
  hal::SpscRing<FusionSnapshot>& pictures() { return pictures_; }
  const NearRange* near_range() const { return near_.get(); }

  // The map the rays were cast in: the near map, merged with the far map when FAR-OD runs.
  const VehicleMap& vehicle_map() const { return *plan_; }
  const VehicleMap& near_map() const { return vmap_; }

  // FAR-OD (all no-ops without it). The loop's side, on the loop's thread: start the worker
  // with the loop, take a visible result at every poll (lockstep: may wait for the worker,
  // farod_worker.hpp), hand the frame over after each cycle, stop with the loop.
  void start_far(bool lockstep) {
    if (far_) far_->start(lockstep);
  }
  void far_sync(std::int64_t now_ns) {
    if (far_ && far_->sync(now_ns)) far_new_ = true;
  }
  void far_handoff(std::int64_t now_ns) {
    if (far_) far_->handoff(now_ns);
  }
  void stop_far() {
    if (far_) far_->stop();
  }
  FarodWorker* far() { return far_.get(); }
  // No heap allocation.
  void far_view(FarodView& v) const;
  const GlobalMap& global_map() const { return gmap_; }
  const GroundPlane& ground() const { return ground_; }
  const RayFan& fan() const { return fan_; }
  const StereoCalibration& fastod_calibration() const { return rect_.calibration(); }
  Vec2 goal() const { return goal_; }
  // A new goal (odometry frame) for the next step()s: the operator's `goal X Y`.
  void set_goal(Vec2 goal) { goal_ = goal; }
  // The pose of the newest good pose estimate step() was given.
  const Pose2& last_pose() const { return last_pose_; }

 private:
  NavParams p_;
  Vec2 goal_;
  Rectifier rect_;
  DisparityEngine disparity_;
  CloudBuilder cloud_builder_;
  GroundEstimator ground_est_;
  FastOd fastod_;
  VehicleMap vmap_;
  GlobalMap gmap_;
  RayCaster caster_;
  RayAStar astar_;
  Steering steering_;
  Maneuver maneuver_;
  cv::Mat left_, right_, disp_;
  PointCloud cloud_;
  GroundPlane ground_;
  RayFan fan_;
  Candidates candidates_;
  Pose2 last_pose_;
  bool was_pressed_ = false;
  std::unique_ptr<NearRange> near_;
  hal::SpscRing<FusionSnapshot> pictures_{4};
  std::uint64_t frames_ = 0;
  double last_speed_mps_ = 0.0, last_yaw_ = 0.0;
  std::unique_ptr<FarodWorker> far_;
  VehicleMap moved_, merged_;  // FAR-OD: the far map at the current pose; near + far
  VehicleMap* plan_ = &vmap_;
  bool far_new_ = false;  // a far map arrived since the last frame
  MergeStats merge_;
  std::uint64_t stale_frames_ = 0;

  // VFH+ on the near-range grid towards the planner's choice: the decision's direction and
  // speed become VFH+'s.
  DriveDecision avoid(DriveDecision d, double goal_bearing, bool pose_ok);

  void remember(const Pose2& pose, VehicleMap& into);
  // The fan, the global planner and the steering: this frame's decision.
  DriveDecision drive(double goal_bearing, NavOutput& out);
  // The newest far map moved to the near map's pose and merged with it; the map to plan on.
  VehicleMap* far_merge(std::int64_t now_ns, bool pose_ok);
  void mark_bump(const Pose2& pose);
};

}  // namespace nearfar::firmware
