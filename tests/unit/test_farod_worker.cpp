// The FAR-OD worker's handoffs (firmware/farod_worker.hpp): the latest frame overwrites an
// untaken one and is counted, the loop's side never waits for a stalled worker in real time, a
// lockstep result is visible only after its compute time, and the loop's side does not
// allocate after warm-up. Frames are synthetic (no ground plane: FarOd::step has no band to
// build, which keeps the worker's own compute small); the model is the test model.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <future>
#include <random>
#include <thread>

#include "firmware/farod_worker.hpp"
#include "firmware/rt/alloc_counter.hpp"
#include "firmware/shell/shell_reports.hpp"
#include "hal/clock.hpp"

// The allocation counter nearfard links: this binary counts the calling thread's allocations
// the way the control loop's are counted.
#include "firmware/rt/alloc_counter.cpp"

using namespace nearfar;
using namespace nearfar::firmware;

namespace {

constexpr std::int64_t kMs = 1'000'000;

StereoCalibration camera() {
  StereoCalibration c;
  c.width = 320;
  c.height = 240;
  c.fx = c.fy = 246.0;
  c.cx = 159.5;
  c.cy = 119.5;
  c.baseline_m = 0.12;
  c.mount_x_m = 0.3;
  c.camera_height_m = 1.0;
  c.camera_pitch_deg = 12.0;
  return c;
}

FarodConfig config() {
  FarodConfig c;
  c.mode = FarodMode::untrained;
  c.model = std::string(NEARFAR_SOURCE_DIR) + "/tests/data/farod/good.onnx";
  c.picture_every = 0;
  c.min_period_ns = 0;  // the tests offer frames tens of ms apart and count every one
  return c;
}

struct Rig {
  hal::StereoFrame frame;
  PointCloud cloud{1000};
  GroundPlane ground;  // not valid
  Pose2 pose;
  Rig() {
    frame.left.create(240, 320, CV_8UC3);
    frame.right.create(240, 320, CV_8UC3);
    cv::randu(frame.left, 0, 255);
    frame.left.copyTo(frame.right);
  }
  void offer(FarodWorker& w, std::int64_t stamp_ns) {
    frame.left_stamp_ns = frame.right_stamp_ns = stamp_ns;
    w.offer(frame, cloud, ground, pose);
  }
};

template <class F>
bool eventually(F&& done) {
  for (int i = 0; i < 20000 && !done(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return done();
}

}  // namespace

TEST(FarodWorker, ANewFrameOverwritesAnUntakenOneAndIsCounted) {
  FarodWorker w(config(), camera(), VehicleMapParams{}, 160, 1000);
  Rig rig;
  // The worker is not running yet: each frame replaces the one before it in the slot.
  for (int i = 1; i <= 5; ++i) {
    rig.offer(w, i * 66 * kMs);
    w.handoff(i * 66 * kMs + kMs);
  }
  w.start(false);
  ASSERT_TRUE(eventually([&] { return w.status().frames >= 1; }));
  ASSERT_TRUE(eventually([&] { return w.sync(0) || w.latest() != nullptr; }));
  ASSERT_NE(w.latest(), nullptr);
  EXPECT_EQ(w.latest()->seq, 5u);  // the newest, not the oldest
  EXPECT_EQ(w.latest()->map.stamp_ns, 5 * 66 * kMs);
  w.stop();
  EXPECT_EQ(w.summary().frames, 1u);
  EXPECT_EQ(w.summary().offered, 5u);
  EXPECT_EQ(w.summary().overwritten, 4u);
}

TEST(FarodWorker, TakesAFrameAtMostEveryMinPeriodByTheFramesStamps) {
  FarodConfig c = config();
  c.min_period_ns = 200 * kMs;
  FarodWorker w(c, camera(), VehicleMapParams{}, 160, 1000);
  Rig rig;
  // A 15 Hz camera for a second: three frames are 199.99 ms, within the period's slack, so
  // every third frame is taken (0, 200, ... 1000 ms), not every fourth.
  constexpr std::int64_t kPeriod = 1'000'000'000 / 15;
  std::vector<std::uint64_t> seqs;
  for (int i = 0; i <= 15; ++i) {
    rig.offer(w, i * kPeriod);
    seqs.push_back(w.offered());
  }
  EXPECT_EQ(w.offered(), 6u);
  EXPECT_EQ(seqs[0], 1u);
  EXPECT_EQ(seqs[2], 1u) << "133 ms after the first: skipped";
  EXPECT_EQ(seqs[3], 2u) << "199.99 ms after the first: taken";
  EXPECT_EQ(seqs[14], 5u);
  w.stop();

  c.min_period_ns = -1;
  EXPECT_THROW(FarodWorker(c, camera(), VehicleMapParams{}, 160, 1000), std::invalid_argument);
}

TEST(FarodWorker, TheLoopSideDoesNotWaitForAStalledWorker) {
  // The worker stalls in its first frame until the test releases it, or gives up after 30 s.
  // If offering or taking results waited for the worker, the releases below would come only
  // after the worker gave up, and it would say so.
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::atomic<int> stalls{0};
  std::atomic<bool> gave_up{false};
  FarodConfig cfg = config();
  cfg.before_frame = [&] {
    if (stalls.fetch_add(1) == 0 &&
        released.wait_for(std::chrono::seconds(30)) != std::future_status::ready)
      gave_up = true;
  };
  FarodWorker w(cfg, camera(), VehicleMapParams{}, 160, 1000);
  w.start(false);
  Rig rig;
  rig.offer(w, 0);
  w.handoff(kMs);
  ASSERT_TRUE(eventually([&] { return stalls.load() >= 1; }));  // the worker is stuck now
  for (int i = 1; i <= 200; ++i) {
    rig.offer(w, i * 66 * kMs);
    w.handoff(i * 66 * kMs + kMs);
    EXPECT_FALSE(w.sync(i * 66 * kMs + 2 * kMs));  // nothing finished: no result, no wait
    EXPECT_EQ(w.latest(), nullptr);
  }
  release.set_value();
  ASSERT_TRUE(eventually([&] { return w.status().frames >= 2; }));
  w.stop();
  EXPECT_FALSE(gave_up.load());
  // Frame 0 was computed, then the newest of the 200 that came while it stalled.
  EXPECT_EQ(w.summary().frames, 2u);
  EXPECT_EQ(w.summary().offered, 201u);
  EXPECT_EQ(w.summary().overwritten, 199u);
}

TEST(FarodWorker, InLockstepAResultIsVisibleOnlyAfterItsComputeTime) {
  // Each frame costs the worker at least 120 ms of CPU time (on top of FarOd::step's own).
  FarodConfig cfg = config();
  cfg.lockstep_quantum_ns = 50 * kMs;
  cfg.before_frame = [] {
    const std::int64_t until = hal::thread_cpu_ns() + 120 * kMs;
    while (hal::thread_cpu_ns() < until) {
    }
  };
  FarodWorker w(cfg, camera(), VehicleMapParams{}, 160, 1000);
  w.start(true);
  Rig rig;
  const std::int64_t stamp = 1000 * kMs, handoff = stamp + 20 * kMs;
  rig.offer(w, stamp);
  w.handoff(handoff);
  // A second frame while the first is in flight is held back, not handed over.
  rig.offer(w, stamp + 66 * kMs);
  w.handoff(handoff + 66 * kMs);
  std::int64_t seen = -1;
  for (std::int64_t t = handoff; t <= handoff + 5000 * kMs; t += 5 * kMs) {
    if (w.sync(t)) {
      seen = t;
      break;
    }
    EXPECT_EQ(w.latest(), nullptr);
  }
  ASSERT_GE(seen, 0) << "no result within 5 s of simulated time";
  ASSERT_NE(w.latest(), nullptr);
  const std::int64_t compute = w.latest()->compute_ns;
  EXPECT_GE(compute, 120 * kMs);
  const std::int64_t visible = handoff + (compute + 50 * kMs - 1) / (50 * kMs) * (50 * kMs);
  EXPECT_GE(seen, visible);            // not before its (quantised) compute time
  EXPECT_LT(seen - 5 * kMs, visible);  // and at the first poll after it
  EXPECT_EQ(w.latest()->seq, 1u);      // the frame handed over, not the newer one
  EXPECT_EQ(w.latest()->map.stamp_ns, stamp);
  // The held-back frame went to the worker when the first result was taken.
  std::int64_t second = -1;
  for (std::int64_t t = seen; t <= seen + 5000 * kMs; t += 5 * kMs) {
    if (w.sync(t)) {
      second = t;
      break;
    }
  }
  ASSERT_GE(second, 0);
  EXPECT_EQ(w.latest()->seq, 2u);
  EXPECT_GE(second - seen, 150 * kMs);
  w.stop();
  EXPECT_EQ(w.summary().frames, 2u);
  EXPECT_EQ(w.summary().overwritten, 0u);
}

TEST(FarodWorker, TheLoopSideDoesNotAllocateAfterWarmUp) {
  if (!rt::alloc_counting_available())
    GTEST_SKIP() << "rt/alloc_counter.cpp is not linked into this binary: nothing counts";
  for (const bool lockstep : {false, true}) {
    SCOPED_TRACE(lockstep ? "lockstep" : "real time");
    FarodWorker w(config(), camera(), VehicleMapParams{}, 160, 1000);
    w.start(lockstep);
    Rig rig;
    for (int i = 0; i < 20; ++i) rig.cloud.push({1.f, 0.f, 0.f, 100.f, 100.f, 10.f});
    std::uint64_t c0 = 0;
    int results = 0;
    for (int i = 0; i < 120; ++i) {
      const std::int64_t t = i * 66 * kMs;
      if (i == 20) {
        c0 = rt::watched_allocations();
        rt::watch_this_thread(true);
      }
      if (w.sync(t)) ++results;
      rig.offer(w, t);
      w.handoff(t + 10 * kMs);
      const FarodStatus s = w.status();
      if (w.latest()) {
        EXPECT_GE(w.latest()->seq, 1u);
      }
      EXPECT_FALSE(s.failed);
      if (!lockstep) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    rt::watch_this_thread(false);
    EXPECT_EQ(rt::watched_allocations() - c0, 0u);
    EXPECT_GT(results, 0);
    w.stop();
  }
}

TEST(FarodWorker, ParametersRoundTripAndBadFilesAreRefused) {
  const std::string dir = testing::TempDir() + "farod_worker_params";
  FarOdWeights w;
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0.f, 1.f);
  for (int r = 0; r < w.rows(); ++r)
    for (int c = 0; c < w.cols(); ++c) w(r, c) = n(rng);
  save_farod_weights(dir + "/p.yaml", w, {{"produced_by", "test_farod_worker"}});
  const FarOdWeights back = load_farod_weights(dir + "/p.yaml");
  EXPECT_EQ(back, w);
  EXPECT_THROW(load_farod_weights(dir + "/missing.yaml"), std::invalid_argument);
  {
    std::ofstream(dir + "/short.yaml") << "format: nearfar-farod-params-1\nweights:\n"
                                       << "  ground: [1, 2]\n  obstacle: [1]\n  blocked: [1]\n";
  }
  EXPECT_THROW(load_farod_weights(dir + "/short.yaml"), std::invalid_argument);
  // A trainer's defaults file is not a warm-up's parameters (the format tag says which).
  EXPECT_THROW(load_farod_defaults(dir + "/p.yaml"), std::invalid_argument);
  // far-trained refuses to start without its parameters, and says how to make them.
  FarodConfig cfg = config();
  cfg.mode = FarodMode::trained;
  cfg.trained_params = dir + "/missing.yaml";
  try {
    check_farod_files(cfg);
    ADD_FAILURE() << "far-trained started without parameters";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("missing.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--save-params"), std::string::npos) << e.what();
  }
  cfg.trained_params = dir + "/p.yaml";
  EXPECT_NO_THROW(check_farod_files(cfg));
  // A --save-params that names a directory is refused before the drive, not after it.
  cfg.save_params = dir;
  try {
    check_farod_files(cfg);
    ADD_FAILURE() << "a directory was accepted as the parameters file to write";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "--save-params " + dir + ": is a directory; give the file to write");
  }
  cfg.save_params.clear();
  FarodWorker worker(cfg, camera(), VehicleMapParams{}, 160, 1000);
  EXPECT_EQ(worker.summary().params_loaded, dir + "/p.yaml");
}

TEST(FarodWorker, TheShellsFarodReportShowsTheWorkersFigures) {
  OperatorView v;
  EXPECT_NE(shell::farod_text(v).find("not running"), std::string::npos);
  v.farod.running = true;
  v.farod.mode = FarodMode::trained;
  v.farod.status.frames = 12;
  v.farod.status.hz = 2.5;
  v.farod.status.error_rate = 0.125f;
  v.farod.status.ring = {3, 4, 5};
  v.farod.status.ring_capacity = 300;
  v.farod.status.confusion = {{{8, 1, 0}, {2, 5, 1}, {0, 3, 4}}};
  v.farod.status.error_rate_mean = static_cast<float>(pooled_error(v.farod.status.confusion));
  v.farod.far_age_ms = 800;
  v.farod.far_used = true;
  v.farod.offered = 40;
  v.farod.overwritten = 27;
  const std::string t = shell::farod_text(v);
  for (const char* want :
       {"far-trained", "12 frames at 2.50 Hz", "last 12.5%", "ground 3", "obstacle 4",
        "blocked 5 of 300", "800 ms old", "merged", "40 offered, 27 overwritten",
        "pooled 29.2% of 24", "ground 8/1/0, obstacle 2/5/1, blocked 0/3/4"})
    EXPECT_NE(t.find(want), std::string::npos) << want << " not in:\n" << t;
  v.farod.far_used = false;
  EXPECT_NE(shell::farod_text(v).find("dropped"), std::string::npos);
}
