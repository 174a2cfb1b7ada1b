// Cost of one FAR-OD frame at 320x240 (nav/farod/farod.hpp): pyramid, stereo labels and the
// quad-tree, features of every window, training, classification and the far map, on frames
// rendered by the simulator along course 1's route (left image at 320x240, the ground-truth
// cloud at FAST-OD's 160x120, its ground plane estimated as the navigator does). The issue's
// goal is <= 50 ms per frame on one core; the process runs OpenCV on one thread for that.
//
// Each run also times bare cv::StereoBM at 320x240 on one of the same frames (bare_bm_ms) and
// reports x_bare_bm, the ratio: this machine is shared and noisy, so the ratio is the figure to
// compare between runs and machines. BM_FarOdStages reports each stage's share (ms counters).
//
// The feature net: the shipped model (nav/farod/models/farod_net.onnx, what the firmware runs),
// or $NEARFAR_FAROD_MODEL if set (e.g. a model tools/farod_train just wrote).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/farod/farod.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "tests/unit/ground_truth_cloud.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

struct Frames {
  StereoCalibration calib;  // 320x240
  std::vector<cv::Mat> left;
  std::vector<PointCloud> clouds;
  std::vector<GroundPlane> planes;
  std::vector<Pose2> poses;
  double bare_bm_s = 0.0;
};

std::string model_path() {
  const char* env = std::getenv("NEARFAR_FAROD_MODEL");
  return env && *env ? env : std::string(NEARFAR_SOURCE_DIR) + "/nav/farod/models/farod_net.onnx";
}

// Every 2 m along the route, heading along it.
const Frames& frames() {
  static const Frames f = [] {
    static const World w =
        load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/course1.yaml");
    CameraParams big, small;
    big.width = 320;
    big.height = 240;
    small.width = 160;
    small.height = 120;
    StereoRenderer r320(w, big), r160(w, small);
    GroundEstimator est({}, r160.calibration());
    Frames out;
    out.calib = r320.calibration();
    for (std::size_t i = 0; i + 1 < w.route.size() && out.left.size() < 40; ++i) {
      const Vec2 a = w.route[i], b = w.route[i + 1];
      const double len = std::hypot(b.x - a.x, b.y - a.y), yaw = std::atan2(b.y - a.y, b.x - a.x);
      for (double s = 0; s < len && out.left.size() < 40; s += 2.0) {
        const Pose2 p{a.x + (b.x - a.x) * s / len, a.y + (b.y - a.y) * s / len, yaw};
        const truth::Chassis ch = truth::chassis_at(w, p);
        cv::Mat left;
        r320.render_view(truth::camera_pose(out.calib, ch), left, nullptr, 1.f, 1.f, 1);
        truth::Frame small_frame = truth::render_frame(w, r160, ch);
        out.left.push_back(left);
        out.planes.push_back(est.estimate(small_frame.cloud));
        out.clouds.push_back(std::move(small_frame.cloud));
        out.poses.push_back(p);
      }
    }
    cv::Mat left, right, gl, gr, disp;
    r320.render(w.start, left, right, nullptr, 1.f, 1.f, 1.f, 1);
    cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
    auto bm = cv::StereoBM::create(48, 9);
    bm->compute(gl, gr, disp);  // warm-up
    const int n = 20;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) bm->compute(gl, gr, disp);
    out.bare_bm_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n;
    return out;
  }();
  return f;
}

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void frame_bench(benchmark::State& state, const PyramidParams& pp) {
  cv::setNumThreads(1);  // the goal is per core
  const Frames& f = frames();
  FarOdParams p;
  p.pyramid = pp;
  FarOd od(p, f.calib, FeatureNet::from_file(model_path()), FarOdWeights::Zero(), {}, &steady_ns);
  VehicleMap out;
  std::size_t k = 0;
  std::array<double, kFarOdStages> stage_s{};
  double windows = 0, labelled = 0;
  auto one = [&] {
    const std::size_t i = k % f.left.size();
    const FarOdStats st = od.step(f.left[i], f.clouds[i], 2.0, f.planes[i], f.poses[i],
                                  static_cast<std::int64_t>(k) * 1'000'000'000, out);
    ++k;
    return st;
  };
  for (int i = 0; i < 3; ++i) one();  // the ring fills, dnn sizes its buffers
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    const FarOdStats st = one();
    for (int s = 0; s < kFarOdStages; ++s) stage_s[s] += st.stage_ns[s] * 1e-9;
    windows += st.windows;
    labelled += st.labelled[0] + st.labelled[1] + st.labelled[2];
    benchmark::DoNotOptimize(out.cost(50, 100));
  }
  const double it = static_cast<double>(state.iterations());
  const double per =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / it;
  state.counters["ms"] = per * 1e3;
  state.counters["bare_bm_ms"] = f.bare_bm_s * 1e3;
  state.counters["x_bare_bm"] = per / f.bare_bm_s;
  state.counters["windows"] = windows / it;
  state.counters["labelled"] = labelled / it;
  for (int s = 0; s < kFarOdStages; ++s)
    state.counters[std::string(stage_name(static_cast<FarOdStage>(s))) + "_ms"] =
        stage_s[s] / it * 1e3;
  cv::setNumThreads(-1);
}

// What the firmware runs (FarOdParams' pyramid: 24 bands, windows 10 band px apart, bands at
// most 400 band px wide): the figure.
void BM_FarOdFrame(benchmark::State& state) {
  frame_bench(state, FarOdParams{}.pyramid);
}

// The pyramid's two knobs for the window count, the stride (band px between windows) and a
// cap on band width (band px): {5, 0} is the pyramid's defaults (the paper's denser tiling).
void BM_FarOdFrameWindows(benchmark::State& state) {
  PyramidParams pp;
  pp.window_stride = static_cast<int>(state.range(0));
  pp.max_band_width = static_cast<int>(state.range(1));
  frame_bench(state, pp);
}

BENCHMARK(BM_FarOdFrame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FarOdFrameWindows)
    ->Args({5, 0})
    ->Args({5, 400})
    ->Args({10, 0})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
