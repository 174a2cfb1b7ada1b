// Cost of the short-range path after stereo, at FAST-OD's 160x120: the ground plane (Hough + least
// squares, RANSAC + least squares) and the FAST-OD map, on clouds from the simulator's
// ground-truth depth along course 1's route. Each run also measures OpenCV StereoBM on one of the
// same frames (stereobm_ms) and reports the ratio (x_stereobm): this machine is shared and noisy,
// so the ratio is the figure to compare between runs and machines.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/fastod/fastod.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "tests/unit/ground_truth_cloud.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

struct Frames {
  StereoCalibration calib;
  std::vector<PointCloud> clouds;
  double stereobm_s = 0.0;
};

// Clouds every 3 m along the route, heading along it.
const Frames& frames() {
  static const Frames f = [] {
    static const World w =
        load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/course1.yaml");
    CameraParams cp;
    cp.width = 160;
    cp.height = 120;
    StereoRenderer r(w, cp);
    Frames out;
    out.calib = r.calibration();
    for (std::size_t i = 0; i + 1 < w.route.size(); ++i) {
      const Vec2 a = w.route[i], b = w.route[i + 1];
      const double len = std::hypot(b.x - a.x, b.y - a.y), yaw = std::atan2(b.y - a.y, b.x - a.x);
      for (double s = 0; s < len; s += 3.0) {
        const Pose2 p{a.x + (b.x - a.x) * s / len, a.y + (b.y - a.y) * s / len, yaw};
        out.clouds.push_back(truth::render_frame(w, r, truth::chassis_at(w, p)).cloud);
      }
    }
    cv::Mat left, right, gl, gr, disp;
    r.render(w.start, left, right, nullptr, 1.f, 1.f, 1.f, 1);
    cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
    auto bm = cv::StereoBM::create(32, 9);
    bm->compute(gl, gr, disp);  // warm-up
    const int n = 50;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) bm->compute(gl, gr, disp);
    out.stereobm_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n;
    return out;
  }();
  return f;
}

template <typename Step>
void run(benchmark::State& state, Step step) {
  const Frames& f = frames();
  std::size_t k = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    step(f.clouds[k % f.clouds.size()]);
    ++k;
  }
  const double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
                     static_cast<double>(state.iterations());
  state.counters["frames"] = static_cast<double>(f.clouds.size());
  state.counters["stereobm_ms"] = f.stereobm_s * 1e3;
  state.counters["x_stereobm"] = per / f.stereobm_s;
}

void ground(benchmark::State& state, GroundParams::Method method) {
  GroundParams gp;
  gp.method = method;
  GroundEstimator est(gp, frames().calib);
  int valid = 0;
  run(state, [&](const PointCloud& c) {
    const GroundPlane g = est.estimate(c);
    valid += g.valid;
    benchmark::DoNotOptimize(g);
  });
  state.counters["valid"] = static_cast<double>(valid) / static_cast<double>(state.iterations());
}

void BM_GroundHough(benchmark::State& state) {
  ground(state, GroundParams::Method::hough);
}
void BM_GroundRansac(benchmark::State& state) {
  ground(state, GroundParams::Method::ransac);
}

void BM_FastOdMap(benchmark::State& state) {
  GroundEstimator est({}, frames().calib);
  std::vector<GroundPlane> planes;
  for (const PointCloud& c : frames().clouds) planes.push_back(est.estimate(c));
  VehicleMap map;
  FastOd od({}, map.params());
  std::size_t k = 0;
  run(state, [&](const PointCloud& c) {
    map.clear();
    od.detect(c, planes[k++ % planes.size()], map);
    benchmark::DoNotOptimize(map.cost(50, 30));
  });
}

BENCHMARK(BM_GroundHough)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GroundRansac)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FastOdMap)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
