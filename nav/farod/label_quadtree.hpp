#pragma once
// FAR-OD's label memory (Hadsell et al. sec. 5.2): "each associated window and label is entered
// into a spatially-indexed quad-tree. All labels that are entered for a particular XYZ location
// are accumulated and translated into a traversability probability gr/(gr+ob)", and the labels
// are "smoothed over time" (sec. 1). Stereo labels are sparse and noisy; a location is seen by
// several frames as the robot drives by, and the accumulated label of its cell is what the
// classifier is trained on.
//
// The tree indexes x, y only (odometry frame, metres). A window is placed by its footline,
// which the pyramid draws on the estimated ground plane, so the footline point's z is a
// function of x, y (the plane's height there): two windows at the same x, y with different
// heights would need two ground surfaces above each other, which a footline cannot produce.
// An obstacle's label therefore goes to the ground at its foot, which is also where the planner
// needs it. Indexing z as well would split one location's evidence between cells whenever the
// ground estimate moves between frames.
//
// The root is a square of side_m centred on (centre_x, centre_y), split down to leaves of
// leaf_size() <= leaf_m. Defaults match the global map (200 m around the start, 0.2 m cells):
// 204.8 m = 1024 * 0.2 m. 0.2 m is below the robot's width and below one window's footprint at
// the ranges stereo labels (several metres), so distinct obstacles and the gaps between them
// keep their own cells, while a location re-seen from the next frame (odometry and stereo error
// of a few tenths of a metre at the 5-12 m stereo reaches) mostly lands in the same or an
// adjacent cell.
//
// Smoothing over time, two mechanisms:
//  - Exponential decay: a leaf's counts are multiplied by 2^(-dt / half_life_s) (stamps are ns
//    on the injected clock). The default 20 s spans one pass of a location through the stereo
//    range (10 m at 1.3 m/s is ~8 s, 4-8 FAR-OD frames at 0.5-1 Hz) and forgets before odometry
//    drift misplaces old labels. Decay is lazy (applied on insert and query), so values are
//    right without decay(); decay() only returns faded leaves to the pool.
//  - A bounded count: when a leaf's total exceeds max_count its counts are scaled down
//    together, so a cell that has seen ground a thousand times still turns into an obstacle
//    after ~max_count contrary labels (a parked vehicle, a stereo fluke corrected).
//
// Memory: one node pool allocated at construction; inserts never allocate. When the pool is
// exhausted a new location is refused and counted (existing leaves still accumulate).
#include <cstdint>
#include <limits>
#include <vector>

namespace nearfar {

// The stereo labels of FAR-OD; also the classifier's output classes.
enum class FarOdLabel : std::uint8_t {
  kGround = 0,    // disparity points near the ground plane
  kObstacle = 1,  // disparity points above the ground plane
  kBlocked = 2,   // the view of the window is blocked by an obstacle in front of it
};
inline constexpr int kFarOdClasses = 3;
inline constexpr int index_of(FarOdLabel l) {
  return static_cast<int>(l);
}

// What a leaf's accumulated labels say.
enum class LabelDecision : std::uint8_t {
  kUnknown,    // never labelled, or faded out
  kUncertain,  // ground and obstacle labels disagree (lo <= p <= hi)
  kGround,     // p_traversable > ground_above
  kObstacle,   // p_traversable < obstacle_below
  kBlocked,    // blocked labels outweigh ground + obstacle: the location is hidden
};
// The training label for a decision; false for kUnknown and kUncertain (not trained on).
bool to_label(LabelDecision d, FarOdLabel& out);

struct LabelCell {
  float ground = 0.f, obstacle = 0.f, blocked = 0.f;  // decayed weighted counts
  float p_traversable = 0.5f;  // gr / (gr + ob); 0.5 when there are none of either
  LabelDecision decision = LabelDecision::kUnknown;
  // min(1, evidence / confident_count); evidence is gr + ob, or blocked for kBlocked.
  float confidence = 0.f;
  bool known() const { return decision != LabelDecision::kUnknown; }
};

struct LabelQuadTreeParams {
  double centre_x = 0.0;  // odometry frame, metres
  double centre_y = 0.0;
  double side_m = 204.8;  // root square
  double leaf_m = 0.2;    // largest acceptable leaf side; the leaf is side_m / 2^depth
  // Nodes (internal and leaves) in the pool. 40 bytes each: the default is 10 MB. Labels along
  // a path take ~1.4 nodes per leaf, so it holds ~190k labelled 0.2 m cells (7000 m^2, several
  // 100 m courses' worth of stereo footprint), and decay() returns faded ones.
  int max_nodes = 1 << 18;
  // +infinity: no decay.
  double half_life_s = 20.0;
  // +infinity: unbounded.
  float max_count = 20.f;
  // decay() frees leaves whose total decayed count is below this (one label of weight 1
  // fades below 0.05 after 4.3 half-lives).
  float prune_below = 0.05f;
  float ground_above = 0.7f;    // p_traversable above: ground
  float obstacle_below = 0.3f;  // p_traversable below: obstacle
  // Evidence for full confidence: about one pass of a location through stereo range.
  float confident_count = 5.f;
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const LabelQuadTreeParams& p);

class LabelQuadTree {
 public:
  explicit LabelQuadTree(const LabelQuadTreeParams& params = {});

  const LabelQuadTreeParams& params() const { return p_; }
  double leaf_size() const { return leaf_; }
  int depth() const { return depth_; }

  // Adds a label of `weight` (> 0, e.g. the stereo confidence) at (x, y), after decaying the
  // leaf to stamp_ns (a stamp older than the leaf's adds without decaying). False, and
  // counted, when (x, y) is outside the root (or not finite) or a new leaf needs more nodes
  // than the pool has left. Throws std::invalid_argument if weight is not finite and > 0.
  // No heap allocation.
  bool insert(double x, double y, FarOdLabel label, float weight, std::int64_t stamp_ns);

  // The leaf at (x, y) with counts decayed to now_ns; unknown outside the root or where
  // nothing was entered. No heap allocation.
  LabelCell query(double x, double y, std::int64_t now_ns) const;

  // Decays every leaf to now_ns and returns the leaves below prune_below (and emptied
  // branches) to the pool; returns how many leaves were freed. O(nodes in use): once per
  // frame. No heap allocation.
  int decay(std::int64_t now_ns);

  // Forgets every label (O(1)); the second form also moves the root, for a robot that drives
  // out of it.
  void clear();
  void clear(double centre_x, double centre_y);

  int size() const { return leaves_; }  // leaves in use
  int nodes_used() const { return used_; }
  int capacity() const { return p_.max_nodes; }  // nodes
  std::int64_t refused_full() const { return refused_full_; }
  std::int64_t refused_outside() const { return refused_outside_; }

 private:
  struct Node {
    std::int32_t child[4];       // internal nodes; 0 = none (the root is nobody's child)
    float count[kFarOdClasses];  // leaves
    std::int64_t stamp_ns;       // leaves: the time count[] was decayed to
  };
  bool cell_index(double x, double y, std::int32_t& ix, std::int32_t& iy) const;
  std::int32_t find_leaf(std::int32_t ix, std::int32_t iy) const;  // 0 if absent
  std::int32_t allocate();
  void release(std::int32_t n);
  float decay_factor(std::int64_t from_ns, std::int64_t to_ns) const;
  bool prune(std::int32_t n, int level, std::int64_t now_ns, int& freed);
  LabelCell make_cell(float g, float o, float b) const;

  LabelQuadTreeParams p_;
  int depth_ = 0;
  double leaf_ = 0.0, x0_ = 0.0, y0_ = 0.0;  // x0_, y0_: the root's min corner
  std::vector<Node> nodes_;                  // [0] is the root
  std::int32_t next_unused_ = 1;             // nodes_[next_unused_..] were never handed out
  std::int32_t free_head_ = 0;               // freed nodes, linked through child[0]
  int used_ = 1, leaves_ = 0;
  std::int64_t refused_full_ = 0, refused_outside_ = 0;
};

}  // namespace nearfar
