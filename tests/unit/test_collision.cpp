#include "hal/sim/collision.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace nearfar::sim {
namespace {

// Default footprint: x in [-0.5, 0.5], y in [-0.35, 0.35], body from 0.08 to 1.0 m.
class CollisionTest : public ::testing::Test {
 protected:
  void SetUp() override { set_ground(0.f); }

  void set_ground(float z) {
    HeightField& t = world.terrain;
    t.origin_x = t.origin_y = -50.0;
    t.resolution = 100.0;
    t.nx = t.ny = 2;
    t.z.assign(4, z);
    t.update_bounds();
  }
  int add(Shape shape, V3 c, V3 h, double yaw = 0.0, bool collides = true) {
    Primitive p;
    p.shape = shape;
    p.c = c;
    p.h = h;
    p.yaw = static_cast<float>(yaw);
    p.cos_yaw = static_cast<float>(std::cos(yaw));
    p.sin_yaw = static_cast<float>(std::sin(yaw));
    p.collides = collides;
    world.primitives.push_back(p);
    return static_cast<int>(world.primitives.size()) - 1;
  }
  int hit(const Pose2& pose = {}) {
    index = PrimitiveIndex(world, 1.0);
    return first_collision(world, index, pose, fp, scratch);
  }
  bool bump(const Pose2& pose = {}) {
    index = PrimitiveIndex(world, 1.0);
    return front_contact(world, index, pose, fp, scratch);
  }

  World world;
  PrimitiveIndex index;
  Footprint fp;
  std::vector<int> scratch;
};

TEST_F(CollisionTest, EmptyWorldIsFree) {
  EXPECT_EQ(hit(), -1);
}

TEST_F(CollisionTest, BoxAheadHitsOrMisses) {
  add(Shape::box, {1.0f, 0.f, 0.5f}, {0.3f, 0.3f, 0.5f});  // x from 0.7
  EXPECT_EQ(hit(), -1);
  EXPECT_EQ(hit({0.25, 0.0, 0.0}), 0);   // front at 0.75
  EXPECT_EQ(hit({0.25, 0.7, 0.0}), -1);  // beside it
  EXPECT_EQ(hit({0.25, 0.6, 0.0}), 0);   // side edges overlap by 0.05
}

TEST_F(CollisionTest, RobotYawTurnsTheFootprint) {
  add(Shape::box, {0.6f, 0.f, 0.5f}, {0.2f, 0.2f, 0.5f});  // x from 0.4
  EXPECT_EQ(hit({0.0, 0.0, 0.0}), 0);
  EXPECT_EQ(hit({0.0, 0.0, kPi / 2}), -1);  // sideways: reaches only 0.35 in x
  EXPECT_EQ(hit({0.0, 0.0, kPi}), 0);
}

TEST_F(CollisionTest, XOffsetMovesTheFootprintAhead) {
  add(Shape::box, {-0.6f, 0.f, 0.5f}, {0.2f, 0.2f, 0.5f});  // x up to -0.4
  EXPECT_EQ(hit(), 0);
  fp.x_offset = 0.2;
  EXPECT_EQ(hit(), -1);
}

TEST_F(CollisionTest, RotatedBoxUsesSeparatingAxes) {
  // A diamond off the footprint's front-left corner (0.5, 0.35): their bounding boxes overlap,
  // the near edge x + y = 1.067 clears the corner's 0.85.
  add(Shape::box, {0.75f, 0.6f, 0.5f}, {0.2f, 0.2f, 0.5f}, kPi / 4);
  EXPECT_EQ(hit(), -1);
  world.primitives[0].c = {0.6f, 0.5f, 0.5f};  // edge at 0.817: cuts the corner
  EXPECT_EQ(hit(), 0);
}

TEST_F(CollisionTest, CylinderIsACircle) {
  add(Shape::cylinder, {0.69f, 0.f, 0.5f}, {0.2f, 0.2f, 0.5f});
  EXPECT_EQ(hit(), 0);
  world.primitives[0].c.x = 0.71f;
  EXPECT_EQ(hit(), -1);
  // Diagonally off the corner: 0.212 from it, though inside the square around the circle.
  world.primitives[0].c = {0.65f, 0.5f, 0.5f};
  EXPECT_EQ(hit(), -1);
  world.primitives[0].c = {0.6f, 0.45f, 0.5f};  // 0.141 from the corner
  EXPECT_EQ(hit(), 0);
}

TEST_F(CollisionTest, BushAndEllipsoidUseTheirEllipse) {
  add(Shape::bush, {1.0f, 0.f, 0.5f}, {0.6f, 0.2f, 0.5f});  // reaches back to x = 0.4
  EXPECT_EQ(hit(), 0);
  world.primitives[0].h = {0.2f, 0.6f, 0.5f};  // only to x = 0.8
  EXPECT_EQ(hit(), -1);
  world.primitives[0].shape = Shape::ellipsoid;
  EXPECT_EQ(hit({0.35, 0.0, 0.0}), 0);
  // An ellipse near the corner: in its bounding box but not in the ellipse.
  world.primitives[0].c = {0.5f + 0.15f, 0.35f + 0.45f, 0.5f};
  world.primitives[0].h = {0.2f, 0.6f, 0.5f};
  EXPECT_EQ(hit(), -1);
  world.primitives[0].c = {0.5f + 0.1f, 0.35f + 0.3f, 0.5f};
  EXPECT_EQ(hit(), 0);
}

TEST_F(CollisionTest, LowObstaclesAreDrivenOver) {
  add(Shape::box, {0.f, 0.f, 0.025f}, {0.2f, 0.2f, 0.025f});  // 5 cm: under the 8 cm clearance
  EXPECT_EQ(hit(), -1);
  add(Shape::box, {0.3f, 0.f, 0.05f}, {0.1f, 0.1f, 0.05f});  // 10 cm rock
  EXPECT_EQ(hit(), 1);
}

TEST_F(CollisionTest, TableTopAtRobotHeightCollides) {
  add(Shape::box, {0.8f, 0.f, 0.7f}, {0.5f, 0.4f, 0.02f});  // top only, legs out of reach
  EXPECT_EQ(hit(), 0);
  fp.height = 0.6;  // a robot that fits under it
  EXPECT_EQ(hit(), -1);
}

TEST_F(CollisionTest, TreeCrownAboveIsNotHit) {
  add(Shape::ellipsoid, {0.f, 0.f, 3.f}, {1.5f, 1.5f, 1.f});  // even if marked collides
  add(Shape::bush, {0.f, 0.f, 3.f}, {1.5f, 1.5f, 1.f}, 0.0, false);
  EXPECT_EQ(hit(), -1);
  add(Shape::cylinder, {0.3f, 0.f, 1.f}, {0.1f, 0.1f, 1.f});  // the trunk
  EXPECT_EQ(hit(), 2);
}

TEST_F(CollisionTest, NonCollidingPrimitivesAreIgnored) {
  add(Shape::box, {0.f, 0.f, 0.5f}, {0.2f, 0.2f, 0.5f}, 0.0, false);
  EXPECT_EQ(hit(), -1);
}

TEST_F(CollisionTest, LowHangingCrownUsesItsSliceAtTheBodyTop) {
  // Centre 1.8, hz 1: at the body top (1.0 m) the slice has 0.6 of the radius: 0.9 m.
  add(Shape::ellipsoid, {0.5f + 0.85f, 0.f, 1.8f}, {1.5f, 1.5f, 1.f});
  EXPECT_EQ(hit(), 0);
  world.primitives[0].c.x = 0.5f + 0.95f;
  EXPECT_EQ(hit(), -1);
}

TEST_F(CollisionTest, HeightBandFollowsTheTerrain) {
  set_ground(2.f);
  add(Shape::box, {0.f, 0.f, 2.025f}, {0.2f, 0.2f, 0.025f});
  add(Shape::box, {0.f, 0.f, 0.5f}, {0.2f, 0.2f, 0.5f});  // buried
  EXPECT_EQ(hit(), -1);
  add(Shape::box, {0.f, 0.f, 2.5f}, {0.2f, 0.2f, 0.5f});
  EXPECT_EQ(hit(), 2);
}

TEST_F(CollisionTest, LowestIndexWins) {
  add(Shape::box, {5.f, 5.f, 0.5f}, {0.2f, 0.2f, 0.5f});
  add(Shape::box, {0.3f, 0.f, 0.5f}, {0.1f, 0.1f, 0.5f});
  add(Shape::cylinder, {-0.3f, 0.f, 0.5f}, {0.1f, 0.1f, 0.5f});
  EXPECT_EQ(hit(), 1);
}

TEST_F(CollisionTest, BumperStripIsJustAhead) {
  add(Shape::box, {0.53f + 0.2f, 0.f, 0.5f}, {0.2f, 0.2f, 0.5f});  // face 3 cm ahead
  EXPECT_EQ(hit(), -1);
  EXPECT_TRUE(bump());
  EXPECT_FALSE(bump({-0.03, 0.0, 0.0}));  // face 6 cm ahead
  EXPECT_FALSE(bump({0.0, 0.0, kPi}));    // behind
  EXPECT_TRUE(bump({0.0, 0.3, 0.0}));     // the strip spans the full width
  EXPECT_FALSE(bump({0.0, 0.6, 0.0}));
}

}  // namespace
}  // namespace nearfar::sim
