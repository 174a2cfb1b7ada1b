#include "firmware/report.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>

#include "firmware/farod_pictures.hpp"
#include "firmware/json_text.hpp"
#include "hal/sim/overview.hpp"

namespace nearfar::firmware {
namespace {

// The figure of merit: the held-out error over FAR-OD frames 10-50 (the paper's
// Fig. 8 window once learning has settled), the windows of those frames pooled: wrong / held
// out (the worker's confusion of those frames). A frame holds out only a few windows here
// (a fifth of its labelled windows, by 2 m square), so one frame's rate is 0, 1/3 or 1 by
// chance; pooling weighs each window once. NaN when none of those frames held any out.
struct Error1050 {
  double pooled = std::nan("");
  double frame_mean = std::nan("");  // the plain mean of the per-frame rates, for comparison
  long windows = 0;
};
Error1050 error_10_50(const FarodSummary& f) {
  Error1050 e;
  e.pooled = pooled_error(f.confusion_10_50);
  e.windows = confusion_total(f.confusion_10_50);
  double sum = 0;
  int frames = 0;
  for (std::size_t i = kFarodErrorFirst; i <= kFarodErrorLast && i < f.error_rate.size(); ++i) {
    if (!std::isfinite(f.error_rate[i])) continue;
    sum += f.error_rate[i];
    ++frames;
  }
  if (frames > 0) e.frame_mean = sum / frames;
  return e;
}

// [[ground as ground, as obstacle, as blocked], [obstacle as ...], [blocked as ...]].
std::string confusion_json(const FarOdConfusion& m) {
  std::ostringstream o;
  o << "[";
  for (std::size_t l = 0; l < m.size(); ++l) {
    o << (l ? ", [" : "[");
    for (std::size_t c = 0; c < m[l].size(); ++c) o << (c ? ", " : "") << m[l][c];
    o << "]";
  }
  o << "]";
  return o.str();
}

// JSON has no NaN: a frame without held-out windows is null.
std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream o;
  o << v;
  return o.str();
}

void farod_json(std::ostringstream& js, const FarodSummary& f) {
  js << ", \"farod\": {\"mode\": " << json_quoted(std::string(to_string(f.mode)))
     << ", \"frames\": " << f.frames << ", \"hz\": " << f.hz << ", \"error_rate\": [";
  for (std::size_t k = 0; k < f.error_rate.size(); ++k)
    js << (k ? ", " : "") << json_number(f.error_rate[k]);
  js << "], \"held_out\": [";
  for (std::size_t k = 0; k < f.held_out.size(); ++k) js << (k ? ", " : "") << f.held_out[k];
  const Error1050 e = error_10_50(f);
  js << "], \"error_rate_mean_10_50\": " << json_number(e.pooled)
     << ", \"error_rate_frame_mean_10_50\": " << json_number(e.frame_mean)
     << ", \"held_out_10_50\": " << e.windows
     << ", \"confusion_10_50\": " << confusion_json(f.confusion_10_50)
     << ", \"confusion\": " << confusion_json(f.confusion)
     << ", \"time_ms\": {\"p50\": " << f.time_p50_ms << ", \"p99\": " << f.time_p99_ms
     << "}, \"frames_offered\": " << f.offered << ", \"frames_overwritten\": " << f.overwritten
     << ", \"results_taken\": " << f.results_taken
     << ", \"stale_far_map_frames\": " << f.far_maps_dropped << ", \"pictures\": " << f.pictures
     << ", \"params_loaded\": " << json_quoted(f.params_loaded)
     << ", \"params_saved\": " << json_quoted(f.params_saved)
     << ", \"failure\": " << json_quoted(f.failure) << "}";
}

double run_time(const RunResult& r) {
  return r.truth.finished ? r.truth.finish_time_s : r.truth.time_s;
}

// The numeric per-run figures, by name, in summary.json order; averaged into "mean".
std::vector<std::pair<std::string, double>> figures(const RunResult& r) {
  std::vector<std::pair<std::string, double>> f = {
      {"reached_goal", r.truth.finished ? 1.0 : 0.0},
      {"time_s", run_time(r)},
      {"distance_m", r.truth.distance_m},
      {"crashes", r.truth.bumps},
      {"dead_end_entered", r.truth.dead_end_entered ? 1.0 : 0.0},
      {"stops_commanded", static_cast<double>(r.stops_commanded)},
      {"loop_hz", r.loop_hz},
  };
  if (r.has_loop) {
    f.push_back({"deadline_misses", static_cast<double>(r.loop.deadline_misses)});
    f.push_back({"loop_heap_allocations", static_cast<double>(r.loop.heap_allocations)});
  }
  if (r.has_farod) {
    f.push_back({"farod_frames", static_cast<double>(r.farod.frames)});
    f.push_back({"farod_hz", r.farod.hz});
  }
  return f;
}

}  // namespace

void print_report(const Options& o, const std::string& world_file,
                  const std::vector<RunResult>& runs) {
  const bool loop = !runs.empty() && runs[0].has_loop;
  std::printf("nearfard: world %s (%s), mode %s, %s\n", o.world.c_str(), world_file.c_str(),
              loop ? o.mode.c_str() : "route",
              o.realtime ? "real time" : "lockstep simulated time");
  std::printf("%4s %6s %-8s %8s %10s %7s %8s %7s %6s", "run", "seed", "finished", "time_s",
              "distance_m", "crashes", "dead_end", "frames", "stops");
  if (loop)
    std::printf(" %7s %7s %7s %6s %6s %6s %-11s", "p50_ms", "p99_ms", "max_ms", "misses", "hz",
                "allocs", "policy");
  std::printf("  %s\n", "ended");
  double t = 0, d = 0, c = 0, f = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const RunResult& r = runs[i];
    std::printf("%4zu %6llu %-8s %8.2f %10.2f %7d %8s %7llu %6llu", i + 1,
                static_cast<unsigned long long>(r.seed), r.truth.finished ? "yes" : "no",
                run_time(r), r.truth.distance_m, r.truth.bumps,
                r.truth.dead_end_entered ? "yes" : "no", static_cast<unsigned long long>(r.frames),
                static_cast<unsigned long long>(r.stops_commanded));
    if (loop)
      std::printf(" %7.1f %7.1f %7.1f %6llu %6.1f %6lld %-11s", r.loop.latency_p50_ms,
                  r.loop.latency_p99_ms, r.loop.latency_max_ms,
                  static_cast<unsigned long long>(r.loop.deadline_misses), r.loop_hz,
                  static_cast<long long>(r.loop.heap_allocations), r.loop.sched_policy.c_str());
    std::printf("  %s\n", r.end_reason.c_str());
    t += run_time(r);
    d += r.truth.distance_m;
    c += r.truth.bumps;
    f += r.truth.finished;
  }
  const double n = static_cast<double>(runs.size());
  std::printf("mean        %7.0f%% %8.2f %10.2f %7.2f\n", 100.0 * f / n, t / n, d / n, c / n);
  for (const RunResult& r : runs) {
    const auto seed = static_cast<unsigned long long>(r.seed);
    for (const sim::Bump& b : r.truth.bumped)
      std::printf("  seed %llu: bumped %s at %.1f s, robot at (%.1f, %.1f)\n", seed,
                  b.obstacle.c_str(), b.time_s, b.at.x, b.at.y);
    for (const std::string& e : r.events) std::printf("  seed %llu: %s\n", seed, e.c_str());
    if (r.has_farod) {
      const FarodSummary& fs = r.farod;
      const Error1050 e = error_10_50(fs);
      char error[128] = "n/a (no window held out)";  // not "nan%"
      if (e.windows > 0)
        std::snprintf(error, sizeof error, "%.1f%% of %ld held-out windows (per-frame mean %.1f%%)",
                      100.0 * e.pooled, e.windows, 100.0 * e.frame_mean);
      std::printf(
          "  seed %llu: FAR-OD (%s): %llu frames at %.2f Hz, error rate frames 10-50 %s, compute "
          "p50 %.0f p99 %.0f ms; %llu of %llu frames overwritten, %llu frames with a stale far "
          "map\n",
          seed, std::string(to_string(fs.mode)).c_str(), static_cast<unsigned long long>(fs.frames),
          fs.hz, error, fs.time_p50_ms, fs.time_p99_ms,
          static_cast<unsigned long long>(fs.overwritten),
          static_cast<unsigned long long>(fs.offered),
          static_cast<unsigned long long>(fs.far_maps_dropped));
      if (!fs.params_loaded.empty())
        std::printf("  seed %llu: FAR-OD parameters loaded from %s\n", seed,
                    fs.params_loaded.c_str());
      if (!fs.params_saved.empty())
        std::printf("  seed %llu: FAR-OD parameters saved to %s\n", seed, fs.params_saved.c_str());
      if (!fs.failure.empty())
        std::printf("  seed %llu: FAR-OD FAILED: %s\n", seed, fs.failure.c_str());
    }
    if (r.has_loop && r.loop.supervisor_trips)
      std::printf("  seed %llu: supervisor stopped the drives %llu time(s)\n", seed,
                  static_cast<unsigned long long>(r.loop.supervisor_trips));
  }
}

void write_outputs(const Options& o, const sim::World& world, const std::vector<RunResult>& runs) {
  if (o.out.empty()) return;
  std::filesystem::create_directories(o.out);
  const std::string path = o.out + "/summary.json";
  std::ostringstream js;
  js << "{\"world\": " << json_quoted(o.world) << ", \"mode\": "
     << json_quoted(!runs.empty() && runs[0].has_loop ? o.mode : std::string("route"))
     << ", \"realtime\": " << (o.realtime ? "true" : "false") << ", \"runs\": [";
  std::vector<std::pair<std::string, double>> sum;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const RunResult& r = runs[i];
    js << (i ? ", " : "") << "{\"seed\": " << r.seed
       << ", \"reached_goal\": " << (r.truth.finished ? "true" : "false")
       << ", \"time_s\": " << run_time(r) << ", \"distance_m\": " << r.truth.distance_m
       << ", \"crashes\": " << r.truth.bumps << ", \"bumps\": [";
    for (std::size_t k = 0; k < r.truth.bumped.size(); ++k) {
      const sim::Bump& b = r.truth.bumped[k];
      js << (k ? ", " : "") << "{\"obstacle\": " << json_quoted(b.obstacle)
         << ", \"time_s\": " << b.time_s << ", \"at\": [" << b.at.x << ", " << b.at.y << "]}";
    }
    js << "]"
       << ", \"dead_end_entered\": " << (r.truth.dead_end_entered ? "true" : "false")
       << ", \"frames\": " << r.frames << ", \"frames_dropped\": " << r.truth.frames_dropped
       << ", \"stops_commanded\": " << r.stops_commanded << ", \"loop_hz\": " << r.loop_hz;
    if (r.has_loop) {
      const LoopSummary& L = r.loop;
      js << ", \"latency_ms\": {\"p50\": " << L.latency_p50_ms << ", \"p99\": " << L.latency_p99_ms
         << ", \"max\": " << L.latency_max_ms << "}, \"deadline_misses\": " << L.deadline_misses
         << ", \"stale_camera_stops\": " << L.stale_camera
         << ", \"stale_pose_stops\": " << L.stale_pose
         << ", \"stale_laser_stops\": " << L.stale_laser
         << ", \"supervisor_trips\": " << L.supervisor_trips
         << ", \"loop_sched_policy\": " << json_quoted(L.sched_policy)
         << ", \"loop_heap_allocations\": " << L.heap_allocations << ", \"stage_p99_ms\": {";
      for (std::size_t k = 0; k < L.stage_p99_ms.size(); ++k)
        js << (k ? ", " : "") << json_quoted(L.stage_p99_ms[k].first) << ": "
           << L.stage_p99_ms[k].second;
      js << "}";
    }
    if (r.has_farod) farod_json(js, r.farod);
    js << ", \"end_reason\": " << json_quoted(r.end_reason) << ", \"events\": [";
    for (std::size_t k = 0; k < r.events.size(); ++k)
      js << (k ? ", " : "") << json_quoted(r.events[k]);
    js << "]}";
    const auto f = figures(r);
    if (sum.empty()) sum.assign(f.size(), {"", 0.0});
    for (std::size_t k = 0; k < f.size() && k < sum.size(); ++k) {
      sum[k].first = f[k].first;
      sum[k].second += f[k].second;
    }
    if (!r.has_loop) {
      const std::string map = o.out + "/map_" + std::to_string(r.seed) + ".png";
      if (!cv::imwrite(map, sim::render_overview(world, r.truth.path)))
        throw std::runtime_error(map + ": cannot write");
    } else {
      const std::string ov = o.out + "/overview_" + std::to_string(r.seed) + ".png";
      if (!cv::imwrite(ov, sim::render_overview(world, r.truth.path)))
        throw std::runtime_error(ov + ": cannot write");
    }
  }
  std::vector<std::vector<double>> errors;
  for (const RunResult& r : runs)
    if (r.has_farod) errors.push_back(r.farod.error_rate);
  if (!errors.empty()) {
    const std::string plot = o.out + "/farod_error.png";
    if (!cv::imwrite(plot, farod_error_plot(errors)))
      throw std::runtime_error(plot + ": cannot write");
  }
  const double n = static_cast<double>(runs.size());
  js << "], \"mean\": {";
  for (std::size_t k = 0; k < sum.size(); ++k)
    js << (k ? ", " : "") << json_quoted(sum[k].first) << ": " << sum[k].second / n;
  if (!runs.empty() && runs[0].has_loop) {
    double p50 = 0, p99 = 0, mx = 0;
    for (const RunResult& r : runs) {
      p50 += r.loop.latency_p50_ms;
      p99 += r.loop.latency_p99_ms;
      mx += r.loop.latency_max_ms;
    }
    js << ", \"latency_ms\": {\"p50\": " << p50 / n << ", \"p99\": " << p99 / n
       << ", \"max\": " << mx / n << "}";
  }
  js << "}}\n";
  std::ofstream out(path);
  out << js.str();
  if (!out) throw std::runtime_error(path + ": cannot write");
}

}  // namespace nearfar::firmware
