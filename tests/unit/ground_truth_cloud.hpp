#pragma once
// Point clouds from the simulated camera's ground-truth depth, for the tests of the stages after
// stereo (ground plane, FAST-OD): exact points, so that those stages are tested alone.
#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/core/calibration.hpp"
#include "nav/core/point_cloud.hpp"

namespace nearfar::sim::truth {

// The robot's chassis in the world: the ground point under the axle centre and its axes.
struct Chassis {
  V3 base;
  V3 fwd{1, 0, 0}, left{0, 1, 0}, up{0, 0, 1};
  V3 to_world(V3 p) const { return base + fwd * p.x + left * p.y + up * p.z; }
};

// The chassis as the renderer places it: on the terrain, tilted by the local slope, then
// pitched (nose down positive) and rolled (right side down positive) by extra angles, as if one
// wheel were on a rock.
inline Chassis chassis_at(const World& w, const Pose2& robot, double pitch_deg = 0.0,
                          double roll_deg = 0.0) {
  const float cy = static_cast<float>(std::cos(robot.yaw)),
              sy = static_cast<float>(std::sin(robot.yaw));
  const Vec2 g = w.terrain.gradient(robot.x, robot.y);
  Chassis c;
  c.fwd = normalized({cy, sy, static_cast<float>(g.x * cy + g.y * sy)});
  const V3 left0 = normalized({-sy, cy, static_cast<float>(-g.x * sy + g.y * cy)});
  c.up = normalized(cross(c.fwd, left0));
  c.left = cross(c.up, c.fwd);
  c.base = {static_cast<float>(robot.x), static_cast<float>(robot.y),
            w.terrain.height(robot.x, robot.y)};
  // REP-103 pitch about left (nose down positive), then roll about the new forward axis.
  const float p = static_cast<float>(deg2rad(pitch_deg)), r = static_cast<float>(deg2rad(roll_deg));
  const V3 f1 = c.fwd * std::cos(p) - c.up * std::sin(p);
  const V3 u1 = c.up * std::cos(p) + c.fwd * std::sin(p);
  c.fwd = f1;
  c.up = u1 * std::cos(r) - c.left * std::sin(r);  // left side up
  c.left = cross(c.up, c.fwd);
  return c;
}

// The left camera's axes in the robot frame (OpenCV axes: x right, y down, z forward).
struct CameraAxes {
  V3 origin, x, y, z;
};
inline CameraAxes camera_in_robot(const StereoCalibration& c) {
  const float p = static_cast<float>(deg2rad(c.camera_pitch_deg));
  CameraAxes a;
  a.origin = {static_cast<float>(c.mount_x_m), static_cast<float>(c.mount_y_m),
              static_cast<float>(c.camera_height_m)};
  a.z = {std::cos(p), 0.f, -std::sin(p)};
  a.x = {0.f, -1.f, 0.f};
  a.y = cross(a.z, a.x);
  return a;
}

inline CameraPose camera_pose(const StereoCalibration& calib, const Chassis& ch) {
  const CameraAxes a = camera_in_robot(calib);
  auto rot = [&](V3 v) { return ch.fwd * v.x + ch.left * v.y + ch.up * v.z; };
  return {ch.to_world(a.origin), rot(a.x), rot(a.y), rot(a.z)};
}

// One frame of ground truth: the cloud in the robot frame (from the calibration, as the stereo
// stage makes it), and for each of its points the world point and whether it is on the terrain.
struct Frame {
  Chassis chassis;
  cv::Mat left, depth_mm;
  PointCloud cloud;
  std::vector<V3> world;
  std::vector<bool> on_terrain;
};

inline void cloud_from_depth(const cv::Mat& depth_mm, const StereoCalibration& calib,
                             PointCloud& cloud) {
  const CameraAxes a = camera_in_robot(calib);
  cloud.clear();
  for (int v = 0; v < depth_mm.rows; ++v) {
    for (int u = 0; u < depth_mm.cols; ++u) {
      const std::uint16_t mm = depth_mm.at<std::uint16_t>(v, u);
      if (mm == 0) continue;
      const float z = mm * 1e-3f;
      const float x = static_cast<float>((u - calib.cx) / calib.fx) * z;
      const float y = static_cast<float>((v - calib.cy) / calib.fy) * z;
      const V3 p = a.origin + a.x * x + a.y * y + a.z * z;
      cloud.push({p.x, p.y, p.z, static_cast<float>(u), static_cast<float>(v),
                  static_cast<float>(calib.disparity_px(z))});
    }
  }
}

inline Frame render_frame(const World& w, StereoRenderer& r, const Chassis& ch) {
  Frame f;
  f.chassis = ch;
  const StereoCalibration& calib = r.calibration();
  r.render_view(camera_pose(calib, ch), f.left, &f.depth_mm, 1.f, 0.f, 1);
  f.cloud.reserve(static_cast<std::size_t>(calib.width) * calib.height);
  cloud_from_depth(f.depth_mm, calib, f.cloud);
  for (const CloudPoint& p : f.cloud) {
    const V3 q = ch.to_world({p.x, p.y, p.z});
    f.world.push_back(q);
    f.on_terrain.push_back(std::fabs(q.z - w.terrain.height(q.x, q.y)) < 0.01f);
  }
  return f;
}

}  // namespace nearfar::sim::truth
