// Rendering cost of the simulated stereo camera, over poses along course 1's route. Target:
// >= 30 pairs/s at 320x240 on one core (pairs_per_s). Each run also measures OpenCV StereoBM on
// the same frames (stereobm_ms) and reports the ratio (x_stereobm): this machine is shared and
// noisy, so the ratio is the figure to compare between runs and machines.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <vector>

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
  // Poses every 3 m along the course's route, heading along it: what the robot sees while
  // driving, from open ground to the trees and scrub beside the road.
  std::vector<Pose2> poses;
  for (std::size_t i = 0; i + 1 < w.route.size(); ++i) {
    const Vec2 a = w.route[i], b = w.route[i + 1];
    const double len = std::hypot(b.x - a.x, b.y - a.y), yaw = std::atan2(b.y - a.y, b.x - a.x);
    for (double s = 0; s < len; s += 3.0)
      poses.push_back({a.x + (b.x - a.x) * s / len, a.y + (b.y - a.y) * s / len, yaw});
  }
  r.render(poses[0], left, right, nullptr, 1.f, 1.f, 1.f, 1);
  const double bm = stereo_bm_seconds(left, right);
  std::uint64_t seed = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    r.render(poses[seed % poses.size()], left, right, nullptr, 1.f, 1.f, 1.f, seed);
    ++seed;
    benchmark::DoNotOptimize(left.data);
  }
  state.counters["poses"] = static_cast<double>(poses.size());
  const double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
                     static_cast<double>(state.iterations());
  state.counters["pairs_per_s"] = 1.0 / per;
  state.counters["stereobm_ms"] = bm * 1e3;
  state.counters["x_stereobm"] = per / bm;
}
BENCHMARK(BM_RenderStereoPair)->Arg(160)->Arg(320)->Arg(640)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
