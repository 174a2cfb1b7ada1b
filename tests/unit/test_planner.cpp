#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

#include "nav/map/global_map.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/plan/maneuver.hpp"
#include "nav/plan/ray_astar.hpp"
#include "nav/plan/ray_caster.hpp"
#include "nav/plan/steering.hpp"

#include "alloc_probe.hpp"
#include "planner_maps.hpp"

namespace {

using namespace nearfar;
using planner_maps::seen;
using planner_maps::wedge_seen_by_the_camera;

// ---- ray A* ----

GlobalMap open_map() {
  GlobalMapParams p;
  p.origin_x = p.origin_y = -30;
  p.width = p.height = 300;
  return GlobalMap(p);
}

// Lethal, seen cells over a world rectangle (or, in the far layer, FAR-OD's surest obstacle).
void wall(GlobalMap& m, double x0, double x1, double y0, double y1,
          MapLayer layer = MapLayer::kNear) {
  const float conf = layer == MapLayer::kNear ? 1.f : 0.8f;
  for (int iy = 0; iy < m.height(); ++iy)
    for (int ix = 0; ix < m.width(); ++ix) {
      const Vec2 c = m.centre_of(ix, iy);
      if (c.x >= x0 && c.x < x1 && c.y >= y0 && c.y < y1) m.set_cell(ix, iy, 1.f, conf, layer);
    }
}

// Candidates like the fan's: 5 m out across +-50 degrees, each costing its 5 m.
struct Fan {
  std::vector<Vec2> pts;
  std::vector<double> costs;
  std::vector<double> headings;
};
Fan candidate_fan(int n = 21) {
  Fan f;
  for (int i = 0; i < n; ++i) {
    const double a = deg2rad(-50 + 100.0 * i / (n - 1));
    f.pts.push_back({5 * std::cos(a), 5 * std::sin(a)});
    f.costs.push_back(5.0);
    f.headings.push_back(a);
  }
  return f;
}

TEST(RayAStar, OpenMapBestCandidatePointsAtGoal) {
  const GlobalMap m = open_map();
  RayAStar astar;
  const Fan f = candidate_fan();
  for (const Vec2 goal : {Vec2{20, 10}, Vec2{20, -6}, Vec2{22, 0}}) {
    const PlanResult r = astar.plan(m, f.pts, f.costs, goal);
    ASSERT_TRUE(r.reached);
    ASSERT_GE(r.best_start, 0);
    EXPECT_NEAR(f.headings[r.best_start], std::atan2(goal.y, goal.x), deg2rad(12))
        << goal.x << "," << goal.y;
    ASSERT_GE(r.path.size(), 2u);
    EXPECT_EQ(r.path.front().x, f.pts[r.best_start].x);
    EXPECT_LE(std::hypot(r.path.back().x - goal.x, r.path.back().y - goal.y), 1.0 + 1e-9);
    // Unknown ground costs 1 + 4 * 0.3 per metre; the route is not much longer than straight.
    const double straight =
        std::hypot(goal.x - f.pts[r.best_start].x, goal.y - f.pts[r.best_start].y);
    EXPECT_GT(r.cost, 5.0 + 2.2 * (straight - 1.0));  // may stop within the 1 m goal radius
    EXPECT_LT(r.cost, 5.0 + 2.2 * straight * 1.15);
  }
}

// Wall at x = 8..8.4 across y = -15..15 with a 2.4 m opening at y = 3..5.4 (left of the robot).
GlobalMap walled_map() {
  GlobalMap m = open_map();
  wall(m, 8.0, 8.4, -15.0, 3.0);
  wall(m, 8.0, 8.4, 5.4, 15.0);
  return m;
}

TEST(RayAStar, WallWithOpeningOnTheLeftGoesLeftThroughIt) {
  const GlobalMap m = walled_map();
  RayAStar astar;
  const Fan f = candidate_fan();
  const PlanResult r = astar.plan(m, f.pts, f.costs, {20, 0});
  ASSERT_TRUE(r.reached);
  EXPECT_GT(f.headings[r.best_start], deg2rad(5));
  int crossings = 0;
  for (std::size_t i = 0; i + 1 < r.path.size(); ++i) {
    const Vec2 a = r.path[i], b = r.path[i + 1];
    if ((a.x - 8.2) * (b.x - 8.2) > 0) continue;
    const double y = a.y + (b.y - a.y) * (8.2 - a.x) / (b.x - a.x);
    EXPECT_GT(y, 3.0);
    EXPECT_LT(y, 5.4);
    ++crossings;
  }
  EXPECT_EQ(crossings, 1);
  // The same map without the wall plans straight: the wall is what moved the choice.
  const PlanResult open = astar.plan(open_map(), f.pts, f.costs, {20, 0});
  EXPECT_NEAR(f.headings[open.best_start], 0.0, deg2rad(6));
  EXPECT_GT(r.cost, open.cost);
}

// A closed box, 0.4 m thick, around the goal at (20, 0).
void box_around_goal(GlobalMap& m, MapLayer layer) {
  wall(m, 16.0, 24.0, -4.0, -3.6, layer);
  wall(m, 16.0, 24.0, 3.6, 4.0, layer);
  wall(m, 16.0, 16.4, -4.0, 4.0, layer);
  wall(m, 23.6, 24.0, -4.0, 4.0, layer);
}

TEST(RayAStar, UnreachableGoalIsBestEffortAndSaysSo) {
  GlobalMap m = open_map();
  box_around_goal(m, MapLayer::kNear);
  RayAStarParams p;
  p.search_extent_m = 60;
  p.max_nodes = 6000;
  RayAStar astar(p);
  const Fan f = candidate_fan();
  const PlanResult r = astar.plan(m, f.pts, f.costs, {20, 0});
  EXPECT_FALSE(r.reached);
  ASSERT_GE(r.best_start, 0);
  ASSERT_GE(r.path.size(), 2u);
  // Ends outside the box, as close to the goal as it gets (a half width off the wall).
  const Vec2 end = r.path.back();
  EXPECT_TRUE(end.x < 16.0 || end.x > 24.0 || std::abs(end.y) > 4.0) << end.x << "," << end.y;
  EXPECT_LT(std::hypot(end.x - 20.0, end.y), 5.5);
}

// FAR-OD's obstacles price routes and never wall them: a thick far wall with an opening is
// gone round through the opening, as a near one is, but a far box around the goal still lets
// the search reach it (through the box, at its price), where a near box does not.
TEST(RayAStar, FarLayerPricesRoutesButNeverWalls) {
  const Fan f = candidate_fan();
  RayAStarParams p;
  p.search_extent_m = 60;
  p.max_nodes = 6000;
  RayAStar astar(p);
  GlobalMap m = open_map();
  wall(m, 8.0, 14.0, -15.0, 3.0, MapLayer::kFar);
  wall(m, 8.0, 14.0, 5.4, 15.0, MapLayer::kFar);
  const PlanResult r = astar.plan(m, f.pts, f.costs, {20, 0});
  ASSERT_TRUE(r.reached);
  EXPECT_GT(f.headings[r.best_start], deg2rad(5));
  const PlanResult open = astar.plan(open_map(), f.pts, f.costs, {20, 0});
  EXPECT_GT(r.cost, open.cost);

  GlobalMap boxed = open_map();
  box_around_goal(boxed, MapLayer::kFar);
  const PlanResult in = astar.plan(boxed, f.pts, f.costs, {20, 0});
  EXPECT_TRUE(in.reached);
  // Crossing the box's 0.4 m side costs 1 + 4 * (0.8 + 0.2 * 0.3) per metre, not 2.2.
  EXPECT_GT(in.cost, open.cost);
  EXPECT_LT(in.cost, open.cost + 2.0);
}

TEST(RayAStar, ExhaustingNodesSaysSo) {
  RayAStarParams p;
  p.max_nodes = 200;
  RayAStar astar(p);
  const Fan f = candidate_fan();
  const PlanResult r = astar.plan(open_map(), f.pts, f.costs, {25, 0});
  EXPECT_FALSE(r.reached);
  EXPECT_TRUE(r.exhausted);
  EXPECT_LE(r.nodes, 200);
  EXPECT_GE(r.best_start, 0);
  EXPECT_GE(r.path.size(), 2u);
}

TEST(RayAStar, Deterministic) {
  const GlobalMap m = walled_map();
  const Fan f = candidate_fan(51);
  RayAStar a, b;
  const PlanResult r1 = a.plan(m, f.pts, f.costs, {20, -1});
  const std::vector<Vec2> p1(r1.path.begin(), r1.path.end());
  a.plan(m, f.pts, f.costs, {-5, 12});  // something else in between
  const PlanResult r2 = a.plan(m, f.pts, f.costs, {20, -1});
  const PlanResult r3 = b.plan(m, f.pts, f.costs, {20, -1});
  for (const PlanResult* r : {&r2, &r3}) {
    EXPECT_EQ(r->best_start, r1.best_start);
    EXPECT_EQ(r->cost, r1.cost);
    EXPECT_EQ(r->expanded, r1.expanded);
    ASSERT_EQ(r->path.size(), p1.size());
    for (std::size_t i = 0; i < p1.size(); ++i) {
      EXPECT_EQ(r->path[i].x, p1[i].x);
      EXPECT_EQ(r->path[i].y, p1[i].y);
    }
  }
}

TEST(RayAStar, BadInput) {
  RayAStar astar;
  const GlobalMap m = open_map();
  const std::vector<Vec2> pts{{1, 0}, {2, 0}};
  const std::vector<double> costs{1.0};
  EXPECT_THROW(astar.plan(m, pts, costs, {5, 0}), std::invalid_argument);
  const PlanResult none = astar.plan(m, {}, {}, {5, 0});
  EXPECT_EQ(none.best_start, -1);
  EXPECT_TRUE(none.path.empty());
  RayAStarParams p;
  p.directions = 2;
  EXPECT_THROW(RayAStar{p}, std::invalid_argument);
}

// ---- steering: the whole local + global loop on one frame ----

struct Loop {
  RayCaster caster;
  RayAStar astar;
  Steering steering;
  GlobalMap global = open_map();
  RayFan fan;
  Candidates cands;
  DriveDecision step(const VehicleMap& vm, const Pose2& pose, Vec2 goal) {
    caster.cast(vm, fan);
    global.write(vm, pose);
    steering.candidates(fan, pose, cands);
    const PlanResult r = astar.plan(global, cands.points(), cands.costs(), goal);
    const Pose2 g = pose.relative({goal.x, goal.y, 0});
    return steering.decide(fan, cands, r.best_start, std::atan2(g.y, g.x));
  }
};

TEST(Steering, SymmetricObstaclesDriveStraight) {
  Loop loop;
  const VehicleMap vm =
      seen(10.0, [](double x, double y) { return std::hypot(x - 3.0, std::abs(y) - 1.5) < 0.4; });
  const DriveDecision d = loop.step(vm, {0, 0, 0}, {20, 0});
  EXPECT_FALSE(d.blocked);
  // Straight on, give or take one ray (2 degrees): the global map's grid decides between the
  // rays next to the middle one, whose routes differ by less than a cell's worth of cost.
  EXPECT_LE(std::abs(d.ray - 25), 1);
  EXPECT_LE(std::abs(d.heading_rad), deg2rad(100.0 / 51) + 1e-9);
  EXPECT_LE(std::abs(d.curvature), 0.035);
  EXPECT_GT(d.speed_mps, 0.5);
  const WheelSpeeds w = to_wheels(d, 0.6, 2.0);
  EXPECT_NEAR(w.left_mps, w.right_mps, 0.025);
}

TEST(Steering, ObstacleOnTheLeftTurnsRight) {
  Loop loop;
  const VehicleMap vm =
      seen(10.0, [](double x, double y) { return std::hypot(x - 2.0, y - 0.5) < 0.6; });
  const Pose2 pose{3.0, -2.0, 0.4};  // anywhere: the decision is in the robot frame
  const Pose2 ahead = pose.compose({20, 0, 0});
  const DriveDecision d = loop.step(vm, pose, {ahead.x, ahead.y});
  EXPECT_FALSE(d.blocked);
  EXPECT_LT(d.heading_rad, 0.0);
  EXPECT_LT(d.curvature, 0.0);
  EXPECT_GE(loop.fan.ray[d.ray].free_m, 1.5);
  EXPECT_FALSE(loop.fan.ray[25].free_m >= 1.5);  // straight on was blocked
  const WheelSpeeds w = to_wheels(d, 0.6, 2.0);
  EXPECT_GT(w.left_mps, w.right_mps);
}

// The goal is 45 degrees to the left, outside the camera's 66-degree view: the robot turns on
// the spot to look that way, and drives only once it sees the ground there.
TEST(Steering, AnUnlookedWayIsTurnedToOnTheSpotThenDriven) {
  RayCastParams rp;
  rp.seen_from_m = 1.7;
  rp.view_half_deg = 33;
  Loop loop;
  loop.caster = RayCaster{rp};
  const VehicleMap vm = wedge_seen_by_the_camera(false);
  const Vec2 goal{20 * std::cos(deg2rad(45)), 20 * std::sin(deg2rad(45))};
  DriveDecision d = loop.step(vm, {0, 0, 0}, goal);
  EXPECT_FALSE(d.blocked);
  EXPECT_TRUE(loop.fan.ray[d.ray].unlooked);
  EXPECT_GT(d.heading_rad, deg2rad(33));
  EXPECT_EQ(d.speed_mps, 0.0);
  EXPECT_GT(d.turn_rate_radps, 0.0);
  const WheelSpeeds w = to_wheels(d, 0.6, 2.0);
  EXPECT_LT(w.left_mps, 0.0);
  EXPECT_GT(w.right_mps, 0.0);
  // Turned 40 degrees left, the same view of the ground now lies the goal's way.
  Loop turned;
  turned.caster = RayCaster{rp};
  d = turned.step(vm, {0, 0, deg2rad(40)}, goal);
  EXPECT_FALSE(turned.fan.ray[d.ray].unlooked);
  EXPECT_GT(d.speed_mps, 0.0);
  // Where the robot may not turn (the navigator's memory knows something within its sweep),
  // the unlooked rays are no candidates: it drives the best way it sees.
  Candidates all, looked;
  Steering s;
  s.candidates(loop.fan, {0, 0, 0}, all);
  s.candidates(loop.fan, {0, 0, 0}, looked, true);
  ASSERT_GT(looked.count, 0);
  EXPECT_LT(looked.count, all.count);
  for (int k = 0; k < looked.count; ++k) EXPECT_FALSE(loop.fan.ray[looked.ray[k]].unlooked) << k;
  d = s.decide(loop.fan, looked, -1, std::atan2(goal.y, goal.x));
  EXPECT_FALSE(d.blocked);
  EXPECT_FALSE(loop.fan.ray[d.ray].unlooked);
  EXPECT_GT(d.speed_mps, 0.0);
  EXPECT_GT(d.heading_rad, 0.0);  // the looked ray nearest the goal's side
}

TEST(Steering, SpeedFallsNearObstaclesAndWithCost) {
  Steering s;
  RayFan fan;
  fan.count = 1;
  fan.ray[0].heading_rad = 0;
  Candidates c;
  c.count = 1;
  c.ray[0] = 0;
  fan.ray[0].free_m = 5.0;
  const double far = s.decide(fan, c, 0, 0).speed_mps;
  fan.ray[0].free_m = 2.0;
  const double near = s.decide(fan, c, 0, 0).speed_mps;
  fan.ray[0].mean_cost = 0.5f;
  const double near_costly = s.decide(fan, c, 0, 0).speed_mps;
  EXPECT_DOUBLE_EQ(far, s.params().max_speed_mps);
  EXPECT_LT(near, far);
  EXPECT_LT(near_costly, near);
  EXPECT_GE(near_costly, s.params().min_speed_mps);
}

TEST(Steering, CurvatureIsLimited) {
  SteeringParams p;
  p.max_curvature = 0.5;
  Steering s(p);
  RayFan fan;
  fan.count = 2;
  fan.ray[0] = {deg2rad(30), 1.5, false, 0.f, 1.f, {}};  // 2 sin(30) / 1.5 = 0.67 unlimited
  fan.ray[1] = {deg2rad(-30), 1.5, false, 0.f, 1.f, {}};
  fan.ray[2] = {deg2rad(10), 5.0, false, 0.f, 1.f, {}};
  Candidates c;
  c.count = 2;
  c.ray[0] = 0;
  c.ray[1] = 1;
  EXPECT_DOUBLE_EQ(s.decide(fan, c, 0, 0).curvature, 0.5);
  EXPECT_DOUBLE_EQ(s.decide(fan, c, 1, 0).curvature, -0.5);
  // Within the limit the arc goes through the point a lookahead along the ray.
  fan.count = 3;
  c.ray[0] = 2;
  EXPECT_NEAR(s.decide(fan, c, 0, 0).curvature, 2 * std::sin(deg2rad(10)) / 2.0, 1e-12);
}

TEST(Steering, AllBlockedTurnsInPlaceThenManeuverBacksUpAndTurns) {
  Loop loop;
  // A wall across 1 m ahead, a little more open on the right.
  const VehicleMap vm =
      seen(10.0, [](double x, double y) { return x >= 1.0 + 0.2 * (y < 0) && x < 1.5; });
  DriveDecision d = loop.step(vm, {0, 0, 0}, {20, 0});
  ASSERT_TRUE(d.blocked);
  EXPECT_EQ(loop.cands.count, 0);
  EXPECT_EQ(d.speed_mps, 0.0);
  EXPECT_LT(d.turn_rate_radps, 0.0);  // towards the rays that are free longest
  const WheelSpeeds w = to_wheels(d, 0.6, 2.0);
  EXPECT_DOUBLE_EQ(w.left_mps, -w.right_mps);
  EXPECT_GT(w.left_mps, 0.0);

  // The robot stays stuck facing the wall: Maneuver backs up 1 m, turns 90 degrees, drives.
  Maneuver m;
  Pose2 odom;
  std::vector<ManeuverState> states{m.state()};
  double backed = 0.0, yaw_at_turn = 0.0, turned = 0.0;
  for (int k = 0; k < 300; ++k) {
    const DriveDecision out = m.update(d, k * 100'000'000LL, odom);
    if (m.state() != states.back()) {
      states.push_back(m.state());
      if (m.state() == ManeuverState::turn) yaw_at_turn = odom.yaw;
      if (m.state() == ManeuverState::drive) {
        turned = wrap_angle(odom.yaw - yaw_at_turn);
        break;
      }
    }
    if (m.state() == ManeuverState::back_up) {
      EXPECT_LT(out.speed_mps, 0.0);
      backed -= out.speed_mps * 0.1;
    }
    if (m.state() == ManeuverState::turn) {
      EXPECT_EQ(out.speed_mps, 0.0);
      EXPECT_LT(out.turn_rate_radps, 0.0);  // the way the blocked decision turned
    }
    // Odometry of a robot doing what it is told (the wall never goes away in this test).
    odom.x += out.speed_mps * std::cos(odom.yaw) * 0.1;
    odom.y += out.speed_mps * std::sin(odom.yaw) * 0.1;
    odom.yaw = wrap_angle(odom.yaw + (out.speed_mps == 0.0 ? out.turn_rate_radps : 0.0) * 0.1);
  }
  ASSERT_EQ(states.size(), 4u);
  EXPECT_EQ(states[1], ManeuverState::back_up);
  EXPECT_EQ(states[2], ManeuverState::turn);
  EXPECT_EQ(states[3], ManeuverState::drive);
  EXPECT_GE(backed, 1.0 - 1e-9);
  EXPECT_LT(backed, 1.05);
  EXPECT_NEAR(turned, -deg2rad(90), 0.1);
}

TEST(Maneuver, FreeRayResetsTheBlockedCount) {
  ManeuverParams p;
  p.blocked_frames = 3;
  Maneuver m(p);
  DriveDecision blocked, free;
  blocked.turn_rate_radps = 0.8;
  free.blocked = false;
  free.speed_mps = 1.0;
  for (int k = 0; k < 20; ++k) {
    m.update(k % 3 == 2 ? free : blocked, k * 100'000'000LL, {});
    EXPECT_EQ(m.state(), ManeuverState::drive) << k;
  }
  for (int k = 0; k < 4; ++k) m.update(blocked, (20 + k) * 100'000'000LL, {});
  EXPECT_EQ(m.state(), ManeuverState::back_up);
  // Wheels that do not move: the back-up gives up after its timeout and turns.
  m.update(blocked, (24 + 81) * 100'000'000LL, {});
  EXPECT_EQ(m.state(), ManeuverState::turn);
}

TEST(Wheels, TurnInPlaceAndSaturation) {
  DriveDecision d;
  d.turn_rate_radps = 1.0;
  WheelSpeeds w = to_wheels(d, 0.6, 2.0);
  EXPECT_DOUBLE_EQ(w.left_mps, -0.3);
  EXPECT_DOUBLE_EQ(w.right_mps, 0.3);
  d = {};
  d.blocked = false;
  d.speed_mps = 2.0;
  d.curvature = 1.0;  // wheels 1.4 and 2.6: scaled to keep the curvature
  w = to_wheels(d, 0.6, 2.0);
  EXPECT_DOUBLE_EQ(w.right_mps, 2.0);
  EXPECT_NEAR(w.left_mps, 2.0 * 1.4 / 2.6, 1e-12);
  EXPECT_THROW(to_wheels(d, 0.0, 1.0), std::invalid_argument);
}

TEST(Planner, PerFrameCallsDoNotAllocate) {
  Loop loop;
  const VehicleMap vm = seen(10.0, [](double x, double y) { return std::hypot(x - 3, y) < 0.5; });
  wall(loop.global, 8.0, 8.4, -15.0, 3.0);
  loop.step(vm, {0, 0, 0}, {20, 0});
  const Allocations a = count_allocations([&] {
    for (int k = 0; k < 3; ++k) loop.step(vm, {0.2 * k, 0.1 * k, 0.05 * k}, {20, 0});
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
  EXPECT_EQ(probe_news(), 2);  // the counter itself works
}

}  // namespace
