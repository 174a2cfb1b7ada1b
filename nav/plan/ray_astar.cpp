#include "nav/plan/ray_astar.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

// Min-heap order on f; equal f broken by node index so that the search is deterministic.
struct Later {
  template <typename E>
  bool operator()(const E& a, const E& b) const {
    return a.f > b.f || (a.f == b.f && a.node > b.node);
  }
};

}  // namespace

RayAStar::RayAStar(const RayAStarParams& params) : p_(params) {
  if (p_.directions < 3 || p_.directions > 360)
    throw std::invalid_argument("ray A*: directions must be 3..360 (got " +
                                std::to_string(p_.directions) + ")");
  if (!(p_.ray_length_m > 0) || !(p_.dedupe_cell_m > 0) || !(p_.goal_radius_m >= 0) ||
      !(p_.half_width_m >= 0) || !(p_.cost_weight >= 0) || !(p_.heuristic_weight >= 0))
    throw std::invalid_argument(
        "ray A*: ray_length_m and dedupe_cell_m must be > 0; goal_radius_m, half_width_m, "
        "cost_weight, heuristic_weight >= 0");
  if (!(p_.search_extent_m >= p_.dedupe_cell_m) || p_.search_extent_m / p_.dedupe_cell_m > 4096)
    throw std::invalid_argument(
        "ray A*: search_extent_m must be >= dedupe_cell_m and at most 4096 dedupe cells");
  if (p_.max_nodes < 1 || p_.max_nodes > 10'000'000)
    throw std::invalid_argument("ray A*: max_nodes must be 1..10000000");
  if (!(p_.unknown_cost >= 0.f && p_.unknown_cost <= 1.f) ||
      !(p_.lethal_cost > 0.f && p_.lethal_cost <= 1.f))
    throw std::invalid_argument("ray A*: unknown_cost must be in [0, 1], lethal_cost in (0, 1]");
  grid_n_ = static_cast<int>(std::ceil(p_.search_extent_m / p_.dedupe_cell_m));
  nodes_.resize(p_.max_nodes);
  // Every push is a node creation or an improvement; four per node is ample in practice, and
  // a full heap ends the search as exhaustion does.
  heap_.resize(static_cast<std::size_t>(p_.max_nodes) * 4);
  grid_.assign(static_cast<std::size_t>(grid_n_) * grid_n_, -1);
  path_.resize(p_.max_nodes);
  for (int k = 0; k < p_.directions; ++k) {
    const double a = 2.0 * kPi * k / p_.directions;
    dir_x_.push_back(std::cos(a));
    dir_y_.push_back(std::sin(a));
  }
}

int RayAStar::cell_of(double x, double y) const {
  const double fx = std::floor((x - win_x0_) / p_.dedupe_cell_m);
  const double fy = std::floor((y - win_y0_) / p_.dedupe_cell_m);
  if (!(fx >= 0 && fy >= 0 && fx < grid_n_ && fy < grid_n_)) return -1;
  return static_cast<int>(fy) * grid_n_ + static_cast<int>(fx);
}

float RayAStar::cost_at(const GlobalMap& map, double x, double y, bool& lethal) const {
  int ix, iy;
  lethal = false;
  if (!map.cell_of(x, y, ix, iy)) return p_.unknown_cost;
  const float conf = std::min(1.f, map.confidence(ix, iy)), cost = map.cost(ix, iy);
  lethal = conf >= p_.lethal_confidence && cost >= p_.lethal_cost;
  // The far layer prices what the near layer does not know (never lethal: it is a guess).
  const float far_conf = std::min(1.f, map.far_confidence(ix, iy));
  const float prior = far_conf * map.far_cost(ix, iy) + (1.f - far_conf) * p_.unknown_cost;
  // Weak evidence counts for little: blend towards the prior by confidence.
  return conf * cost + (1.f - conf) * prior;
}

double RayAStar::cast(const GlobalMap& map, Vec2 p, double dx, double dy, double length,
                      double& mean_cost) const {
  const double step = map.resolution(), hw = p_.half_width_m;
  const int nlat = hw > 0 ? static_cast<int>(std::ceil(hw / step)) : 0;
  const int nsteps = std::max(1, static_cast<int>(std::ceil(length / step)));
  double sum = 0;
  for (int k = 1; k <= nsteps; ++k) {
    const double s = length * k / nsteps;
    const double x = p.x + s * dx, y = p.y + s * dy;
    bool lethal;
    const float c = cost_at(map, x, y, lethal);
    for (int j = 1; j <= nlat && !lethal; ++j) {
      const double off = hw * j / nlat;
      bool l1, l2;
      cost_at(map, x - off * dy, y + off * dx, l1);
      cost_at(map, x + off * dy, y - off * dx, l2);
      lethal = l1 || l2;
    }
    if (lethal) {
      // Stop a half width short of the obstacle so that the node is somewhere the robot fits.
      mean_cost = k > 1 ? sum / (k - 1) : 0.0;
      return std::max(0.0, s - step - hw);
    }
    sum += c;
  }
  mean_cost = sum / nsteps;
  return length;
}

bool RayAStar::push(double f, double g, int node) {
  if (n_heap_ >= static_cast<int>(heap_.size())) return false;
  heap_[n_heap_++] = {f, g, node};
  std::push_heap(heap_.begin(), heap_.begin() + n_heap_, Later{});
  return true;
}

int RayAStar::pop() {
  while (n_heap_ > 0) {
    std::pop_heap(heap_.begin(), heap_.begin() + n_heap_, Later{});
    const Entry e = heap_[--n_heap_];
    const Node& n = nodes_[e.node];
    if (!n.closed && e.g == n.g) return e.node;  // else stale: the node improved since
  }
  return -1;
}

int RayAStar::new_node() {
  return n_nodes_ < static_cast<int>(nodes_.size()) ? n_nodes_++ : -1;
}

bool RayAStar::relax(double x, double y, double g, int parent, int start, bool is_goal, Vec2 goal) {
  int i = -1, cell = -1;
  if (is_goal) {
    if (goal_node_ >= 0 && nodes_[goal_node_].g <= g) return true;
    if (goal_node_ < 0) goal_node_ = new_node();
    i = goal_node_;
  } else {
    cell = cell_of(x, y);
    if (cell < 0) return true;  // outside the search window: dropped
    const int occ = grid_[cell];
    if (occ >= 0 && nodes_[occ].g <= g) return true;
    // An open ordinary node is moved in place; a start or an expanded node stays (its route
    // is in use) and the cell gets a new node.
    i = (occ >= 0 && !nodes_[occ].closed && !nodes_[occ].is_start) ? occ : new_node();
    if (i >= 0) grid_[cell] = i;
  }
  if (i < 0) return false;
  const double h = std::hypot(goal.x - x, goal.y - y);
  nodes_[i] = {x, y, g, h, parent, start, cell, false, false, is_goal};
  return push(g + p_.heuristic_weight * h, g, i);
}

PlanResult RayAStar::plan(const GlobalMap& map, std::span<const Vec2> starts,
                          std::span<const double> start_costs, Vec2 goal) {
  if (starts.size() != start_costs.size())
    throw std::invalid_argument("ray A*: " + std::to_string(starts.size()) + " starts but " +
                                std::to_string(start_costs.size()) + " start costs");
  PlanResult res;
  n_nodes_ = 0;
  n_heap_ = 0;
  goal_node_ = -1;
  std::fill(grid_.begin(), grid_.end(), -1);

  // The window is centred between the starts and the goal.
  double cx = 0, cy = 0;
  int usable = 0;
  for (const Vec2& s : starts)
    if (std::isfinite(s.x) && std::isfinite(s.y)) {
      cx += s.x;
      cy += s.y;
      ++usable;
    }
  if (usable == 0 || !std::isfinite(goal.x) || !std::isfinite(goal.y)) return res;
  const double half = 0.5 * grid_n_ * p_.dedupe_cell_m;
  win_x0_ = 0.5 * (cx / usable + goal.x) - half;
  win_y0_ = 0.5 * (cy / usable + goal.y) - half;

  for (std::size_t k = 0; k < starts.size(); ++k) {
    const Vec2 s = starts[k];
    if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(start_costs[k])) continue;
    const int cell = cell_of(s.x, s.y);
    const int i = cell >= 0 ? new_node() : -1;
    if (i < 0) continue;
    const double g = start_costs[k], h = std::hypot(goal.x - s.x, goal.y - s.y);
    nodes_[i] = {s.x, s.y, g, h, -1, static_cast<int>(k), cell, false, true, false};
    if (grid_[cell] < 0 || nodes_[grid_[cell]].g > g) grid_[cell] = i;
    push(g + p_.heuristic_weight * h, g, i);
  }
  if (n_nodes_ == 0) return res;

  const double L = p_.ray_length_m, w = p_.cost_weight;
  const double min_child = std::min(p_.dedupe_cell_m, L);
  int end = -1;
  bool ok = true;
  for (int n; ok && (n = pop()) >= 0;) {
    nodes_[n].closed = true;
    ++res.expanded;
    if (nodes_[n].is_goal || nodes_[n].h <= p_.goal_radius_m) {
      end = n;
      break;
    }
    const Node& nd = nodes_[n];  // closed, so relax() never moves it
    for (int d = 0; ok && d < p_.directions; ++d) {
      // Not worth casting when the full ray's end cell is already reached for no more than the
      // cheapest this ray could cost (its length): that child would be dropped. The price: a
      // ray that would have stopped short at an obstacle loses its truncated child too.
      const int end_cell = cell_of(nd.x + L * dir_x_[d], nd.y + L * dir_y_[d]);
      if (end_cell >= 0 && grid_[end_cell] >= 0 && nodes_[grid_[end_cell]].g <= nd.g + L) continue;
      double mean;
      const double len = cast(map, {nd.x, nd.y}, dir_x_[d], dir_y_[d], L, mean);
      if (len < min_child) continue;
      ok = relax(nd.x + len * dir_x_[d], nd.y + len * dir_y_[d], nd.g + len * (1.0 + w * mean), n,
                 nd.start, false, goal);
    }
    if (ok && nd.h <= L && nd.h > 0) {
      const double dx = (goal.x - nd.x) / nd.h, dy = (goal.y - nd.y) / nd.h;
      double mean;
      if (cast(map, {nd.x, nd.y}, dx, dy, nd.h, mean) >= nd.h)
        ok = relax(goal.x, goal.y, nd.g + nd.h * (1.0 + w * mean), n, nd.start, true, goal);
    }
  }
  res.exhausted = !ok;
  res.nodes = n_nodes_;
  res.reached = end >= 0;
  if (end < 0) {
    // Best effort: the node that came closest to the goal, the cheaper on a tie.
    for (int i = 0; i < n_nodes_; ++i)
      if (end < 0 || nodes_[i].h < nodes_[end].h ||
          (nodes_[i].h == nodes_[end].h && nodes_[i].g < nodes_[end].g))
        end = i;
  }
  res.best_start = nodes_[end].start;
  res.cost = nodes_[end].g + (nodes_[end].is_goal ? 0.0 : nodes_[end].h);
  int len = 0;
  for (int i = end; i >= 0; i = nodes_[i].parent) ++len;
  int k = len;
  for (int i = end; i >= 0; i = nodes_[i].parent) path_[--k] = {nodes_[i].x, nodes_[i].y};
  res.path = std::span<const Vec2>(path_.data(), static_cast<std::size_t>(len));
  return res;
}

}  // namespace nearfar
