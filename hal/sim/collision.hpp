#pragma once
// Robot-versus-obstacle contact for the simulator: the robot is an oriented box above the
// ground; a primitive counts if it is marked `collides` and reaches into the box's height band
// (so a low rock is driven over and a tree crown or a table top above the robot is not hit).
// The horizontal tests are exact for every shape:
//   box       oriented rectangle, separating-axis test;
//   cylinder  circle of radius hx;
//   ellipsoid / bush  the horizontal ellipse of the widest slice inside the height band (the
//             full hx, hy when the centre is inside the band), tested exactly by scaling the
//             ellipse to a unit circle, which turns the footprint into a parallelogram. A bush
//             counts as solid: the robot cannot slip between its leaves.
// Ellipsoids, bushes and cylinders are axis-aligned as in raycast.cpp (yaw only turns boxes).
#include <vector>

#include "hal/sim/raycast.hpp"
#include "hal/sim/world.hpp"
#include "nav/core/geometry.hpp"

namespace nearfar::sim {

struct Footprint {
  double length = 1.0;  // along the robot's x
  double width = 0.7;
  double height = 1.0;      // top of the body above the ground under the robot
  double clearance = 0.08;  // lowest part of the body above the ground
  double x_offset = 0.0;    // footprint centre ahead of the axle (the pose's origin)
};

// A horizontal oriented rectangle in the world frame.
struct Rect2 {
  Vec2 c;
  double yaw = 0.0;
  double half_length = 0.0, half_width = 0.0;
};

// The footprint of the robot at `pose`.
Rect2 footprint_rect(const Pose2& pose, const Footprint& fp);
// Whether `prim` overlaps the prism `rect` x [z_lo, z_hi] (ignores prim.collides).
bool overlaps(const Primitive& prim, const Rect2& rect, double z_lo, double z_hi);

// The index of the first colliding primitive under the footprint at `pose`, or -1. `scratch` is
// the caller's buffer for the index query (cleared here), so that a step does not allocate.
int first_collision(const World& world, const PrimitiveIndex& index, const Pose2& pose,
                    const Footprint& fp, std::vector<int>& scratch);

// The bumper: whether a colliding primitive is within a strip `depth_m` deep across the full
// width just ahead of the footprint.
bool front_contact(const World& world, const PrimitiveIndex& index, const Pose2& pose,
                   const Footprint& fp, std::vector<int>& scratch, double depth_m = 0.05);

}  // namespace nearfar::sim
