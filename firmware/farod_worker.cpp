#include "firmware/farod_worker.hpp"

#include <pthread.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "firmware/farod_pictures.hpp"
#include "firmware/rt/threads.hpp"
#include "hal/clock.hpp"
#include "nav/farod/farod_params_io.hpp"

namespace nearfar::firmware {
namespace {

void nap(std::int64_t ns) {
  const timespec ts{0, static_cast<long>(ns)};
  nanosleep(&ts, nullptr);
}

double quantile_ms(std::vector<std::int64_t> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return 1e-6 * static_cast<double>(v[std::min(i, v.size() - 1)]);
}

}  // namespace

FarOdWeights load_farod_weights(const std::string& path) {
  if (path.empty()) throw std::invalid_argument("FAR-OD parameters: no file given");
  if (!std::filesystem::exists(path))
    throw std::invalid_argument(path + ": FAR-OD parameters: no such file");
  try {
    return read_farod_params(path).weights;
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(e.what());
  }
}

FarOdWeights load_farod_defaults(const std::string& path) {
  if (!std::filesystem::exists(path))
    throw std::invalid_argument(path + ": FAR-OD defaults: no such file");
  try {
    return read_farod_defaults(path).weights;
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(e.what());
  }
}

void save_farod_weights(const std::string& path, const FarOdWeights& w,
                        std::vector<std::pair<std::string, std::string>> provenance) {
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  FarOdParamsFile f;
  f.weights = w;
  f.provenance = std::move(provenance);
  write_farod_params(path, f);
}

void check_farod_files(const FarodConfig& cfg) {
  if (cfg.mode == FarodMode::off) return;
  if (cfg.model.empty()) throw std::invalid_argument("nav.farod.model: no model file configured");
  (void)FeatureNet::from_file(cfg.model);
  if (!cfg.defaults.empty()) (void)load_farod_defaults(cfg.defaults);
  // Refused now rather than when the drive ends: a warm-up drive is not cheap to repeat.
  std::error_code ec;
  if (!cfg.save_params.empty() && std::filesystem::is_directory(cfg.save_params, ec))
    throw std::invalid_argument("--save-params " + cfg.save_params +
                                ": is a directory; give the file to write");
  if (cfg.mode == FarodMode::trained) {
    if (cfg.trained_params.empty())
      throw std::invalid_argument(
          "--mode far-trained: no parameters file (nav.farod.trained_params or --farod-params)");
    try {
      (void)load_farod_weights(cfg.trained_params);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("--mode far-trained: ") + e.what() +
                                  " (make one with a warm-up drive: --mode far --save-params "
                                  "FILE; README.md, FAR-OD)");
    }
  }
}

FarodWorker::FarodWorker(const FarodConfig& cfg, const StereoCalibration& camera,
                         const VehicleMapParams& map, int cloud_width, std::size_t cloud_capacity)
    : cfg_(cfg) {
  if (cfg.mode == FarodMode::off)
    throw std::invalid_argument("FarodWorker: mode must not be off (FAST-OD only needs none)");
  if (cfg.width <= 0 || cfg.width > camera.width)
    throw std::invalid_argument("nav.farod.width: must be in (0, camera width " +
                                std::to_string(camera.width) + "], got " +
                                std::to_string(cfg.width));
  if (cloud_width <= 0) throw std::invalid_argument("FarodWorker: cloud_width must be > 0");
  if (cfg.lockstep_quantum_ns <= 0)
    throw std::invalid_argument("nav.farod.lockstep_quantum_ms: must be > 0");
  if (cfg.picture_every < 0) throw std::invalid_argument("nav.farod.picture_every: must be >= 0");
  if (cfg.min_period_ns < 0) throw std::invalid_argument("nav.farod.min_period_ms: must be >= 0");
  cal_ = Rectifier(camera, cfg.width).calibration();
  cloud_scale_ = static_cast<double>(cal_.width) / cloud_width;
  if (cfg.model.empty()) throw std::invalid_argument("nav.farod.model: no model file configured");
  FarOdWeights defaults = FarOdWeights::Zero();
  if (!cfg.defaults.empty()) defaults = load_farod_defaults(cfg.defaults);
  farod_ = std::make_unique<FarOd>(cfg.farod, cal_, FeatureNet::from_file(cfg.model), defaults, map,
                                   &hal::wall_ns);
  if (cfg.mode == FarodMode::trained) {
    check_farod_files(cfg);  // the message that says how to make the file
    farod_->set_params(load_farod_weights(cfg.trained_params));
    summary_.params_loaded = cfg.trained_params;
  }
  left_.create(cal_.height, cal_.width, CV_8UC3);
  in_.prepare([&](FarodInput& b) {
    b.left.create(camera.height, camera.width, CV_8UC3);
    b.cloud.reserve(cloud_capacity);
  });
  out_.prepare([&](FarodResult& r) { r.map = VehicleMap(map); });
  const std::size_t windows = farod_->max_windows();
  pictures_.prepare([&](FarodSnapshot& s) {
    s.left.create(cal_.height, cal_.width, CV_8UC3);
    s.windows.resize(windows);
    s.map = VehicleMap(map);
  });
  // An hour at 3 Hz: the summary's per-frame lists never reallocate in a normal run.
  times_ns_.reserve(10000);
  errors_.reserve(10000);
  held_out_.reserve(10000);
  summary_.mode = cfg.mode;
  FarodStatus st;
  st.ring_capacity = cfg.farod.ring_per_class;
  status_.store(st);
}

FarodWorker::~FarodWorker() {
  stop();
}

void FarodWorker::start(bool lockstep) {
  if (started_) return;
  started_ = true;
  lockstep_ = lockstep;
  thread_ = std::thread([this] { run(); });
  pthread_getcpuclockid(thread_.native_handle(), &worker_clock_);
  // The loop starts when the worker has warmed its heap (FarOd::warm_up), not before.
  while (!warmed_.load(std::memory_order_acquire)) nap(1'000'000);
  if (!cfg_.pictures_dir.empty()) {
    std::filesystem::create_directories(cfg_.pictures_dir);
    pictures_thread_ = std::thread([this] { pictures_loop(); });
  }
}

std::int64_t FarodWorker::worker_cpu_ns() const {
  timespec ts{};
  clock_gettime(worker_clock_, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void FarodWorker::offer(const hal::StereoFrame& frame, const PointCloud& cloud,
                        const GroundPlane& g, const Pose2& pose) {
  // An eighth of slack: a camera's period need not divide min_period (15 Hz: 3 frames are
  // 199.99 ms), and a frame a few ms early should not wait a whole extra period.
  const std::int64_t since = frame.left_stamp_ns - last_offered_stamp_ns_;
  if (offered_ > 0 && since < cfg_.min_period_ns - cfg_.min_period_ns / 8) return;
  last_offered_stamp_ns_ = frame.left_stamp_ns;
  FarodInput& b = in_.write_buffer();
  frame.left.copyTo(b.left);  // same size and type as prepared: no allocation
  b.cloud = cloud;            // within the reserved capacity: no allocation
  b.cloud_scale = cloud_scale_;
  b.ground = g;
  b.pose = pose;
  b.stamp_ns = frame.left_stamp_ns;
  b.seq = ++offered_;
  pending_ = true;
}

void FarodWorker::publish_go(std::int64_t now_ns) {
  in_.publish();
  pending_ = false;
  handoff_ns_ = now_ns;
  in_flight_ = true;
  job_cpu0_.store(-1, std::memory_order_relaxed);
  go_.fetch_add(1, std::memory_order_release);
}

void FarodWorker::handoff(std::int64_t now_ns) {
  if (!pending_ || failed_.load(std::memory_order_relaxed)) return;
  if (!lockstep_) {
    in_.publish();
    pending_ = false;
    return;
  }
  if (!in_flight_) publish_go(now_ns);
}

bool FarodWorker::sync(std::int64_t now_ns) {
  if (!lockstep_) {
    if (!out_.fetch()) return false;
    have_result_ = true;
    ++taken_;
    return true;
  }
  if (!in_flight_) return false;
  while (done_.load(std::memory_order_acquire) != go_.load(std::memory_order_relaxed)) {
    if (failed_.load(std::memory_order_acquire)) {
      in_flight_ = false;
      return false;
    }
    // Not finished. If it has already used more CPU than the simulated time since the
    // handoff, its result cannot be visible yet; otherwise it might be, and only the worker
    // can tell: wait for it (sleeping, so that it gets the CPU).
    const std::int64_t c0 = job_cpu0_.load(std::memory_order_acquire);
    if (c0 >= 0 && worker_cpu_ns() - c0 >= now_ns - handoff_ns_) return false;
    nap(100'000);
  }
  const std::int64_t q = cfg_.lockstep_quantum_ns;
  const std::int64_t compute = job_compute_.load(std::memory_order_relaxed);
  if (now_ns < handoff_ns_ + (compute + q - 1) / q * q) return false;
  in_flight_ = false;
  if (out_.fetch()) {
    have_result_ = true;
    ++taken_;
  }
  // A frame that arrived while the worker was busy goes now: the worker is idle from here.
  if (pending_) publish_go(now_ns);
  return true;
}

FarodStatus FarodWorker::status() const {
  FarodStatus s;
  status_.try_load(s);
  return s;
}

void FarodWorker::run() {
  rt::apply_thread_spec("farod");
  try {
    farod_->warm_up();
  } catch (const std::exception& e) {
    fail(std::string("warm-up: ") + e.what());
  }
  warmed_.store(true, std::memory_order_release);
  std::uint64_t seen_go = 0;
  if (failed_.load(std::memory_order_relaxed)) return;
  while (!stop_.load(std::memory_order_relaxed)) {
    if (lockstep_) {
      const std::uint64_t g = go_.load(std::memory_order_acquire);
      if (g == seen_go) {
        nap(100'000);
        continue;
      }
      seen_go = g;
      if (!in_.fetch()) {  // cannot happen: go follows a publish
        done_.store(seen_go, std::memory_order_release);
        continue;
      }
    } else if (!in_.fetch()) {
      nap(2'000'000);
      continue;
    }
    try {
      process(in_.read_buffer());
    } catch (const std::exception& e) {
      fail(e.what());
      break;
    }
    if (lockstep_) done_.store(seen_go, std::memory_order_release);
  }
}

void FarodWorker::fail(const std::string& what) {
  failure_ = what;
  FarodStatus st = status();
  st.failed = true;
  status_.store(st);
  failed_.store(true, std::memory_order_release);
}

void FarodWorker::process(const FarodInput& in) {
  const std::int64_t c0 = hal::thread_cpu_ns(), w0 = hal::wall_ns();
  job_cpu0_.store(c0, std::memory_order_release);
  if (cfg_.before_frame) cfg_.before_frame();
  const cv::Mat* left = &in.left;
  if (in.left.cols != cal_.width || in.left.rows != cal_.height) {
    cv::resize(in.left, left_, left_.size(), 0, 0, cv::INTER_AREA);
    left = &left_;
  }
  FarodResult& r = out_.write_buffer();
  r.stats = farod_->step(*left, in.cloud, in.cloud_scale, in.ground, in.pose, in.stamp_ns, r.map);
  r.seq = in.seq;
  r.compute_ns = lockstep_ ? hal::thread_cpu_ns() - c0 : hal::wall_ns() - w0;
  job_compute_.store(r.compute_ns, std::memory_order_relaxed);
  ++worker_taken_;
  last_taken_seq_ = in.seq;
  times_ns_.push_back(r.compute_ns);
  const float err = r.stats.error_rate;
  errors_.push_back(err);
  held_out_.push_back(r.stats.held_out);
  const std::size_t frame = worker_taken_ - 1;
  const bool in_10_50 = frame >= kFarodErrorFirst && frame <= kFarodErrorLast;
  for (std::size_t l = 0; l < confusion_.size(); ++l)
    for (std::size_t c = 0; c < confusion_[l].size(); ++c) {
      confusion_[l][c] += r.stats.held_confusion[l][c];
      if (in_10_50) confusion_10_50_[l][c] += r.stats.held_confusion[l][c];
    }
  if (worker_taken_ == 1) first_stamp_ = in.stamp_ns;
  last_stamp_ = in.stamp_ns;
  if (!cfg_.pictures_dir.empty() && cfg_.picture_every > 0 &&
      (worker_taken_ - 1) % static_cast<std::uint64_t>(cfg_.picture_every) == 0) {
    pictures_.try_push([&](FarodSnapshot& s) {
      s.frame = worker_taken_ - 1;
      left->copyTo(s.left);
      const auto& wins = farod_->pyramid().windows();
      const auto labels = farod_->stereo_labels();
      const auto probs = farod_->probabilities();
      const auto roles = farod_->roles();
      s.count = std::min({wins.size(), labels.size(), s.windows.size()});
      for (std::size_t i = 0; i < s.count; ++i) {
        const PyramidWindow& w = wins[i];
        const FarOdProbs& p = probs[i];
        const auto best = std::max_element(p.begin(), p.end()) - p.begin();
        s.windows[i] = {
            static_cast<float>(w.u_begin),
            static_cast<float>(w.u_end),
            static_cast<float>(w.v),
            static_cast<std::int8_t>(labels[i].labeled ? index_of(labels[i].label) : -1),
            static_cast<std::int8_t>(best),
            static_cast<std::uint8_t>(roles[i])};
      }
      s.map = r.map;
      s.error_rate = err;
    });
  }
  out_.publish();
  FarodStatus st;
  st.frames = worker_taken_;
  const double span = static_cast<double>(last_stamp_ - first_stamp_) * 1e-9;
  st.hz = worker_taken_ > 1 && span > 0 ? static_cast<double>(worker_taken_ - 1) / span : 0.0;
  st.error_rate = err;
  st.error_rate_mean = static_cast<float>(pooled_error(confusion_));
  st.confusion = confusion_;
  for (int c = 0; c < kFarOdClasses; ++c)
    st.ring[static_cast<std::size_t>(c)] = farod_->ring().size(static_cast<FarOdLabel>(c));
  st.ring_capacity = cfg_.farod.ring_per_class;
  st.last_ms = 1e-6 * static_cast<double>(r.compute_ns);
  status_.store(st);
}

void FarodWorker::pictures_loop() {
  rt::apply_thread_spec("pictures");
  auto drain = [&] {
    while (pictures_.try_pop([&](const FarodSnapshot& s) { draw_snapshot(s); })) {
    }
  };
  while (!stop_.load(std::memory_order_relaxed)) {
    drain();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  drain();
}

void FarodWorker::draw_snapshot(const FarodSnapshot& s) {
  char name[64];
  std::snprintf(name, sizeof name, "/farod_%llu_%03llu.png",
                static_cast<unsigned long long>(cfg_.seed),
                static_cast<unsigned long long>(pictures_written_.load()));
  if (cv::imwrite(cfg_.pictures_dir + name, farod_figure(s))) ++pictures_written_;
}

void FarodWorker::stop() {
  if (stopped_) return;
  stopped_ = true;
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
  if (pictures_thread_.joinable()) pictures_thread_.join();
  FarodSummary& s = summary_;
  s.frames = worker_taken_;
  s.offered = offered_;
  const std::uint64_t unconsumed = offered_ > last_taken_seq_ ? 1 : 0;  // the last, still waiting
  s.overwritten = offered_ - std::min(offered_, worker_taken_ + unconsumed);
  s.results_taken = taken_;
  s.far_maps_dropped = dropped_;
  const double span = static_cast<double>(last_stamp_ - first_stamp_) * 1e-9;
  s.hz = worker_taken_ > 1 && span > 0 ? static_cast<double>(worker_taken_ - 1) / span : 0.0;
  s.error_rate = errors_;
  s.held_out = held_out_;
  s.confusion = confusion_;
  s.confusion_10_50 = confusion_10_50_;
  s.time_p50_ms = quantile_ms(times_ns_, 0.5);
  s.time_p99_ms = quantile_ms(times_ns_, 0.99);
  s.pictures = pictures_written_.load();
  s.failure = failure_;
  // From here on nothing may throw: stop() runs from destructors.
  try {
    if (!cfg_.save_params.empty() && failure_.empty()) {
      save_farod_weights(cfg_.save_params, farod_->params(),
                         {{"produced_by", "nearfard --mode " + std::string(to_string(cfg_.mode)) +
                                              " --save-params"},
                          {"seed", std::to_string(cfg_.seed)},
                          {"frames", std::to_string(worker_taken_)},
                          {"model", cfg_.model}});
      s.params_saved = cfg_.save_params;
    }
  } catch (const std::exception& e) {
    if (s.failure.empty()) s.failure = e.what();
  }
  if (cfg_.sink.runs) cfg_.sink.runs->push_back(s);
}

}  // namespace nearfar::firmware
