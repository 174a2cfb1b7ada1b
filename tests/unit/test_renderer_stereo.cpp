// The rendered pair must be good enough for stereo: OpenCV's SGBM on it recovers the
// ground-truth disparity (fx * baseline / depth from the renderer's depth buffer).
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/eye_thread.hpp"
#include "hal/sim/renderer.hpp"
#include "sim_test_world.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

struct Agreement {
  int valid = 0, within_1px = 0;
  double fraction() const { return valid ? static_cast<double>(within_1px) / valid : 0.0; }
};

Agreement sgbm_vs_truth(const World& world, const Pose2& pose, int width, int height) {
  CameraParams cp;
  cp.width = width;
  cp.height = height;
  StereoRenderer r(world, cp);
  cv::Mat left, right, depth;
  r.render(pose, left, right, &depth, 1.f, 1.f, 1.f, 7);
  cv::Mat gl, gr, disp16;
  cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
  const int num_disp = 64, block = 5;
  auto sgbm = cv::StereoSGBM::create(0, num_disp, block, 8 * block * block, 32 * block * block, 1,
                                     0, 10, 100, 2, cv::StereoSGBM::MODE_SGBM_3WAY);
  sgbm->compute(gl, gr, disp16);
  const double fb = r.calibration().fx * r.calibration().baseline_m;
  Agreement a;
  for (int v = 0; v < height; ++v) {
    for (int u = num_disp; u < width; ++u) {  // SGBM leaves the left num_disp columns invalid
      const std::uint16_t z = depth.at<std::uint16_t>(v, u);
      const short d16 = disp16.at<short>(v, u);
      if (z == 0 || d16 < 0) continue;
      const double truth = fb / (z * 1e-3);
      if (truth >= num_disp) continue;
      ++a.valid;
      if (std::abs(d16 / 16.0 - truth) <= 1.0) ++a.within_1px;
    }
  }
  std::printf("SGBM vs ground truth at %dx%d: %d of %d valid pixels within 1 px (%.1f%%)\n", width,
              height, a.within_1px, a.valid, 100.0 * a.fraction());
  return a;
}

}  // namespace

TEST(RendererStereo, SgbmMatchesGroundTruthOnTexturedScene320) {
  const World w = worlds_for_tests::textured_field();
  const Agreement a = sgbm_vs_truth(w, w.start, 320, 240);
  EXPECT_GT(a.valid, 320 * 240 / 4) << "SGBM found too few valid pixels";
  EXPECT_GE(a.fraction(), 0.90) << a.within_1px << " of " << a.valid;
}

TEST(RendererStereo, SgbmMatchesGroundTruthWhenTurnedAndMoved160) {
  const World w = worlds_for_tests::textured_field();
  const Agreement a = sgbm_vs_truth(w, {3.0, 1.0, 0.4}, 160, 120);
  EXPECT_GT(a.valid, 160 * 120 / 5);
  EXPECT_GE(a.fraction(), 0.90) << a.within_1px << " of " << a.valid;
}

TEST(RendererStereo, DepthIsAlongTheOpticalAxisOnFlatGround) {
  // Flat ground, camera pitched down by p at height h: the centre pixel's ray meets the ground at
  // range h / sin(p), which is also its depth (it is on the axis).
  World w = parse_world(R"(
name: flat
terrain: {origin: [-5, -20], size: [60, 40], resolution: 1, material: concrete}
regions: {start: {pose: [0, 0, 0]}, goal: {at: [30, 0]}}
)",
                        "flat.yaml");
  CameraParams cp;
  cp.width = 161;  // odd: a pixel on the optical axis
  cp.height = 121;
  StereoRenderer r(w, cp);
  cv::Mat left, right, depth;
  r.render(w.start, left, right, &depth, 1.f, 1.f, 0.f, 1);
  const double expected = cp.height_m / std::sin(deg2rad(cp.pitch_deg));
  EXPECT_NEAR(depth.at<std::uint16_t>(60, 80) * 1e-3, expected, 0.002);
  // The top row looks above the horizon: sky, depth 0.
  EXPECT_EQ(depth.at<std::uint16_t>(0, 80), 0);
}

TEST(RendererStereo, SameSeedSameImageDifferentSeedDifferentNoise) {
  const World w = worlds_for_tests::textured_field();
  CameraParams cp;
  cp.width = 160;
  cp.height = 120;
  StereoRenderer r(w, cp);
  cv::Mat l1, r1, l2, r2, l3, r3;
  r.render(w.start, l1, r1, nullptr, 1.f, 1.f, 2.f, 42);
  r.render(w.start, l2, r2, nullptr, 1.f, 1.f, 2.f, 42);
  r.render(w.start, l3, r3, nullptr, 1.f, 1.f, 2.f, 43);
  EXPECT_EQ(cv::norm(l1, l2, cv::NORM_L1), 0.0);
  EXPECT_EQ(cv::norm(r1, r2, cv::NORM_L1), 0.0);
  EXPECT_GT(cv::norm(l1, l3, cv::NORM_L1), 0.0);
}

// hal/sim/eye_thread.hpp: the real-time simulator renders the right view on its own thread and
// renderer; the pair must be the one render() makes, frame after frame.
TEST(RendererStereo, TheRightViewOnItsOwnThreadIsTheSameImage) {
  const World w = worlds_for_tests::textured_field();
  CameraParams cp;
  cp.width = 160;
  cp.height = 120;
  StereoRenderer one(w, cp), left_only(w, cp);
  EyeThread eye(w, cp);
  for (int k = 0; k < 3; ++k) {
    Pose2 pose = w.start;
    pose.x += 0.7 * k;
    pose.yaw += 0.1 * k;
    const std::uint64_t seed = 100 + static_cast<std::uint64_t>(k);
    cv::Mat l1, r1, l2, r2;
    one.render(pose, l1, r1, nullptr, 1.f, 1.1f, 2.f, seed);
    const CameraPose cam = left_only.camera_pose(pose);
    eye.start(left_only.right_of(cam), r2, 1.1f, 2.f, StereoRenderer::right_noise_seed(seed));
    left_only.render_view(cam, l2, nullptr, 1.f, 2.f, seed);
    eye.wait();
    EXPECT_EQ(cv::norm(l1, l2, cv::NORM_L1), 0.0) << "frame " << k;
    ASSERT_EQ(r2.size(), r1.size());
    EXPECT_EQ(cv::norm(r1, r2, cv::NORM_L1), 0.0) << "frame " << k;
    EXPECT_GT(cv::norm(l1, r1, cv::NORM_L1), 0.0) << "two different views";
  }
}
