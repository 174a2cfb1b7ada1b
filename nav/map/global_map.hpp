#pragma once
// The global map of Hadsell et al.: a Cartesian grid in the world frame into which the vehicle
// map is copied after every processed frame. It is the system's memory (a dead end seen once
// stays known) and the ground the global planner searches; wheel commands never come from it,
// so pose drift only degrades route choice, not obstacle avoidance.
//
// Cell (ix, iy) covers x in [origin_x + ix*res, origin_x + (ix+1)*res), likewise y; ix grows
// with x (forward of the world), iy with y (left). The extent is fixed: evidence that falls
// outside is dropped.
//
// Two layers, by where the evidence came from. The near layer holds what the robot measured
// (stereo, FAST-OD, the laser, the bumper): an obstacle there is a wall, which A*'s rays stop
// at and the navigator remembers into the vehicle map. The far layer holds FAR-OD's long-range
// classification (Hadsell et al. sec. 6: the far map is for strategy): it only prices ground
// the near layer does not know, never walls it. Measured on course1 (far-trained, 5 seeds,
// README): with one shared layer, FAR-OD's misclassified windows at 10-35 m (sticky, as
// obstacle evidence is) walled the fork's road and the dead end's way out, and the robot
// bumped the building until the time ran out.
#include <cstdint>
#include <vector>

#include "nav/core/geometry.hpp"
#include "nav/map/vehicle_map.hpp"

namespace nearfar {

enum class MapLayer : std::uint8_t {
  kNear,  // measured: stereo, FAST-OD, the laser; what may stop the robot
  kFar,   // FAR-OD's long-range classification: a price for planning, never a wall
};

struct GlobalMapParams {
  double resolution_m = 0.2;
  double origin_x = -100.0;  // world coordinates of cell (0, 0)'s corner (ROS map origin)
  double origin_y = -100.0;
  int width = 1000;   // cells along x
  int height = 1000;  // cells along y
  // How far one confident observation moves a known cell's cost towards the new value:
  // cost = lerp(old, new, alpha * confidence_new). 1 = the newest frame wins outright; lower
  // values average out detector noise at the price of forgetting more slowly.
  float alpha = 0.5f;
  // Old confidence is multiplied by this whenever the cell is seen again, so a cell seen
  // confidently long ago yields to weaker but newer evidence: confidence = max(old*decay, new).
  float confidence_decay = 0.95f;
  float clear_rate = 1.f;  // < 1: lower costs are believed more slowly than higher ones
};

class GlobalMap {
 public:
  explicit GlobalMap(const GlobalMapParams& params = {});

  const GlobalMapParams& params() const { return p_; }
  int width() const { return p_.width; }
  int height() const { return p_.height; }
  double resolution() const { return p_.resolution_m; }

  // The cell holding a world point; false outside the map.
  bool cell_of(double x, double y, int& ix, int& iy) const;
  bool contains(int ix, int iy) const {
    return ix >= 0 && iy >= 0 && ix < p_.width && iy < p_.height;
  }
  Vec2 centre_of(int ix, int iy) const {
    return {p_.origin_x + (ix + 0.5) * p_.resolution_m, p_.origin_y + (iy + 0.5) * p_.resolution_m};
  }

  // The near layer's cost and confidence in [0, 1]; a cell never seen has confidence 0 (and
  // cost 0).
  float cost(int ix, int iy) const { return cost_[idx(ix, iy)]; }
  float confidence(int ix, int iy) const { return conf_[idx(ix, iy)]; }
  bool known(int ix, int iy) const { return conf_[idx(ix, iy)] > 0.f; }
  // The far layer's, likewise (0 and 0 until a far map is written there).
  float far_cost(int ix, int iy) const { return far_cost_[idx(ix, iy)]; }
  float far_confidence(int ix, int iy) const { return far_conf_[idx(ix, iy)]; }
  // What a picture of the map shows: the near layer where it knows the cell, else the far one.
  // Returns false (cost, confidence untouched) when neither does.
  bool shown(int ix, int iy, float& cost, float& confidence) const;

  // Copies the vehicle map in, placed at the robot's world pose. No allocation.
  //
  // Every vehicle cell with confidence > 0 is sampled over its area at a spacing of at most
  // half a world cell (one sample for the small near cells, several along the arc for the far
  // ones, which at 40 m are 0.7 m wide), so every world cell the polar cell covers gets a
  // sample and far evidence leaves no holes. Within one frame a world cell keeps its worst
  // sample (highest cost, then highest confidence): a thin obstacle sharing a world cell with
  // free ground must not be averaged away. Then each touched cell merges the frame's evidence:
  // an unknown cell takes it as is, a known one moves by alpha * confidence (see params).
  // Works as Nav2's costmap layers do: gather update bounds, then update costs inside them.
  // The far layer merges alike but without clear_rate: the stickiness is for walls seen through
  // the holes of a bush, and a far obstacle is a classifier's guess that the next far frames
  // must be able to take back as fast as they made it.
  void write(const VehicleMap& vm, const Pose2& robot_pose_world, MapLayer layer = MapLayer::kNear);

  // Whether the near layer holds an obstacle (cost >= min_cost, confidence >= min_confidence)
  // in a cell whose area comes within radius_m of the world point: what a robot turning on the
  // spot there would sweep into. Cells off the map are unknown, not obstacles. No allocation.
  bool obstacle_within(Vec2 centre, double radius_m, float min_cost, float min_confidence) const;

  // Sets a cell of a layer outright (priors, tests, replays). Out-of-map cells are ignored.
  void set_cell(int ix, int iy, float cost, float confidence, MapLayer layer = MapLayer::kNear);
  // Near layer. An obstacle the robot has touched (its bumper): lethal and fully confident for
  // good. Later frames do not clear it: the eyes that see free ground there are the ones that
  // missed it.
  void pin_obstacle(int ix, int iy);
  bool pinned(int ix, int iy) const { return contains(ix, iy) && pinned_[idx(ix, iy)] != 0; }
  // Forgets everything. No allocation.
  void clear();

  // Stamp of the last vehicle map written (its stamp_ns).
  std::int64_t stamp_ns() const { return stamp_ns_; }

 private:
  std::size_t idx(int ix, int iy) const { return static_cast<std::size_t>(iy) * p_.width + ix; }
  std::vector<float>& costs(MapLayer l) { return l == MapLayer::kNear ? cost_ : far_cost_; }
  std::vector<float>& confidences(MapLayer l) { return l == MapLayer::kNear ? conf_ : far_conf_; }
  void splat(double x, double y, float cost, float conf);

  GlobalMapParams p_;
  double inv_res_ = 0.0;
  std::vector<float> cost_, conf_;
  std::vector<float> far_cost_, far_conf_;
  // Per-frame scratch: the evidence gathered for each cell in this write, valid where
  // frame_[i] == frame_id_ (so nothing needs clearing between frames).
  std::vector<float> obs_cost_, obs_conf_;
  std::vector<std::uint32_t> frame_;
  std::vector<std::uint8_t> pinned_;
  std::uint32_t frame_id_ = 0;
  int min_ix_ = 0, min_iy_ = 0, max_ix_ = -1, max_iy_ = -1;
  std::int64_t stamp_ns_ = 0;
};

}  // namespace nearfar
