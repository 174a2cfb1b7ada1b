#include "nav/farod/label_quadtree.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

constexpr int kMaxDepth = 20;  // 2^20 leaves a side keeps leaf indices far inside int32

void require(bool ok, const char* name, const std::string& what, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("label quad-tree params: ") + name + " must be " +
                                what + ", got " + std::to_string(got));
}

int depth_for(double side, double leaf) {
  int d = 0;
  while (d < kMaxDepth && side / std::ldexp(1.0, d) > leaf) ++d;
  return d;
}

int quadrant(std::int32_t ix, std::int32_t iy, int bit) {
  return ((ix >> bit) & 1) | (((iy >> bit) & 1) << 1);
}

}  // namespace

bool to_label(LabelDecision d, FarOdLabel& out) {
  switch (d) {
    case LabelDecision::kGround:
      out = FarOdLabel::kGround;
      return true;
    case LabelDecision::kObstacle:
      out = FarOdLabel::kObstacle;
      return true;
    case LabelDecision::kBlocked:
      out = FarOdLabel::kBlocked;
      return true;
    default:
      return false;
  }
}

void validate(const LabelQuadTreeParams& p) {
  require(std::isfinite(p.centre_x), "centre_x", "finite", p.centre_x);
  require(std::isfinite(p.centre_y), "centre_y", "finite", p.centre_y);
  require(std::isfinite(p.side_m) && p.side_m > 0, "side_m", "finite and > 0", p.side_m);
  require(std::isfinite(p.leaf_m) && p.leaf_m > 0, "leaf_m", "finite and > 0", p.leaf_m);
  require(p.leaf_m < p.side_m, "leaf_m", "< side_m (" + std::to_string(p.side_m) + ")", p.leaf_m);
  require(p.side_m / p.leaf_m <= std::ldexp(1.0, kMaxDepth), "leaf_m",
          ">= side_m / 2^" + std::to_string(kMaxDepth), p.leaf_m);
  const int depth = depth_for(p.side_m, p.leaf_m);
  require(p.max_nodes > depth, "max_nodes", "> the tree depth (" + std::to_string(depth) + ")",
          p.max_nodes);
  require(p.half_life_s > 0, "half_life_s", "> 0 (+inf: no decay)", p.half_life_s);
  require(p.max_count > 0, "max_count", "> 0 (+inf: unbounded)", p.max_count);
  require(std::isfinite(p.prune_below) && p.prune_below >= 0, "prune_below", "finite and >= 0",
          p.prune_below);
  require(p.obstacle_below >= 0 && p.obstacle_below <= p.ground_above, "obstacle_below",
          "in [0, ground_above (" + std::to_string(p.ground_above) + ")]", p.obstacle_below);
  require(p.ground_above <= 1, "ground_above", "<= 1", p.ground_above);
  require(std::isfinite(p.confident_count) && p.confident_count > 0, "confident_count",
          "finite and > 0", p.confident_count);
}

LabelQuadTree::LabelQuadTree(const LabelQuadTreeParams& params) : p_(params) {
  validate(p_);
  depth_ = depth_for(p_.side_m, p_.leaf_m);
  leaf_ = p_.side_m / std::ldexp(1.0, depth_);
  nodes_.resize(static_cast<std::size_t>(p_.max_nodes));
  clear(p_.centre_x, p_.centre_y);
}

void LabelQuadTree::clear() {
  clear(p_.centre_x, p_.centre_y);
}

void LabelQuadTree::clear(double centre_x, double centre_y) {
  if (!std::isfinite(centre_x) || !std::isfinite(centre_y))
    throw std::invalid_argument("label quad-tree clear: the centre must be finite");
  p_.centre_x = centre_x;
  p_.centre_y = centre_y;
  x0_ = centre_x - 0.5 * p_.side_m;
  y0_ = centre_y - 0.5 * p_.side_m;
  nodes_[0] = Node{};
  next_unused_ = 1;
  free_head_ = 0;
  used_ = 1;
  leaves_ = 0;
}

bool LabelQuadTree::cell_index(double x, double y, std::int32_t& ix, std::int32_t& iy) const {
  const double fx = std::floor((x - x0_) / leaf_), fy = std::floor((y - y0_) / leaf_);
  const double n = std::ldexp(1.0, depth_);
  // Written so that NaN fails too.
  if (!(fx >= 0 && fx < n && fy >= 0 && fy < n)) return false;
  ix = static_cast<std::int32_t>(fx);
  iy = static_cast<std::int32_t>(fy);
  return true;
}

std::int32_t LabelQuadTree::find_leaf(std::int32_t ix, std::int32_t iy) const {
  std::int32_t n = 0;
  for (int bit = depth_ - 1; bit >= 0; --bit) {
    n = nodes_[n].child[quadrant(ix, iy, bit)];
    if (n == 0) return 0;
  }
  return n;
}

std::int32_t LabelQuadTree::allocate() {
  std::int32_t n;
  if (free_head_ != 0) {
    n = free_head_;
    free_head_ = nodes_[n].child[0];
  } else {
    n = next_unused_++;
  }
  nodes_[n] = Node{};
  ++used_;
  return n;
}

void LabelQuadTree::release(std::int32_t n) {
  nodes_[n].child[0] = free_head_;
  free_head_ = n;
  --used_;
}

float LabelQuadTree::decay_factor(std::int64_t from_ns, std::int64_t to_ns) const {
  if (to_ns <= from_ns) return 1.f;
  const double dt_s = static_cast<double>(to_ns - from_ns) * 1e-9;
  return static_cast<float>(std::exp2(-dt_s / p_.half_life_s));
}

bool LabelQuadTree::insert(double x, double y, FarOdLabel label, float weight,
                           std::int64_t stamp_ns) {
  if (!std::isfinite(weight) || weight <= 0)
    throw std::invalid_argument("label quad-tree insert: weight must be finite and > 0, got " +
                                std::to_string(weight));
  std::int32_t ix, iy;
  if (!cell_index(x, y, ix, iy)) {
    ++refused_outside_;
    return false;
  }
  std::int32_t n = 0;
  int bit = depth_ - 1;
  for (; bit >= 0; --bit) {
    const std::int32_t c = nodes_[n].child[quadrant(ix, iy, bit)];
    if (c == 0) break;
    n = c;
  }
  if (bit >= 0) {
    // A new leaf needs bit + 1 nodes (the missing internal levels and the leaf); checking
    // first leaves no half-built branch behind.
    if (p_.max_nodes - used_ < bit + 1) {
      ++refused_full_;
      return false;
    }
    for (; bit >= 0; --bit) {
      const std::int32_t c = allocate();
      nodes_[n].child[quadrant(ix, iy, bit)] = c;
      n = c;
    }
    nodes_[n].stamp_ns = stamp_ns;
    ++leaves_;
  }
  Node& leaf = nodes_[n];
  const float f = decay_factor(leaf.stamp_ns, stamp_ns);
  float total = 0.f;
  for (float& c : leaf.count) total += (c *= f);
  leaf.stamp_ns = std::max(leaf.stamp_ns, stamp_ns);
  leaf.count[index_of(label)] += weight;
  total += weight;
  if (total > p_.max_count) {
    const float s = p_.max_count / total;
    for (float& c : leaf.count) c *= s;
  }
  return true;
}

LabelCell LabelQuadTree::make_cell(float g, float o, float b) const {
  LabelCell cell;
  cell.ground = g;
  cell.obstacle = o;
  cell.blocked = b;
  const float go = g + o;
  if (go > 0) cell.p_traversable = g / go;
  if (go + b <= 0) return cell;  // kUnknown
  if (b > go) {
    cell.decision = LabelDecision::kBlocked;
    cell.confidence = std::min(1.f, b / p_.confident_count);
    return cell;
  }
  if (cell.p_traversable > p_.ground_above)
    cell.decision = LabelDecision::kGround;
  else if (cell.p_traversable < p_.obstacle_below)
    cell.decision = LabelDecision::kObstacle;
  else
    cell.decision = LabelDecision::kUncertain;
  cell.confidence = std::min(1.f, go / p_.confident_count);
  return cell;
}

LabelCell LabelQuadTree::query(double x, double y, std::int64_t now_ns) const {
  std::int32_t ix, iy;
  if (!cell_index(x, y, ix, iy)) return {};
  const std::int32_t n = find_leaf(ix, iy);
  if (n == 0) return {};
  const Node& leaf = nodes_[n];
  const float f = decay_factor(leaf.stamp_ns, now_ns);
  return make_cell(leaf.count[0] * f, leaf.count[1] * f, leaf.count[2] * f);
}

bool LabelQuadTree::prune(std::int32_t n, int level, std::int64_t now_ns, int& freed) {
  Node& node = nodes_[n];
  if (level == depth_) {
    const float f = decay_factor(node.stamp_ns, now_ns);
    float total = 0.f;
    for (float& c : node.count) total += (c *= f);
    node.stamp_ns = std::max(node.stamp_ns, now_ns);
    return total < p_.prune_below;
  }
  bool empty = true;
  for (std::int32_t& c : node.child) {
    if (c == 0) continue;
    const bool leaf = level + 1 == depth_;
    if (prune(c, level + 1, now_ns, freed)) {
      release(c);
      c = 0;
      if (leaf) {
        --leaves_;
        ++freed;
      }
    } else {
      empty = false;
    }
  }
  return empty;
}

int LabelQuadTree::decay(std::int64_t now_ns) {
  int freed = 0;
  prune(0, 0, now_ns, freed);  // the root stays, empty or not
  return freed;
}

}  // namespace nearfar
