#pragma once
// The global planner of Hadsell et al.: "a modified A* algorithm which operates on rays rather
// than grid cells". Nodes are points; from each node K rays of length L are cast in the global
// map, stopping short of lethal cells, and each ray's end is a child. The search starts from
// every candidate waypoint of the local ray fan at once (each with the cost of reaching it) and
// reports which candidate the cheapest route to the goal leaves from.
//
// Unknown ground costs unknown_cost, optimistic on purpose: unexplored ground is probably
// passable, which is what makes a stereo-only robot drive into dead ends (the paper's FAST-OD
// runs) and what lets FAR-OD's long-range costs steer it away. Those come from the map's far
// layer: where the near layer is unsure, the far cost (blended by its confidence towards
// unknown_cost) takes unknown_cost's place, so a far obstacle makes a route dearer (cost 1 at
// FAR-OD's top confidence 0.8: 1 + cost_weight * 0.86 per metre against 2.2 unknown) but never
// stops a ray; only the near layer's measured obstacles are lethal.
#include <cstdint>
#include <span>
#include <vector>

#include "nav/core/geometry.hpp"
#include "nav/map/global_map.hpp"

namespace nearfar {

struct RayAStarParams {
  int directions = 16;  // rays per node, evenly spaced over 360 degrees
  double ray_length_m = 3.0;
  float lethal_cost = 0.7f;        // a seen cell at least this costly stops a ray...
  float lethal_confidence = 0.1f;  // ...if seen with at least this confidence
  float unknown_cost = 0.3f;       // cost of never-seen ground (and of ground outside the map)
  double cost_weight = 4.0;        // edge cost = length * (1 + cost_weight * mean cost)
  double half_width_m = 0.45;      // rays check a corridor this wide each side (robot + margin)
  double goal_radius_m = 1.0;      // a node this close to the goal reaches it
  double dedupe_cell_m = 1.0;      // one node per cell of this size: bounds the search
  double search_extent_m = 200.0;  // side of the square searched, centred between start and goal
  int max_nodes = 20000;
  // f = g + heuristic_weight * distance. 1 keeps A* optimal; since a metre of unknown ground
  // costs 1 + cost_weight * unknown_cost (2.2 by default) the plain distance is a loose bound,
  // and a weight > 1 (weighted A*, routes at most that factor dearer) expands far fewer nodes.
  double heuristic_weight = 1.0;
};

struct PlanResult {
  bool reached = false;    // the goal (within goal_radius_m) was reached; false = best effort
  bool exhausted = false;  // the search stopped at max_nodes (or its heap filled)
  int best_start = -1;     // index into the starts; -1 when no start was usable
  // Cost of the route from the start node, including the start's cost, plus the straight-line
  // distance still left to the goal (0 when the goal node itself was reached).
  double cost = 0.0;
  int expanded = 0;  // nodes expanded
  int nodes = 0;     // nodes created
  // World-frame polyline from the chosen start to where the route ends. Points into the
  // planner's buffer: valid until the next plan().
  std::span<const Vec2> path;
};

class RayAStar {
 public:
  explicit RayAStar(const RayAStarParams& params = {});
  const RayAStarParams& params() const { return p_; }

  // Plans from the starts (world frame; start_costs[i] = cost already paid to reach starts[i],
  // in the same units as edge costs) to the goal. Does not allocate.
  //
  // When the goal cannot be reached (walled off, or the search hits max_nodes first) the
  // result is best effort: the route to the node that came closest to the goal (ties: the
  // cheaper), reached = false. Not the best node by f = g + h: with a consistent heuristic f
  // never decreases along a route, so that node would always be a bare start.
  PlanResult plan(const GlobalMap& map, std::span<const Vec2> starts,
                  std::span<const double> start_costs, Vec2 goal);

  // Casts one ray from p: how far it gets before the corridor meets a lethal cell (at most
  // length) and the mean cost along the way. Exposed for tests and the bench.
  double cast(const GlobalMap& map, Vec2 p, double dx, double dy, double length,
              double& mean_cost) const;

 private:
  struct Node {
    double x, y, g, h;
    int parent;
    int start;  // index of the start this route leaves from
    int cell;   // dedupe cell, -1 outside the search window
    bool closed;
    bool is_start;
    bool is_goal;
  };
  struct Entry {
    double f;
    double g;  // the node's g when pushed: stale entries are skipped
    int node;
  };
  int cell_of(double x, double y) const;
  float cost_at(const GlobalMap& map, double x, double y, bool& lethal) const;
  bool push(double f, double g, int node);
  int pop();
  // Adds or improves the node in (x, y)'s dedupe cell; returns false when the pool is full.
  bool relax(double x, double y, double g, int parent, int start, bool is_goal, Vec2 goal);
  int new_node();

  RayAStarParams p_;
  std::vector<Node> nodes_;
  std::vector<Entry> heap_;
  std::vector<int> grid_;  // dedupe window: node index per cell, -1 empty
  std::vector<Vec2> path_;
  std::vector<double> dir_x_, dir_y_;
  int n_nodes_ = 0, n_heap_ = 0, grid_n_ = 0;
  int goal_node_ = -1;  // the goal has its own node, outside the dedupe grid
  double win_x0_ = 0, win_y0_ = 0;
};

}  // namespace nearfar
