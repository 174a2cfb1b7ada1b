// The FAST-OD cycle (disparity -> point cloud -> ground plane -> FAST-OD into the vehicle map),
// against OpenCV's StereoBM alone on the same rendered frames at the same resolution, measured in
// the same run. Goal: BM_FastOdCycle <= 1.5x BM_StereoBM (x_stereobm).
#include <benchmark/benchmark.h>

#include <cmath>
#include <ctime>
#include <map>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "nav/fastod/fastod.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

// Thread CPU time: the ratio should not move when another process shares the machine.
double cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Frames {
  StereoCalibration calib;
  std::vector<cv::Mat> left, right, grey_left, grey_right;
};

// Frames along course 1's route: open road, the fork, trees and scrub beside the road.
const Frames& frames(int width) {
  static std::map<int, Frames> cache;
  auto it = cache.find(width);
  if (it != cache.end()) return it->second;
  static const World w =
      load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/course1.yaml");
  CameraParams cp;
  cp.width = width;
  cp.height = width * 3 / 4;
  StereoRenderer r(w, cp);
  Frames f;
  f.calib = r.calibration();
  for (std::size_t i = 0; i + 1 < w.route.size(); i += 2) {
    const Vec2 a = w.route[i], b = w.route[i + 1];
    cv::Mat l, rr, gl, gr;
    r.render({a.x, a.y, std::atan2(b.y - a.y, b.x - a.x)}, l, rr, nullptr, 1.f, 1.f, 1.f, i);
    cv::cvtColor(l, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(rr, gr, cv::COLOR_BGR2GRAY);
    f.left.push_back(l);
    f.right.push_back(rr);
    f.grey_left.push_back(gl);
    f.grey_right.push_back(gr);
  }
  return cache.emplace(width, std::move(f)).first->second;
}

double stereo_bm_seconds(const Frames& f) {
  auto bm = cv::StereoBM::create(48, 9);
  cv::Mat disp;
  bm->compute(f.grey_left[0], f.grey_right[0], disp);
  const int n = 50;
  const double t0 = cpu_seconds();
  for (int i = 0; i < n; ++i)
    bm->compute(f.grey_left[i % f.left.size()], f.grey_right[i % f.left.size()], disp);
  return (cpu_seconds() - t0) / n;
}

void BM_StereoBM(benchmark::State& state) {
  const Frames& f = frames(static_cast<int>(state.range(0)));
  auto bm = cv::StereoBM::create(48, 9);
  cv::Mat disp;
  std::size_t i = 0;
  for (auto _ : state) {
    bm->compute(f.grey_left[i % f.left.size()], f.grey_right[i % f.left.size()], disp);
    ++i;
    benchmark::DoNotOptimize(disp.data);
  }
}

void BM_FastOdCycle(benchmark::State& state) {
  const Frames& f = frames(static_cast<int>(state.range(0)));
  const cv::Size size(f.calib.width, f.calib.height);
  DisparityEngine disparity(DisparityParams{}, size);
  CloudBuilder builder(f.calib);
  PointCloud cloud(builder.max_points(size));
  GroundParams gp;
  gp.max_points = 3000;  // as firmware/config/nearfar.yaml runs it
  gp.track_frames = 10;
  GroundEstimator ground(gp, f.calib);
  VehicleMap map;
  FastOd fastod({}, map.params());
  cv::Mat disp;
  const double bm = stereo_bm_seconds(f);
  std::size_t i = 0;
  const double t0 = cpu_seconds();
  for (auto _ : state) {
    const std::size_t k = i++ % f.left.size();
    disparity.compute(f.left[k], f.right[k], disp);
    builder.build(disp, cloud);
    const GroundPlane g = ground.estimate(cloud);
    map.clear();
    fastod.detect(cloud, g, map);
    benchmark::DoNotOptimize(map.cost(0, 0));
  }
  const double per = (cpu_seconds() - t0) / static_cast<double>(state.iterations());
  state.counters["stereobm_ms"] = bm * 1e3;
  state.counters["x_stereobm"] = per / bm;
}

BENCHMARK(BM_StereoBM)->Arg(160)->Arg(320)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FastOdCycle)->Arg(160)->Arg(320)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
