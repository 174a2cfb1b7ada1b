#pragma once
// FAR-OD (Hadsell et al. secs. 5-6) on its own low-priority thread, next to the real-time loop.
//
// Data flow (design.md "Data crosses threads one way, without waiting"):
//   loop --offer()/handoff()--> LatestSlot<FarodInput> --> worker: rectify, FarOd::step
//   worker --> LatestSlot<FarodResult> --take()--> loop: move_map + merge_near_far (navigator)
// Both are triple buffers: a frame the worker has not taken yet is overwritten by the next one
// (counted), never queued, and neither side ever waits for the other in real time.
//
// Loop side (offer, handoff, sync, latest, status): no heap allocation, no lock, no blocking,
// with one documented exception: in lockstep simulation sync() waits for the worker when its
// result may be due, because simulated time must not run ahead of a computation it is charged
// for (see sync()).
//
// Visibility: a result becomes visible to the loop at handoff + compute, where handoff is the
// loop's clock when it handed the frame over (after the loop's own cycle on that frame, so at
// or after the frame's stamp) and compute is the worker's measured time for the frame: wall
// time in real time (the result is simply published then), thread CPU time in lockstep,
// rounded up to lockstep_quantum_ns so that a run repeats while each frame's compute stays in
// the same quantum (the loop's own charge is rounded the same way, hal/sim/sim_robot.hpp).
//
// Lockstep protocol (one frame in flight, so that the simulated worker is never faster than
// the real one and the frame it takes does not depend on thread timing): the loop fills the
// input buffer every frame but publishes it only when the worker is idle, and then records the
// handoff time; the worker takes exactly that frame. At every poll, while a frame is in flight,
// sync(now) waits until the worker has either finished (its result then becomes visible at the
// first poll with now >= handoff + quantised compute) or used more CPU time than now - handoff
// (the result cannot be due yet). The simulation therefore runs no faster than FAR-OD computes.
#include <atomic>
#include <cstdint>
#include <ctime>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "hal/latest_slot.hpp"
#include "hal/spsc_ring.hpp"
#include "hal/stereo_camera.hpp"
#include "nav/core/calibration.hpp"
#include "nav/core/ground_plane.hpp"
#include "nav/core/point_cloud.hpp"
#include "nav/farod/farod.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/stereo/rectifier.hpp"

namespace nearfar::firmware {

// The paper's three modes: (1) --mode fast, (2) --mode far, (3) --mode far-trained.
enum class FarodMode : std::uint8_t { off, untrained, trained };
// Inline: the shell's reports name the mode without linking the worker (tests/fuzz's shell).
constexpr std::string_view to_string(FarodMode m) {
  switch (m) {
    case FarodMode::off:
      return "off";
    case FarodMode::untrained:
      return "far";
    case FarodMode::trained:
      return "far-trained";
  }
  return "?";
}

struct FarodSummary;

// Where a run's FAR-OD summary goes when its worker stops (the composition root owns it).
struct FarodSink {
  std::vector<FarodSummary>* runs = nullptr;
};

// nav.farod in the config (firmware/config/nearfar.yaml documents each key); mode, seed,
// pictures_dir, save_params and sink are set per run by the composition root.
struct FarodConfig {
  FarodMode mode = FarodMode::off;
  std::string model;           // the ONNX feature network (tools/farod_train)
  std::string defaults;        // the trainer's farod_defaults.yaml; "" = all-zero defaults
  std::string trained_params;  // far-trained: the warm-up drive's parameters, loaded at start
  std::string save_params;     // written with the classifier's parameters at the end ("" none)
  int width = 320;             // the left image FAR-OD sees (the pyramid's calibration)
  int picture_every = 20;      // FAR-OD frames between DIR/farod_SEED_NNN.png (0 = none)
  // 100 ms: above the shipped model's compute on a loaded host (firmware/config/nearfar.yaml).
  std::int64_t lockstep_quantum_ns = 100'000'000;
  // FAR-OD takes a frame at most this often (by the frames' stamps; 0 = every frame). 200 ms,
  // 5 Hz: the far map then changes every 0.26 m at 1.3 m/s, far finer than its 0.9 m windows,
  // and FAR-OD takes ~20% of a core, not all the idle time a 15 Hz camera would give it (the
  // paper's ran at 0.5-1 Hz). Each frame then also brings the robot to new ground, so that
  // frames (the error rate's x axis, the paper's Fig. 8) are comparable to the paper's.
  std::int64_t min_period_ns = 200'000'000;
  FarOdParams farod;
  // Per run.
  std::string pictures_dir;
  std::uint64_t seed = 0;
  FarodSink sink;
  // Tests: runs on the worker before each frame (to stall it, or to burn CPU time).
  std::function<void()> before_frame;
};

// The classifier's parameters (nav/farod/farod_params_io.hpp's nearfar-farod-params-1: what
// --save-params writes and far-trained reads) and the trainer's defaults
// (nearfar-farod-defaults-1). Both loads throw std::invalid_argument naming the file and what is
// wrong (missing, unreadable, wrong format or shape, non-finite); save std::runtime_error.
FarOdWeights load_farod_weights(const std::string& path);
FarOdWeights load_farod_defaults(const std::string& path);
void save_farod_weights(const std::string& path, const FarOdWeights& w,
                        std::vector<std::pair<std::string, std::string>> provenance);
// Loads the model (and the parameters the mode needs) once, so that a bad file stops the
// firmware at start with a clear error instead of failing a run. std::invalid_argument.
void check_farod_files(const FarodConfig& cfg);

// What the worker hands the loop, small and trivially copyable (a Seqlock's payload).
struct FarodStatus {
  std::uint64_t frames = 0;  // frames FAR-OD processed
  double hz = 0;             // on the clock's timeline (frame stamps)
  float error_rate = 0;      // the last frame's held-out error (NaN: nothing held out)
  // Every held-out window so far pooled, wrong / held out (NaN before the first): each window
  // weighs once, so frames that hold out one window do not outweigh those that hold out ten.
  float error_rate_mean = 0;
  FarOdConfusion confusion{};  // those windows, [label][prediction] (FarOdStats::held_confusion)
  std::array<int, kFarOdClasses> ring{};  // samples per class in the training ring
  int ring_capacity = 0;                  // per class
  double last_ms = 0;                     // the last frame's compute time
  bool failed = false;
};

struct FarodInput {
  std::uint64_t seq = 0;
  cv::Mat left;              // the camera's rectified left image (the worker scales it)
  PointCloud cloud;          // FAST-OD's cloud of this frame
  double cloud_scale = 1.0;  // FAR-OD's image px per cloud px
  GroundPlane ground;
  Pose2 pose;
  std::int64_t stamp_ns = 0;
};

struct FarodResult {
  FarodResult() = default;      // not an aggregate: VehicleMap's constructor is explicit
  std::uint64_t seq = 0;        // the input's
  VehicleMap map;               // stamp_ns and pose: the frame's
  std::int64_t compute_ns = 0;  // wall time (real time) or thread CPU time (lockstep)
  FarOdStats stats;
};

// One picture's worth of a frame (Fig. 7), copied by the worker for the pictures thread.
struct FarodSnapshot {
  FarodSnapshot() = default;
  std::uint64_t frame = 0;
  cv::Mat left;  // rectified, FarodConfig::width
  struct Window {
    float u_begin, u_end, v;
    std::int8_t stereo;  // -1 unlabelled, else index_of(FarOdLabel)
    std::int8_t predicted;
    std::uint8_t role;  // FarOdWindowRole
  };
  std::vector<Window> windows;  // capacity: FarOd::max_windows()
  std::size_t count = 0;
  VehicleMap map;
  float error_rate = 0;
};

// The FAR-OD frames (0-based) whose error rate the report pools as "10-50": once learning has
// settled, as the paper's Fig. 8 is read, inclusive.
inline constexpr std::size_t kFarodErrorFirst = 10, kFarodErrorLast = 50;

struct FarodSummary {
  FarodMode mode = FarodMode::off;
  std::uint64_t frames = 0, offered = 0, overwritten = 0;
  std::uint64_t results_taken = 0, far_maps_dropped = 0;  // loop side: too old to merge
  double hz = 0;
  std::vector<double> error_rate;  // per FAR-OD frame (NaN where nothing was held out)
  std::vector<int> held_out;       // per FAR-OD frame: the windows error_rate is measured on
  // The held-out windows pooled, [label][prediction]: of every frame, and of frames
  // kFarodErrorFirst..kFarodErrorLast (the Done-means window of the paper's Fig. 8).
  FarOdConfusion confusion{}, confusion_10_50{};
  double time_p50_ms = 0, time_p99_ms = 0;
  std::uint64_t pictures = 0;
  std::string params_loaded, params_saved, failure;
};

class FarodWorker {
 public:
  // camera: the calibration of the loop's frames (rectified); map: the vehicle map's geometry;
  // cloud_width, cloud_capacity: of the navigator's FAST-OD cloud. Loads the model and the
  // mode's parameters; throws std::invalid_argument on a missing or bad file or parameter.
  // Allocates every buffer and starts no thread (start()).
  FarodWorker(const FarodConfig& cfg, const StereoCalibration& camera, const VehicleMapParams& map,
              int cloud_width, std::size_t cloud_capacity);
  ~FarodWorker();
  FarodWorker(const FarodWorker&) = delete;
  FarodWorker& operator=(const FarodWorker&) = delete;

  // The "farod" thread (and the pictures thread when pictures_dir is set).
  void start(bool lockstep);
  // Joins the threads, writes save_params and hands the summary to the sink (farod_error.png
  // is the report's: one curve per run, like the paper's Fig. 8). Idempotent; never throws.
  void stop();

  // ---- loop side: no heap allocation, no lock, never blocks (sync: see the file comment).
  // Copies the frame's inputs into the input buffer (overwriting one not handed over), unless
  // it comes sooner than min_period_ns after the last frame taken in (then it is skipped).
  void offer(const hal::StereoFrame& frame, const PointCloud& cloud, const GroundPlane& g,
             const Pose2& pose);
  // After the loop's cycle on the offered frame: hands it to the worker (real time: at once;
  // lockstep: when the worker is idle, else at a later sync()).
  void handoff(std::int64_t now_ns);
  // Every poll: takes a result that is visible at now_ns. True when a new one was taken.
  bool sync(std::int64_t now_ns);
  // The newest taken result; null before the first.
  const FarodResult* latest() const { return have_result_ ? &out_.read_buffer() : nullptr; }
  FarodStatus status() const;
  void count_dropped() { ++dropped_; }
  std::uint64_t offered() const { return offered_; }

  // ---- after stop()
  const FarodSummary& summary() const { return summary_; }

 private:
  void run();
  void process(const FarodInput& in);
  void fail(const std::string& what);  // the worker's: records it, stops taking frames
  void pictures_loop();
  void draw_snapshot(const FarodSnapshot& s);
  void publish_go(std::int64_t now_ns);
  std::int64_t worker_cpu_ns() const;

  FarodConfig cfg_;
  StereoCalibration cal_;  // of FAR-OD's image (the camera's scaled to cfg.width)
  double cloud_scale_ = 1.0;
  std::unique_ptr<FarOd> farod_;
  cv::Mat left_;  // the frame scaled to cal_ (worker)
  bool lockstep_ = false;
  // Loop -> worker.
  hal::LatestSlot<FarodInput> in_;
  std::uint64_t offered_ = 0, filled_seq_ = 0, published_seq_ = 0;
  std::int64_t last_offered_stamp_ns_ = 0;
  bool pending_ = false;  // a filled input not yet published (lockstep)
  // Lockstep handshake: go_ counts handoffs, done_ the worker's finished frames.
  std::atomic<std::uint64_t> go_{0}, done_{0};
  std::atomic<std::int64_t> job_cpu0_{-1};  // the worker's CPU clock when it took the frame
  std::atomic<std::int64_t> job_compute_{0};
  std::int64_t handoff_ns_ = 0;
  bool in_flight_ = false;
  clockid_t worker_clock_{};
  // Worker -> loop.
  hal::LatestSlot<FarodResult> out_;
  bool have_result_ = false;
  std::uint64_t taken_ = 0, dropped_ = 0;
  hal::Seqlock<FarodStatus> status_;
  // Worker -> pictures thread.
  hal::SpscRing<FarodSnapshot> pictures_{4};
  // Worker's own.
  std::uint64_t worker_taken_ = 0, last_taken_seq_ = 0;
  std::vector<std::int64_t> times_ns_;
  std::vector<double> errors_;
  std::vector<int> held_out_;
  FarOdConfusion confusion_{}, confusion_10_50_{};
  std::int64_t first_stamp_ = 0, last_stamp_ = 0;
  std::string failure_;
  std::atomic<bool> stop_{false}, failed_{false}, warmed_{false};
  std::atomic<std::uint64_t> pictures_written_{0};
  std::thread thread_, pictures_thread_;
  bool stopped_ = false, started_ = false;
  FarodSummary summary_;
};

}  // namespace nearfar::firmware
