// The per-frame calls of the stereo stage allocate nothing of their own. This file replaces the
// global operator new to count, so it is a binary of its own.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"
#include "nav/stereo/rectifier.hpp"

#include "alloc_probe.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

std::string world_path(const char* name) {
  return std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/" + name + ".yaml";
}

DisparityParams with(DisparityParams::Algo algo, int num_disparities = 48) {
  DisparityParams p;
  p.algo = algo;
  p.num_disparities = num_disparities;
  return p;
}

// A raw 640x480 rig with distortion and a slight rotation, for the remap path.
StereoRig raw_rig() {
  StereoRig rig;
  rig.size = {640, 480};
  rig.K1 = (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 502, 240, 0, 0, 1);
  rig.K2 = (cv::Mat_<double>(3, 3) << 505, 0, 330, 0, 506, 236, 0, 0, 1);
  rig.D1 = (cv::Mat_<double>(1, 5) << -0.25, 0.08, 0.001, -0.0008, -0.01);
  rig.D2 = (cv::Mat_<double>(1, 5) << -0.22, 0.06, -0.0005, 0.0007, 0.0);
  cv::Rodrigues(cv::Vec3d(0.01, -0.02, 0.005), rig.R);
  rig.T = (cv::Mat_<double>(3, 1) << -0.12, 0.003, -0.002);
  rig.source = "raw test rig";
  return rig;
}

template <class F>
Allocations calls_2_to_10(F&& f) {
  f();  // the first call sizes the buffers
  return count_allocations([&] {
    for (int i = 0; i < 9; ++i) f();
  });
}

void report(const char* what, const Allocations& a) {
  std::printf("%-34s calls 2..10: %4ld operator new, %4ld heap allocations in all%s\n", what,
              a.news, a.mallocs, kCountsMalloc ? "" : " (malloc counted only under ASan)");
}

// Our per-frame code allocates nothing; OpenCV's remap and matchers do (small per-call buffers
// inside cv::remap, cv::StereoBM and cv::StereoSGBM: cv::utils::BufferArea block lists,
// per-stripe Mat headers, validateDisparity's row buffer), whatever buffers and matcher objects
// we keep. The stage must add nothing on top of bare OpenCV, and the counts are printed.
TEST(StereoAllocations, PerFrameCalls) {
  const World w = load_world(world_path("course1"));
  CameraParams cp;
  cp.width = 320;
  cp.height = 240;
  StereoRenderer renderer(w, cp);
  cv::Mat raw_l, raw_r, left, right, sl, sr, disp;
  renderer.render(w.start, raw_l, raw_r, nullptr, 1.f, 1.f, 1.f, 3);

  Rectifier same(renderer.calibration()), half(renderer.calibration(), 160);
  const Allocations identity = calls_2_to_10([&] { same.rectify(raw_l, raw_r, left, right); });
  const Allocations identity_half = calls_2_to_10([&] { half.rectify(raw_l, raw_r, sl, sr); });
  Rectifier remap(raw_rig()), remap_quarter(raw_rig(), 160);
  cv::Mat big_l, big_r, rl, rr;
  cv::resize(raw_l, big_l, {640, 480});
  cv::resize(raw_r, big_r, {640, 480});
  const Allocations remapped = calls_2_to_10([&] { remap.rectify(big_l, big_r, rl, rr); });
  const Allocations remapped_quarter =
      calls_2_to_10([&] { remap_quarter.rectify(big_l, big_r, rl, rr); });
  const RectificationMaps maps = make_rectification_maps(raw_rig());
  const Allocations bare_remap = calls_2_to_10([&] {
    cv::remap(big_l, rl, maps.left1, maps.left2, cv::INTER_LINEAR);
    cv::remap(big_r, rr, maps.right1, maps.right2, cv::INTER_LINEAR);
  });

  Allocations engine[2], bare[2];
  for (auto algo : {DisparityParams::Algo::bm, DisparityParams::Algo::sgbm}) {
    const int i = algo == DisparityParams::Algo::sgbm;
    DisparityEngine e(with(algo), left.size());
    engine[i] = calls_2_to_10([&] { e.compute(left, right, disp); });
    // The same matcher bare, on grey images made beforehand.
    cv::Mat gl, gr, d16;
    cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
    cv::Ptr<cv::StereoMatcher> m;
    if (i == 0) {
      auto bm = cv::StereoBM::create(48, 9);
      bm->setDisp12MaxDiff(1);
      bm->setSpeckleWindowSize(50);
      bm->setSpeckleRange(32);
      m = bm;
    } else {
      m = cv::StereoSGBM::create(0, 48, 9, 8 * 81, 32 * 81, 1, 31, 10, 50, 2,
                                 cv::StereoSGBM::MODE_SGBM_3WAY);
    }
    bare[i] = calls_2_to_10([&] { m->compute(gl, gr, d16); });
  }
  const CloudBuilder builder(renderer.calibration());
  PointCloud cloud(builder.max_points(left.size()));
  const Allocations cloud_allocs = calls_2_to_10([&] { builder.build(disp, cloud); });

  report("Rectifier identity 320", identity);
  report("Rectifier identity 320 -> 160", identity_half);
  report("Rectifier remap 640", remapped);
  report("Rectifier remap 640 -> 160", remapped_quarter);
  report("  bare cv::remap 640, both images", bare_remap);
  report("DisparityEngine::compute BM", engine[0]);
  report("  bare cv::StereoBM::compute", bare[0]);
  report("DisparityEngine::compute SGBM", engine[1]);
  report("  bare cv::StereoSGBM::compute", bare[1]);
  report("CloudBuilder::build", cloud_allocs);
  for (const Allocations* a : {&identity, &identity_half, &cloud_allocs}) {
    EXPECT_EQ(a->news, 0);
    EXPECT_LE(a->mallocs, 0);
  }
  for (const Allocations* a : {&remapped, &remapped_quarter}) {
    EXPECT_EQ(a->news, bare_remap.news);
    EXPECT_EQ(a->mallocs, bare_remap.mallocs);
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(engine[i].news, bare[i].news) << (i ? "SGBM" : "BM");
    EXPECT_EQ(engine[i].mallocs, bare[i].mallocs) << (i ? "SGBM" : "BM");
  }
}

}  // namespace
