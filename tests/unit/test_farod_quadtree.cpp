// FAR-OD's label quad-tree: labels accumulate per ground location into gr/(gr+ob), fade with a
// half-life, stay bounded, and the fixed pool refuses (and counts) rather than grows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

#include "nav/farod/label_quadtree.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

constexpr std::int64_t kSec = 1'000'000'000;

LabelQuadTreeParams no_decay() {
  LabelQuadTreeParams p;
  p.half_life_s = std::numeric_limits<double>::infinity();
  p.max_count = std::numeric_limits<float>::infinity();
  return p;
}

TEST(FarOdQuadTree, LeafSizeIsAPowerOfTwoSplitNoLargerThanAsked) {
  LabelQuadTreeParams p;
  p.side_m = 200.0;
  p.leaf_m = 0.25;
  const LabelQuadTree t(p);
  EXPECT_LE(t.leaf_size(), 0.25);
  EXPECT_GT(t.leaf_size(), 0.125);  // the coarsest such split
  EXPECT_DOUBLE_EQ(t.leaf_size() * std::ldexp(1.0, t.depth()), 200.0);
  const LabelQuadTree d{LabelQuadTreeParams{}};
  EXPECT_NEAR(d.leaf_size(), 0.2, 1e-12);  // the defaults match the global map's cells
}

TEST(FarOdQuadTree, LabelsAtOneLocationAccumulateIntoTraversability) {
  LabelQuadTree t(no_decay());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(t.insert(12.31, -4.07, FarOdLabel::kGround, 1.f, 0));
  ASSERT_TRUE(t.insert(12.31, -4.07, FarOdLabel::kObstacle, 1.f, 0));
  ASSERT_TRUE(t.insert(12.31, -4.07, FarOdLabel::kBlocked, 0.5f, 0));
  const LabelCell c = t.query(12.31, -4.07, 0);
  EXPECT_FLOAT_EQ(c.ground, 3.f);
  EXPECT_FLOAT_EQ(c.obstacle, 1.f);
  EXPECT_FLOAT_EQ(c.blocked, 0.5f);
  EXPECT_FLOAT_EQ(c.p_traversable, 3.f / 4.f);  // blocked labels are not in gr/(gr+ob)
  EXPECT_EQ(c.decision, LabelDecision::kGround);
  EXPECT_EQ(t.size(), 1);
}

TEST(FarOdQuadTree, WeightsCountAsFractionalLabels) {
  LabelQuadTree t(no_decay());
  t.insert(1.0, 1.0, FarOdLabel::kGround, 0.25f, 0);
  t.insert(1.0, 1.0, FarOdLabel::kObstacle, 0.75f, 0);
  const LabelCell c = t.query(1.0, 1.0, 0);
  EXPECT_FLOAT_EQ(c.p_traversable, 0.25f);
  EXPECT_EQ(c.decision, LabelDecision::kObstacle);
}

TEST(FarOdQuadTree, SameLeafSharesNeighbouringLeavesStaySeparate) {
  LabelQuadTree t(no_decay());
  const double s = t.leaf_size();
  // A point in the middle of some leaf, one just beside it in the same leaf, and the centres of
  // the four neighbours.
  const double x = 3.0 * s + 0.5 * s, y = -7.0 * s + 0.5 * s;
  t.insert(x, y, FarOdLabel::kGround, 1.f, 0);
  t.insert(x + 0.4 * s, y - 0.4 * s, FarOdLabel::kGround, 1.f, 0);
  t.insert(x + s, y, FarOdLabel::kObstacle, 1.f, 0);
  t.insert(x - s, y, FarOdLabel::kObstacle, 1.f, 0);
  t.insert(x, y + s, FarOdLabel::kObstacle, 1.f, 0);
  t.insert(x, y - s, FarOdLabel::kObstacle, 1.f, 0);
  EXPECT_EQ(t.size(), 5);
  const LabelCell c = t.query(x, y, 0);
  EXPECT_FLOAT_EQ(c.ground, 2.f);
  EXPECT_FLOAT_EQ(c.obstacle, 0.f);
  for (const auto& [dx, dy] : {std::pair{s, 0.0}, {-s, 0.0}, {0.0, s}, {0.0, -s}}) {
    const LabelCell n = t.query(x + dx, y + dy, 0);
    EXPECT_FLOAT_EQ(n.ground, 0.f);
    EXPECT_FLOAT_EQ(n.obstacle, 1.f);
  }
}

// Random points against a brute-force grid of the same leaf size: the quadrant descent must
// put every point in the leaf floor((x - x0) / leaf) says, no two cells shared.
TEST(FarOdQuadTree, AgreesWithAFlatGridOnRandomPoints) {
  LabelQuadTreeParams p = no_decay();
  p.centre_x = 37.0;
  p.centre_y = -12.0;
  p.side_m = 25.6;
  p.leaf_m = 0.2;
  LabelQuadTree t(p);
  const double x0 = p.centre_x - p.side_m / 2, y0 = p.centre_y - p.side_m / 2;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(x0, x0 + p.side_m), uy(y0, y0 + p.side_m);
  std::map<std::pair<int, int>, std::pair<float, float>> grid;  // ground, obstacle
  std::vector<std::pair<double, double>> pts;
  for (int i = 0; i < 3000; ++i) {
    // Clustered: half the points land near an earlier one, often in its leaf.
    double x = ux(rng), y = uy(rng);
    if (i % 2 == 1) {
      std::uniform_real_distribution<double> near(-0.3, 0.3);
      const auto& q = pts[rng() % pts.size()];
      x = std::clamp(q.first + near(rng), x0, x0 + p.side_m - 1e-9);
      y = std::clamp(q.second + near(rng), y0, y0 + p.side_m - 1e-9);
    }
    pts.emplace_back(x, y);
    const bool ground = rng() % 3 != 0;
    ASSERT_TRUE(t.insert(x, y, ground ? FarOdLabel::kGround : FarOdLabel::kObstacle, 1.f, 0));
    auto& g = grid[{static_cast<int>(std::floor((x - x0) / t.leaf_size())),
                    static_cast<int>(std::floor((y - y0) / t.leaf_size()))}];
    (ground ? g.first : g.second) += 1.f;
  }
  EXPECT_EQ(t.size(), static_cast<int>(grid.size()));
  for (const auto& [key, counts] : grid) {
    const double cx = x0 + (key.first + 0.5) * t.leaf_size();
    const double cy = y0 + (key.second + 0.5) * t.leaf_size();
    const LabelCell c = t.query(cx, cy, 0);
    ASSERT_FLOAT_EQ(c.ground, counts.first) << key.first << "," << key.second;
    ASSERT_FLOAT_EQ(c.obstacle, counts.second) << key.first << "," << key.second;
  }
}

TEST(FarOdQuadTree, PointsOutsideTheRootAreRefusedAndCounted) {
  LabelQuadTreeParams p = no_decay();
  p.centre_x = 10.0;
  p.side_m = 51.2;
  LabelQuadTree t(p);
  EXPECT_TRUE(t.insert(10.0 - 25.6, 0.0, FarOdLabel::kGround, 1.f, 0));   // min edge is inside
  EXPECT_FALSE(t.insert(10.0 + 25.6, 0.0, FarOdLabel::kGround, 1.f, 0));  // max edge is not
  EXPECT_FALSE(t.insert(10.0 - 25.7, 0.0, FarOdLabel::kGround, 1.f, 0));
  EXPECT_FALSE(t.insert(10.0, 26.0, FarOdLabel::kGround, 1.f, 0));
  EXPECT_FALSE(t.insert(std::nan(""), 0.0, FarOdLabel::kGround, 1.f, 0));
  EXPECT_FALSE(t.insert(0.0, std::numeric_limits<double>::infinity(), FarOdLabel::kGround, 1.f, 0));
  EXPECT_EQ(t.refused_outside(), 5);
  EXPECT_EQ(t.refused_full(), 0);
  EXPECT_EQ(t.size(), 1);
  EXPECT_FALSE(t.query(10.0 + 25.6, 0.0, 0).known());
}

TEST(FarOdQuadTree, ExhaustedPoolRefusesNewLocationsButKeepsAccumulating) {
  LabelQuadTreeParams p = no_decay();
  p.side_m = 102.4;  // depth 9 at 0.2 m
  p.max_nodes = 40;
  LabelQuadTree t(p);
  ASSERT_EQ(t.depth(), 9);
  // Points far apart need a branch of their own each: with a few, the pool runs out.
  int accepted = 0, refused_i = -1;
  auto point = [](int i) { return std::pair{-50.0 + 6.4 * i, i % 2 ? 40.0 : -40.0}; };
  for (int i = 0; i < 16; ++i) {
    const auto [x, y] = point(i);
    if (t.insert(x, y, FarOdLabel::kGround, 1.f, 0))
      ++accepted;
    else
      refused_i = i;
    EXPECT_LE(t.nodes_used(), t.capacity());
  }
  EXPECT_GT(accepted, 1);
  EXPECT_LT(accepted, 16);
  EXPECT_EQ(t.refused_full(), 16 - accepted);
  EXPECT_EQ(t.size(), accepted);
  // A refused location was not half built, and known locations still take labels.
  ASSERT_GE(refused_i, 0);
  EXPECT_FALSE(t.query(point(refused_i).first, point(refused_i).second, 0).known());
  const int used = t.nodes_used();
  EXPECT_FALSE(
      t.insert(point(refused_i).first, point(refused_i).second, FarOdLabel::kGround, 1.f, 0));
  EXPECT_EQ(t.nodes_used(), used);
  EXPECT_TRUE(t.insert(-50.0, -40.0, FarOdLabel::kObstacle, 1.f, 0));
  EXPECT_FLOAT_EQ(t.query(-50.0, -40.0, 0).obstacle, 1.f);
}

TEST(FarOdQuadTree, CountsHalveAfterOneHalfLife) {
  LabelQuadTreeParams p;
  p.half_life_s = 10.0;
  LabelQuadTree t(p);
  const std::int64_t t0 = 1000 * kSec;
  t.insert(2.0, 3.0, FarOdLabel::kGround, 8.f, t0);
  t.insert(2.0, 3.0, FarOdLabel::kObstacle, 4.f, t0);
  const LabelCell c1 = t.query(2.0, 3.0, t0 + 10 * kSec);
  EXPECT_NEAR(c1.ground, 4.f, 1e-4);
  EXPECT_NEAR(c1.obstacle, 2.f, 1e-4);
  EXPECT_FLOAT_EQ(c1.p_traversable, 8.f / 12.f);  // decay keeps the ratio
  EXPECT_NEAR(t.query(2.0, 3.0, t0 + 20 * kSec).ground, 2.f, 1e-4);
  // A query does not change the leaf; an insert decays it first, then adds.
  t.insert(2.0, 3.0, FarOdLabel::kObstacle, 1.f, t0 + 10 * kSec);
  const LabelCell c2 = t.query(2.0, 3.0, t0 + 10 * kSec);
  EXPECT_NEAR(c2.ground, 4.f, 1e-4);
  EXPECT_NEAR(c2.obstacle, 3.f, 1e-4);
  // Stamps from the past neither decay nor rewind.
  t.insert(2.0, 3.0, FarOdLabel::kGround, 1.f, t0);
  EXPECT_NEAR(t.query(2.0, 3.0, t0 + 10 * kSec).ground, 5.f, 1e-4);
  EXPECT_NEAR(t.query(2.0, 3.0, t0 + 20 * kSec).ground, 2.5f, 1e-4);
}

TEST(FarOdQuadTree, DecayFreesFadedLeavesForReuse) {
  LabelQuadTreeParams p;
  p.side_m = 102.4;
  p.max_nodes = 40;
  p.half_life_s = 1.0;
  LabelQuadTree t(p);
  // Fill the pool with distinct locations until one is refused.
  int accepted = 0;
  double rx = 0, ry = 0;
  for (int i = 0; i < 64; ++i) {
    const double x = -50.0 + 1.6 * i, y = (i % 4) * 25.0 - 40.0;
    if (!t.insert(x, y, FarOdLabel::kGround, 1.f, 0)) {
      rx = x;
      ry = y;
      break;
    }
    ++accepted;
  }
  ASSERT_GT(accepted, 1);
  ASSERT_EQ(t.refused_full(), 1);
  // A fresh label survives decay; the old ones fade below prune_below after 5 half-lives.
  EXPECT_TRUE(t.insert(-50.0, -40.0, FarOdLabel::kGround, 1.f, 5 * kSec));
  EXPECT_EQ(t.decay(5 * kSec), accepted - 1);
  EXPECT_EQ(t.size(), 1);
  EXPECT_EQ(t.nodes_used(), 1 + t.depth());  // the root and one branch
  EXPECT_TRUE(t.query(-50.0, -40.0, 5 * kSec).known());
  EXPECT_TRUE(t.insert(rx, ry, FarOdLabel::kGround, 1.f, 5 * kSec));
}

TEST(FarOdQuadTree, EmptyLocationIsUnknown) {
  LabelQuadTree t(no_decay());
  const LabelCell none = t.query(1.0, 1.0, 0);
  EXPECT_EQ(none.decision, LabelDecision::kUnknown);
  EXPECT_FALSE(none.known());
  EXPECT_FLOAT_EQ(none.confidence, 0.f);
  EXPECT_FLOAT_EQ(none.p_traversable, 0.5f);
  t.insert(1.0, 1.0, FarOdLabel::kGround, 1.f, 0);
  // The neighbour shares every internal node with the labelled leaf but is a leaf of its own.
  EXPECT_FALSE(t.query(1.0 + t.leaf_size(), 1.0, 0).known());
  FarOdLabel l;
  EXPECT_FALSE(to_label(none.decision, l));
}

TEST(FarOdQuadTree, DecisionsAndConfidence) {
  LabelQuadTreeParams p = no_decay();
  p.confident_count = 4.f;
  LabelQuadTree t(p);
  t.insert(0.5, 0.5, FarOdLabel::kGround, 1.f, 0);
  t.insert(0.5, 0.5, FarOdLabel::kObstacle, 1.f, 0);
  const LabelCell u = t.query(0.5, 0.5, 0);
  EXPECT_EQ(u.decision, LabelDecision::kUncertain);
  EXPECT_FLOAT_EQ(u.confidence, 0.5f);
  FarOdLabel l;
  EXPECT_FALSE(to_label(u.decision, l));

  t.insert(5.5, 0.5, FarOdLabel::kObstacle, 1.f, 0);
  EXPECT_EQ(t.query(5.5, 0.5, 0).decision, LabelDecision::kObstacle);
  EXPECT_FLOAT_EQ(t.query(5.5, 0.5, 0).confidence, 0.25f);
  for (int i = 0; i < 9; ++i) t.insert(5.5, 0.5, FarOdLabel::kObstacle, 1.f, 0);
  EXPECT_FLOAT_EQ(t.query(5.5, 0.5, 0).confidence, 1.f);
  ASSERT_TRUE(to_label(t.query(5.5, 0.5, 0).decision, l));
  EXPECT_EQ(l, FarOdLabel::kObstacle);

  // Blocked dominates only when it outweighs ground and obstacle together.
  t.insert(9.5, 0.5, FarOdLabel::kGround, 1.f, 0);
  t.insert(9.5, 0.5, FarOdLabel::kBlocked, 1.f, 0);
  EXPECT_EQ(t.query(9.5, 0.5, 0).decision, LabelDecision::kGround);
  t.insert(9.5, 0.5, FarOdLabel::kBlocked, 2.f, 0);
  const LabelCell b = t.query(9.5, 0.5, 0);
  EXPECT_EQ(b.decision, LabelDecision::kBlocked);
  EXPECT_FLOAT_EQ(b.confidence, 3.f / 4.f);
  EXPECT_FLOAT_EQ(b.p_traversable, 1.f);
}

TEST(FarOdQuadTree, BoundedCountLetsALongKnownCellChange) {
  LabelQuadTreeParams bounded = no_decay();
  bounded.max_count = 20.f;
  LabelQuadTree a(bounded), b(no_decay());
  for (int i = 0; i < 100; ++i) {
    a.insert(0.5, 0.5, FarOdLabel::kGround, 1.f, 0);
    b.insert(0.5, 0.5, FarOdLabel::kGround, 1.f, 0);
  }
  const LabelCell full = a.query(0.5, 0.5, 0);
  EXPECT_NEAR(full.ground + full.obstacle + full.blocked, 20.f, 1e-4);
  for (int i = 0; i < 40; ++i) {
    a.insert(0.5, 0.5, FarOdLabel::kObstacle, 1.f, 0);
    b.insert(0.5, 0.5, FarOdLabel::kObstacle, 1.f, 0);
  }
  EXPECT_EQ(a.query(0.5, 0.5, 0).decision, LabelDecision::kObstacle);
  EXPECT_EQ(b.query(0.5, 0.5, 0).decision, LabelDecision::kGround);  // 100 vs 40: still ground
}

TEST(FarOdQuadTree, ClearForgetsAndCanMoveTheRoot) {
  LabelQuadTree t(no_decay());
  t.insert(1.0, 1.0, FarOdLabel::kGround, 1.f, 0);
  t.clear();
  EXPECT_EQ(t.size(), 0);
  EXPECT_EQ(t.nodes_used(), 1);
  EXPECT_FALSE(t.query(1.0, 1.0, 0).known());
  EXPECT_FALSE(t.insert(300.0, 0.0, FarOdLabel::kGround, 1.f, 0));
  t.clear(300.0, 0.0);
  EXPECT_TRUE(t.insert(300.0, 0.0, FarOdLabel::kGround, 1.f, 0));
  EXPECT_FALSE(t.insert(1.0, 1.0, FarOdLabel::kGround, 1.f, 0));
}

TEST(FarOdQuadTree, InsertQueryAndDecayDoNotAllocate) {
  LabelQuadTree t{LabelQuadTreeParams{}};
  ASSERT_EQ(probe_news(), 2);
  const Allocations a = count_allocations([&] {
    for (int i = 0; i < 2000; ++i)
      t.insert(0.037 * i - 90.0, 0.05 * i - 50.0, FarOdLabel::kGround, 1.f, i * kSec / 10);
    volatile float sink = t.query(1.0, 1.0, 300 * kSec).ground;
    (void)sink;
    t.decay(300 * kSec);
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
}

TEST(FarOdQuadTree, BadParametersAndWeightsThrow) {
  auto with = [](auto f) {
    LabelQuadTreeParams p;
    f(p);
    return p;
  };
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.side_m = 0; })), std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.leaf_m = 300; })), std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.leaf_m = 1e-6; })), std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.max_nodes = 5; })), std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.half_life_s = 0; })), std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.max_count = std::nanf(""); })),
               std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.obstacle_below = 0.8f; })),
               std::invalid_argument);
  EXPECT_THROW(LabelQuadTree(with([](auto& p) { p.confident_count = 0; })), std::invalid_argument);
  LabelQuadTree t{LabelQuadTreeParams{}};
  EXPECT_THROW(t.insert(0, 0, FarOdLabel::kGround, 0.f, 0), std::invalid_argument);
  EXPECT_THROW(t.insert(0, 0, FarOdLabel::kGround, std::nanf(""), 0), std::invalid_argument);
  try {
    LabelQuadTree(with([](auto& p) { p.half_life_s = -1; }));
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("half_life_s"), std::string::npos) << e.what();
  }
}

}  // namespace
