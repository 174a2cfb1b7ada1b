#pragma once
// FAR-OD's output map and its merge with FAST-OD's (Hadsell et al. sec. 6).
//
// The paper: "The FAST-OD and FAR-OD modules in our system each produce a traversability (cost)
// map, but they are updated at different speeds and they provide cost estimates for different
// ranges (0 to 5 meters vs. 5 to 35 meters). The path planning algorithm should run every time
// a new map comes from the FAST-OD, making it necessary to affinely transform the older FAR-OD
// map according to the robots movement. It can then be combined with the new FAST-OD cost
// map." And for the roles: "The long-range module provides information about distant areas,
// enabling strategic path planning ... The short-range module operates at a fast frame-rate
// and performs tactical obstacle avoidance" (sec. 1); "We identify desirable trajectories in
// the FAR-OD map, then use these to influence the allowable trajectories given by the FAST-OD
// map" (sec. 6). ("Strategy from far, tactics from near" is our summary, not the paper's words.)
//
// Three steps, each into a preallocated VehicleMap (polar, robot frame, cost + confidence):
//  1. project_far_od, on the FAR-OD worker after classification: every pyramid window's class
//     probabilities become cost and confidence on the ground around its foot point, 5-35 m.
//  2. move_map, every FAST-OD frame: the latest FAR map re-expressed in the robot frame now
//     (the paper's "affine" transform: a rigid motion in the plane, from odometry).
//  3. merge_near_far, every FAST-OD frame: the planner's vehicle map. Inside min_range_m only
//     the near map counts; beyond it the far map fills what the near map does not know.
#include <cstdint>
#include <span>

#include "nav/core/geometry.hpp"
#include "nav/farod/online_classifier.hpp"
#include "nav/farod/pyramid.hpp"
#include "nav/map/vehicle_map.hpp"

namespace nearfar {

struct FarMapParams {
  // The paper's 5-35 m. min_range_m is also the merge's border: inside it FAST-OD's map alone
  // decides (keep it equal to FastOdParams::range_m).
  double min_range_m = 5.0;
  double max_range_m = 35.0;
  // A far map older than this (its stamp against the near map's) is dropped. FAR-OD runs at
  // 1-3 Hz on its worker (the paper's at 0.5-1 Hz), so a map is normally under period +
  // latency ~ 2 s old at 1 Hz; 3 s survives one lost frame. By then the robot has driven up to
  // 3.9 m (1.3 m/s), a sixth of the map's depth; wheel odometry off-road errs by a few percent
  // of that (0.1-0.2 m, one or two range bins) and a degree of heading error already moves a
  // cell at 30 m by 0.5 m, so older maps put obstacles where they are not. Dropping costs
  // little: the global map keeps what the far map said while it was fresh (A* plans in it).
  double max_age_s = 3.0;
  // A window's ground footprint, as a multiple of the tiling one: one window stride across
  // (window_stride * band_height_m / band_rows = 0.9 m with FarOdParams' stride 10) and one
  // band step deep (from the geometric midpoint with the band below to the one above, a factor
  // band_ratio^(1/2) each way: 17.9-21.3 m around a 19.5 m foot). 1 tiles the windows with no
  // gap: writing only the foot cell would leave rings of 0.1 m in 3-6 m of nothing, through
  // which a ray would pass. Cells the footprint touches are written, so neighbours overlap by
  // at most a cell and blend there (VehicleMap::write).
  double footprint_scale = 1.0;
  // Confidence of a window whose classifier is sure of ground or obstacle and sees no blocking.
  // Below 1: the online classifier errs on 5-20% of windows (the paper's Fig. 8), and a far cell
  // should not weigh as much as a confident stereo or laser measurement where both reach.
  float max_confidence = 0.8f;
};

// Throws std::invalid_argument naming the first bad parameter. No heap allocation when valid.
void validate(const FarMapParams& p);

struct FarEvidence {
  float cost = 0.f;
  float confidence = 0.f;  // 0: the window says nothing about its foot cell
};

// One window's evidence about the ground at its foot. With probabilities g, o, b (ground,
// obstacle, blocked; normalised to sum 1):
//   cost       = o / (g + o)  the paper's traversability gr / (gr + ob), inverted: blocked
//                             says nothing about traversability, so it is left out of the ratio
//   confidence = max_confidence * (1 - b) * |g - o| / (g + o)  =  max_confidence * |g - o|
// (1 - b): a blocked window shows an occluder, not the ground at its foot, so its foot gets
// little evidence (the occluder's own foot is some nearer window's). |g - o| / (g + o): a coin
// flip between ground and obstacle carries no information about cost. Non-finite or negative
// probabilities, or all zero, give confidence 0.
FarEvidence far_evidence(const FarOdProbs& probs, const FarMapParams& p);

// The FAR map of one frame. out.clear(), then each window of pyr.windows() puts its
// far_evidence into every cell its footprint (around its foot point, pyr.foot_robot) touches
// whose centre lies at a horizontal range in [min_range_m, max_range_m]; overlaps blend by
// VehicleMap::write. So a window whose foot is just outside the range but whose footprint
// reaches in fills the map's ends: a band is an arc of constant depth, whose feet at the
// sides of the view lie farther than straight ahead. probs[i] belongs to pyr.windows()[i]; a size
// mismatch throws std::invalid_argument, as do bad params. out.stamp_ns and out.pose become the
// frame's (stamp_ns on the clock's timeline, pose in the odometry frame at that stamp). No heap
// allocation.
void project_far_od(const DistancePyramid& pyr, std::span<const FarOdProbs> probs,
                    const FarMapParams& p, std::int64_t stamp_ns, const Pose2& pose,
                    VehicleMap& out);

// `older` re-expressed in the robot frame at now_pose (older.pose and now_pose in the same
// odometry frame). Inverse mapping, nearest cell: every cell of `out` takes the cell of `older`
// under its centre's world place, so no holes appear however the robot moved; a cell whose
// place falls outside `older` (behind it, beside its fan, beyond its range) is unknown. Nearest
// rather than bilinear: interpolation would smear an obstacle's cost into its free neighbours
// and blend known with unknown cells, and the two grids' cells are about the same size where
// the far map has content, so nearest moves evidence by at most half a cell.
// out.pose = now_pose; out.stamp_ns stays older.stamp_ns: the evidence is no newer for having
// been moved (merge_near_far ages it by that stamp). out may have another geometry than older;
// it must not be older (std::invalid_argument). No heap allocation.
void move_map(const VehicleMap& older, const Pose2& now_pose, VehicleMap& out);

struct MergeStats {
  int cells_from_near = 0;  // cells whose value came from the near map
  int cells_from_far = 0;   // cells whose value came from the far map
  // Cells beyond min_range_m known to both (each also counted in the winner's count above).
  int cells_contested = 0;
  double far_age_ms = 0.0;  // now_ns - far_moved.stamp_ns (negative if the far frame is newer)
  bool dropped = false;     // the far map was older than max_age_s and not used
};

// The planner's vehicle map from this frame's near map (FAST-OD, plus whatever else wrote into
// it this frame, e.g. the fused laser grid) and the far map moved to the same pose:
//   range < min_range_m: the near map's cell, known or not. The far map's cells there were
//     seen 5+ m away up to max_age_s ago and moved by odometry; FAST-OD sees them now, and the
//     allowable trajectories are FAST-OD's alone (the paper's planning protocol). (Obstacles
//     remembered in the global map still come back through the navigator's remember().)
//   range >= min_range_m: the near cell where only near knows it, the far cell where only far
//     does. Where both do, the costlier wins (its cost and confidence; on equal costs the more
//     confident), as within one frame in GlobalMap::write. An obstacle from either is believed
//     because only strategy is at stake out there: a false one costs a detour that FAST-OD
//     reconsiders within 5 m, a missed one a dead end. Both ways occur: the paper's Course 2
//     had stereo "persistently" see openings in scrub that FAR-OD rightly costed high, and
//     FAR-OD misclassifies 5-20% of windows that stereo or the laser measure directly. A
//     weak override stays weak: it keeps its own low confidence.
// If far_moved.stamp_ns < now_ns - max_age_s the far map is dropped: out is the near map.
// out.stamp_ns and out.pose are near's. Throws std::invalid_argument if the three maps' geometry
// differs, out is near or far_moved, params are bad, or (when far is used) far_moved.pose is not
// near.pose (it was not moved with move_map(far, near.pose, far_moved)). No heap allocation.
MergeStats merge_near_far(const VehicleMap& near, const VehicleMap& far_moved, std::int64_t now_ns,
                          const FarMapParams& p, VehicleMap& out);

}  // namespace nearfar
