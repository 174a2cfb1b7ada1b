// Rendering cost of the simulated stereo camera. Target: >= 30 pairs/s at 320x240 on one core.
// Reported as absolute time and as a ratio against OpenCV StereoBM on the same frames, measured
// in the same run (this machine is shared and noisy; the ratio is what to compare between runs).
// On the reference machine StereoBM at 320x240 takes ~4.0 ms, so the target is ratio <= ~8.3.
#include <benchmark/benchmark.h>

#include <chrono>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

const World& course1() {
  static const World w =
      load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/course1.yaml");
  return w;
}

double stereo_bm_seconds(const cv::Mat& left, const cv::Mat& right) {
  cv::Mat gl, gr, disp;
  cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
  auto bm = cv::StereoBM::create(64, 15);
  bm->compute(gl, gr, disp);  // warm-up
  const int n = 20;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) bm->compute(gl, gr, disp);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n;
}

void BM_RenderStereoPair(benchmark::State& state) {
  const World& w = course1();
  CameraParams cp;
  cp.width = static_cast<int>(state.range(0));
  cp.height = cp.width * 3 / 4;
  StereoRenderer r(w, cp);
  cv::Mat left, right;
  // A pose on the course looking down the road, as the robot sees it while driving.
  const Pose2 pose = w.start;
  r.render(pose, left, right, nullptr, 1.f, 1.f, 1.f, 1);
  const double bm = stereo_bm_seconds(left, right);
  std::uint64_t seed = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    r.render(pose, left, right, nullptr, 1.f, 1.f, 1.f, ++seed);
    benchmark::DoNotOptimize(left.data);
  }
  const double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
                     static_cast<double>(state.iterations());
  state.counters["pairs_per_s"] = 1.0 / per;
  state.counters["stereobm_ms"] = bm * 1e3;
  state.counters["x_stereobm"] = per / bm;
}
BENCHMARK(BM_RenderStereoPair)->Arg(160)->Arg(320)->Arg(640)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
