#pragma once
// FAR-OD's stereo labels (Hadsell et al. sec. 5.2): "Windows labeled as ground contain
// disparity points that are near to the groundplane. Windows labeled as obstacle contain
// disparity points that are above the groundplane. Windows labeled as blocked contain
// disparity points that belong to obstacles in front of that window. Furthermore, each
// associated window and label is entered into a spatially-indexed quad-tree."
//
// Per frame, every stereo point is binned into the pyramid windows whose footprint holds it
// (the band crop under the window, mapped back to the original image: a rotated rectangle
// when the horizon was leveled). The cloud is walked once and each point mapped into each
// band by to_band (affine per band per frame), so the cost is O(points x bands), not
// O(points x windows). With h the height above the ground plane and Z the point's depth
// (the same depth the footlines are drawn at), a point counts for a window of band k at
// depth Z_k as
//   ground    |h| <= ground_tolerance_m and Z within the band's depth range
//   obstacle  obstacle_min_height_m < h <= robot_height_m and Z within the band's depth range:
//             something that would hit the robot stands on the footline (FAST-OD's meaning)
//   blocker   h > obstacle_min_height_m and Z < Z_k (1 - blocked_margin): an object in front
//             hides the footline; overhangs count (they hide the window as much as a trunk)
// The depth range is [Z_k / r^depth_band_steps, Z_k r^depth_band_steps], r the pyramid's
// band_ratio. Other points say nothing: overhangs on the footline, holes below the plane,
// heights between the two bands, and obstacles between a band's depth range and its blocker
// limit (too near to stand on the footline, not near enough to surely hide it). Decision, with n =
// ground + obstacle + blockers:
//   n < min_points, or Z_k > max_label_distance_m      unlabeled
//   blockers > blocked_fraction n                       blocked
//   obstacle >= obstacle_min_points and
//     obstacle >= obstacle_fraction (ground + obstacle) obstacle
//   ground >= min_points and
//     obstacle <= ground_max_obstacle_fraction (...)    ground
//   anything else (a few obstacle points, a small rock or noise) is left unlabeled: a
//   self-supervised classifier is better off without its ambiguous windows.
// There is no minimum fraction of the footprint's pixels: the labeler cannot know how the
// cloud was subsampled (FAST-OD's reasoning); confidence = min(1, deciding points /
// confident_points) carries the density instead.
//
// The quad-tree keeps ground and obstacle labels only. A blocked window says nothing about
// the ground at its foot point (the occluder stands somewhere else, nearer), and what it says
// about the view holds for this viewpoint only: a moment later, from a little aside, the same
// location is seen well. Stored per location, blocked would be handed to later windows that
// show that location's ground, and the classifier taught that ground looks blocked. So
// blocked is a per-frame training label: lookup() gives it to the windows blocked this frame,
// and gives the accumulated label of the foot point to no window whose view this frame is
// at least half blockers (its pixels show the occluder, not the location).
#include <cstdint>
#include <span>
#include <vector>

#include "nav/core/calibration.hpp"
#include "nav/core/geometry.hpp"
#include "nav/core/ground_plane.hpp"
#include "nav/core/point_cloud.hpp"
#include "nav/farod/label_quadtree.hpp"
#include "nav/farod/pyramid.hpp"

namespace nearfar {

struct StereoLabelParams {
  // FAST-OD's height bands (FastOdParams) carry over unchanged: the height error of a ground
  // point, depth error times the ray's slope h / Z, is Z h / (f B) per pixel of disparity
  // error, and f doubles from FAST-OD's 160x120 to FAR-OD's 320x240, so at 10 m here it is
  // what FAST-OD tolerates at its 5 m.
  double ground_tolerance_m = 0.08;
  double obstacle_min_height_m = 0.15;  // above the robot's 0.08 m clearance, with margin
  double robot_height_m = 1.0;          // taller points on the footline: overhangs, passed under
  // The paper: stereo is "unreliable beyond 10 or 12 meters". 10 m: the height noise there is
  // FAST-OD's at its 5 m (above), and the depth error, growing as Z^2 (0.25 px of 2.9 px at
  // 10 m, 9%), is half a band's depth range; by 20 m it is the whole range.
  double max_label_distance_m = 10.0;
  // Half-width of a band's depth range in band steps: 1 reaches the neighbouring footlines.
  // Half a step would partition depth between bands, but stereo depth noise at 10 m (9%) is
  // that wide and would split one obstacle's points between two bands; a whole step keeps
  // them in its own band, and the neighbours that also see it have its foot within ~2 rows
  // of their middle row.
  double depth_band_steps = 1.0;
  // Blockers are nearer than Z_k (1 - 0.25): past the lower neighbour footline (Z_k / 1.19,
  // 16% nearer) plus the 9% depth noise, so an obstacle on the footline is never its own
  // window's blocker.
  double blocked_margin = 0.25;
  // 10 points: a window at 10 m holds ~100 near-footline ground points of a dense 160x120
  // cloud (4 rows x 23 columns), so 10 leaves room for a 3x3 subsampled cloud while one
  // speckle of a few points does not make a label.
  int min_points = 10;
  double blocked_fraction = 0.5;  // blockers "dominate": more than half of the evidence
  // FAST-OD's lethal_points: one stray point is noise, three together are not.
  int obstacle_min_points = 3;
  // An obstacle on the footline fills the upper half of its window (most of the points in
  // the depth range); 10% still takes one that covers a fraction of the window's width, while
  // stereo speckle in a dense window of hundreds of points stays well under it.
  double obstacle_fraction = 0.1;
  // "Ground when no obstacle points": 2% tolerates one speckle in 50 points, not a rock.
  double ground_max_obstacle_fraction = 0.02;
  // Points of the deciding kind for full confidence (the quad-tree insert weight): a window
  // at the label limit from a 2x2 subsampled 160x120 cloud.
  int confident_points = 30;
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const StereoLabelParams& p);

// One pyramid window's stereo label for this frame, parallel to DistancePyramid::windows().
struct WindowLabel {
  bool labeled = false;
  FarOdLabel label = FarOdLabel::kGround;  // meaningful when labeled
  float confidence = 0.f;                  // in (0, 1] when labeled
  // The points of the window's footprint that were counted.
  std::int32_t ground = 0, obstacle = 0, blockers = 0;
};

class StereoLabeler {
 public:
  // pyramid and cal: those of the DistancePyramid label() will be given; they size the
  // per-window counters for the most windows that pyramid can have. Throws
  // std::invalid_argument on bad parameters (or what DistancePyramid rejects).
  StereoLabeler(const StereoLabelParams& params, const PyramidParams& pyramid,
                const StereoCalibration& cal);

  // Labels every window of pyr (built this frame on the plane g) into out[0, windows), and
  // returns how many were labeled. cloud: robot-frame points with the pixel and disparity they
  // came from in an image cloud_scale times smaller than the pyramid's (2 for a 160x120 cloud
  // under a 320x240 pyramid; pixel centres map as (u + 0.5) cloud_scale - 0.5, the way
  // scale_calibration scales cx). Throws std::invalid_argument if cloud_scale is not finite
  // and > 0, out is smaller than pyr.windows(), or pyr does not match the construction.
  // No heap allocation.
  int label(const DistancePyramid& pyr, const PointCloud& cloud, double cloud_scale,
            const GroundPlane& g, std::span<WindowLabel> out);

  // Enters each ground or obstacle window of labels (label()'s output for pyr) into tree at
  // its foot point in world XY (robot_in_world: the robot when the frame was taken), weight
  // its confidence. Blocked windows are not entered (top of this file). Returns the labels
  // the tree took. No heap allocation.
  int accumulate(const DistancePyramid& pyr, std::span<const WindowLabel> labels,
                 const Pose2& robot_in_world, std::int64_t stamp_ns, LabelQuadTree& tree) const;

  // The training label of every window of pyr into out[0, windows): blocked (a cell with
  // only a blocked weight of the window's confidence) for the windows blocked this frame;
  // unknown for those whose footprint this frame holds at least as many blockers as ground
  // and obstacle points; else the quad-tree's cell at the foot point, decayed to now_ns (call
  // accumulate() first so this frame's labels are in). to_label(cell.decision, ...) gives the
  // sample's label, cell.confidence its weight. Returns how many cells to_label accepts.
  // Throws std::invalid_argument if labels or out are smaller than pyr.windows().
  // No heap allocation.
  int lookup(const DistancePyramid& pyr, std::span<const WindowLabel> labels,
             const Pose2& robot_in_world, std::int64_t now_ns, const LabelQuadTree& tree,
             std::span<LabelCell> out) const;

  // The most windows a frame can have: the size out needs.
  std::size_t max_windows() const { return counts_.size(); }
  const StereoLabelParams& params() const { return p_; }

 private:
  struct Counts {
    std::int32_t ground, obstacle, blockers;
  };
  struct BandMap {  // this frame's to_band of one band, as an affine map
    bool active;
    double bx0, bxu, bxv, by0, byu, byv;
    double z_lo, z_hi, z_block;  // depth range and blocker limit
    std::int32_t first, count, cols;
  };
  void prepare(const DistancePyramid& pyr);
  void add(const BandMap& b, double bx, std::int32_t Counts::*field);
  WindowLabel decide(const Counts& c) const;

  StereoLabelParams p_;
  PyramidParams pp_;
  double fb_ = 0.0;  // fx * baseline of the pyramid's image: depth = fb_ / disparity
  int bands_ = 0;
  std::vector<Counts> counts_;  // per window
  std::vector<BandMap> maps_;   // per band
};

}  // namespace nearfar
