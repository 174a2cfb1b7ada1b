// Cost of the stereo stage on rendered frames (course 1, start pose): DisparityEngine with BM
// and SGBM at 160x120 (FAST-OD's size) and 320x240, and the point cloud. Each run also times
// bare cv::StereoBM (create() defaults, same search range) on the same frame and reports the
// ratio x_bare_bm: the machine is shared and noisy, so the ratio is the figure to compare.
#include <benchmark/benchmark.h>

#include <chrono>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

struct Frame {
  cv::Mat left, right;
  StereoCalibration calib;
};

const Frame& frame(int width) {
  static const World w =
      load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/course1.yaml");
  static Frame frames[2];
  Frame& f = frames[width == 320];
  if (f.left.empty()) {
    CameraParams cp;
    cp.width = width;
    cp.height = width * 3 / 4;
    StereoRenderer r(w, cp);
    r.render(w.start, f.left, f.right, nullptr, 1.f, 1.f, 1.f, 1);
    f.calib = r.calibration();
  }
  return f;
}

// 160 px wide: 32 disparities reach down to 0.46 m; 320: 48 reach 0.6 m.
int num_disparities(int width) {
  return width <= 160 ? 32 : 48;
}

double bare_bm_seconds(const Frame& f, int nd) {
  cv::Mat gl, gr, disp;
  cv::cvtColor(f.left, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(f.right, gr, cv::COLOR_BGR2GRAY);
  auto bm = cv::StereoBM::create(nd, DisparityParams{}.block_size);
  bm->compute(gl, gr, disp);  // warm-up
  const int n = 20;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) bm->compute(gl, gr, disp);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n;
}

template <class F>
void timed(benchmark::State& state, double baseline_s, F&& body) {
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) body();
  const double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
                     static_cast<double>(state.iterations());
  state.counters["ms"] = per * 1e3;
  state.counters["bare_bm_ms"] = baseline_s * 1e3;
  state.counters["x_bare_bm"] = per / baseline_s;
}

void run_engine(benchmark::State& state, DisparityParams::Algo algo) {
  const int width = static_cast<int>(state.range(0));
  const Frame& f = frame(width);
  DisparityParams p;
  p.algo = algo;
  p.num_disparities = num_disparities(width);
  DisparityEngine engine(p, f.left.size());
  cv::Mat disp;
  engine.compute(f.left, f.right, disp);
  const double base = bare_bm_seconds(f, p.num_disparities);
  timed(state, base, [&] {
    engine.compute(f.left, f.right, disp);
    benchmark::DoNotOptimize(disp.data);
  });
}

void BM_StereoBM(benchmark::State& state) {
  run_engine(state, DisparityParams::Algo::bm);
}
void BM_StereoSGBM(benchmark::State& state) {
  run_engine(state, DisparityParams::Algo::sgbm);
}
BENCHMARK(BM_StereoBM)->Arg(160)->Arg(320)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StereoSGBM)->Arg(160)->Arg(320)->Unit(benchmark::kMillisecond);

// rt_bm (our allocation-free block matcher) through the engine, on the grey frames the bare
// baseline gets. Args: width, num_disparities. rt_bm runs on the calling thread, OpenCV's
// StereoBM on its worker pool: x_bare_bm_1t is the ratio to StereoBM on one thread, as the
// firmware runs OpenCV (cv::setNumThreads(0) in main.cpp).
void BM_RtBlockMatcher(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const Frame& f = frame(width);
  cv::Mat gl, gr, disp;
  cv::cvtColor(f.left, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(f.right, gr, cv::COLOR_BGR2GRAY);
  DisparityParams p;
  p.algo = DisparityParams::Algo::rt_bm;
  p.num_disparities = static_cast<int>(state.range(1));
  DisparityEngine engine(p, gl.size());
  engine.compute(gl, gr, disp);
  const double base = bare_bm_seconds(f, p.num_disparities);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(0);
  const double base_1t = bare_bm_seconds(f, p.num_disparities);
  cv::setNumThreads(threads);
  timed(state, base, [&] {
    engine.compute(gl, gr, disp);
    benchmark::DoNotOptimize(disp.data);
  });
  state.counters["bare_bm_1t_ms"] = base_1t * 1e3;
  state.counters["x_bare_bm_1t"] = state.counters["ms"].value / (base_1t * 1e3);
}
BENCHMARK(BM_RtBlockMatcher)
    ->Args({160, 32})
    ->Args({160, 48})
    ->Args({320, 48})
    ->Unit(benchmark::kMillisecond);

void BM_CloudBuild(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const Frame& f = frame(width);
  DisparityParams p;
  p.num_disparities = num_disparities(width);
  DisparityEngine engine(p, f.left.size());
  cv::Mat disp;
  engine.compute(f.left, f.right, disp);
  const CloudBuilder builder(f.calib);
  PointCloud cloud(builder.max_points(disp.size()));
  const double base = bare_bm_seconds(f, p.num_disparities);
  timed(state, base, [&] {
    builder.build(disp, cloud);
    benchmark::DoNotOptimize(cloud.begin());
  });
  state.counters["points"] = static_cast<double>(cloud.size());
}
BENCHMARK(BM_CloudBuild)->Arg(160)->Arg(320)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
