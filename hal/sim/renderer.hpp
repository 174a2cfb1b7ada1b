#pragma once
// Renders the rectified stereo pair the robot's camera sees, by ray casting the world's
// terrain and primitives with procedural textures and Lambert shading. Rectified pinhole
// cameras with parallel optical axes, so disparity = fx * baseline / depth exactly.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "hal/sim/raycast.hpp"
#include "hal/sim/world.hpp"
#include "nav/core/calibration.hpp"

namespace nearfar::sim {

struct CameraParams {
  int width = 320, height = 240;  // 160x120 ... 640x480
  double hfov_deg = 66.0;         // horizontal field of view (fx follows from it)
  double baseline_m = 0.12;
  double mount_x_m = 0.3;  // rig centre, robot frame
  double mount_y_m = 0.0;
  double height_m = 1.0;    // optical centres above the ground under the robot
  double pitch_deg = 12.0;  // down
  double fps = 15.0;
  double noise_sigma = 1.0;      // sensor noise, 8-bit grey levels
  double exposure_jitter = 0.0;  // per-frame relative gain change (auto-exposure hunting)
  double gain_mismatch = 0.0;    // right camera gain relative to left, minus 1
  double max_range_m = 150.0;    // beyond: sky / haze

  StereoCalibration calibration() const;
};

// Camera pose for one render: optical centre of the left camera and the OpenCV camera axes
// (x right, y down, z forward) in the world frame.
struct CameraPose {
  V3 origin;
  V3 x, y, z;
};

class StereoRenderer {
 public:
  StereoRenderer(const World& world, const CameraParams& params);

  const StereoCalibration& calibration() const { return calib_; }
  // Pose of the left camera when the robot stands at `robot` (world frame) on the terrain,
  // tilted by the local terrain slope.
  CameraPose camera_pose(const Pose2& robot) const;

  // Renders both views. left/right: CV_8UC3 BGR of the configured size (allocated if needed);
  // depth_mm (optional): CV_16UC1, depth along the left optical axis in mm, 0 = nothing.
  // gain: exposure multipliers per view; noise_seed: seeds the sensor noise of this frame.
  void render(const Pose2& robot, cv::Mat& left, cv::Mat& right, cv::Mat* depth_mm, float gain_left,
              float gain_right, float noise_sigma, std::uint64_t noise_seed);

  // The right view's pose and noise seed, given the left's: what render() uses, for a caller
  // that renders the two views on two renderers (hal/sim/eye_thread.hpp).
  CameraPose right_of(const CameraPose& left) const;
  static std::uint64_t right_noise_seed(std::uint64_t noise_seed) {
    return noise_seed ^ 0x5bd1e995ull;
  }

  // One view from an explicit camera pose (tests, the right view).
  void render_view(const CameraPose& cam, cv::Mat& bgr, cv::Mat* depth_mm, float gain,
                   float noise_sigma, std::uint64_t noise_seed);

 private:
  void bin_primitives(const CameraPose& cam);
  V3 shade(const Hit& hit, float pixel_angle) const;
  V3 sky(V3 d) const;

  const World& world_;
  CameraParams params_;
  StereoCalibration calib_;
  PrimitiveIndex index_;
  V3 sun_dir_;
  std::vector<float> ray_a_, ray_b_;  // per pixel (u - cx)/fx and (v - cy)/fy
  static constexpr int kTile = 16;
  int tiles_x_ = 0, tiles_y_ = 0;
  std::vector<std::vector<int>> tile_prims_;
  std::vector<int> near_;
  std::vector<float> gauss_;  // N(0,1) table for sensor noise
  std::vector<std::uint8_t> gamma_;
};

}  // namespace nearfar::sim
