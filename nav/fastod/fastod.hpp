#pragma once
// FAST-OD, the short-range obstacle detector of Hadsell et al. (sec. 4): from the stereo point
// cloud and the ground plane, a traversability map of the first few metres, written into the
// vehicle map at the frame rate of the 160x120 stereo.
//
// Per vehicle-map cell within range_m (horizontal range from the robot origin), the points are
// sorted by their height h above the ground plane:
//   |h| <= ground_band_m                                 ground evidence
//   obstacle_min_height_m <= h <= robot_height_m          obstacle evidence (it would hit the
//                                                         robot: it is no taller than the robot
//                                                         and taller than its clearance)
//   h > robot_height_m                                    overhang: ignored altogether (the
//                                                         robot passes under branches)
//   anything else (between the bands, or below -band)     seen, but neither
// The rule uses minimum counts, not densities: the detector cannot know how the cloud was
// subsampled, and a surface facing the camera (an obstacle) keeps >= ~10 points per 1 deg x
// 0.1 m cell to 5 m at 160x120, while one stray point above the band is common noise. So
//   cost = 1                                                    if obstacle >= lethal_points
//        = obstacle / (obstacle + ground) * obstacle / lethal_points   otherwise (0 if none)
//   (a lone obstacle point among ground points is noise; a few alone are suspicious). Two
//   points are lethal, not three: a porous bush's flank, seen obliquely, leaves one or two leaf
//   points a cell among the ground its holes show. With three, course2's corner bush was
//   mapped ~0.2 m short of its flank and the robot's front corner bumped it (2 of 10 runs,
//   fast seed 2 and far-trained seed 5; with two, neither did). And
//   confidence = min(1, seen / confident_points), where seen counts every point of the cell
//   but the overhangs. Sparse far cells (flat ground at 5 m gets ~1 point per cell) thus come
//   out less confident than dense near ones, which is also how far stereo deserves to be
//   trusted. Cells without a point are not written (unknown stays unknown).
// If the ground plane is not valid, heights are taken above the nominal ground z = 0 of the
// robot frame and every confidence is halved: the robot may be pitched on a rock, so both
// kinds of evidence are less sure.
// detect() only writes (VehicleMap::write merges with what is there); clearing the map per frame
// is the caller's. Nothing is dilated: the planner accounts for the robot's width.
#include <cstdint>
#include <vector>

#include "nav/core/ground_plane.hpp"
#include "nav/core/point_cloud.hpp"
#include "nav/map/vehicle_map.hpp"

namespace nearfar {

struct FastOdParams {
  double range_m = 5.0;
  double obstacle_min_height_m = 0.15;  // above the robot's 0.08 m clearance, with margin
  double robot_height_m = 1.0;
  double ground_band_m = 0.08;
  int lethal_points = 2;
  int confident_points = 6;
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const FastOdParams& p);

class FastOd {
 public:
  // map: the geometry of the vehicle maps detect() will write (range_m must not exceed its
  // range). Throws std::invalid_argument on bad parameters.
  FastOd(const FastOdParams& params, const VehicleMapParams& map);

  // No heap allocation. Throws std::invalid_argument if `map` does not have the geometry given
  // at construction.
  void detect(const PointCloud& cloud, const GroundPlane& ground, VehicleMap& map);

  const FastOdParams& params() const { return p_; }

 private:
  FastOdParams p_;
  VehicleMapParams mp_;
  int na_ = 0, nr_ = 0;  // cells within range: all angles, ranges [0, nr_)
  struct Counts {
    std::int32_t seen, ground, obstacle;
  };
  std::vector<Counts> counts_;  // per cell within range, angle-major
};

}  // namespace nearfar
