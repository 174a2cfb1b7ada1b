#include "firmware/report.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>

#include "hal/sim/overview.hpp"

namespace nearfar::firmware {
namespace {

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
      continue;
    }
    o += c;
  }
  return o + "\"";
}

double run_time(const RunResult& r) {
  return r.truth.finished ? r.truth.finish_time_s : r.truth.time_s;
}

}  // namespace

void print_report(const Options& o, const std::string& world_file,
                  const std::vector<RunResult>& runs) {
  std::printf("nearfard: world %s (%s), mode %s, %s\n", o.world.c_str(), world_file.c_str(),
              o.mode.c_str(), o.realtime ? "real time" : "lockstep simulated time");
  std::printf("%4s %6s %-8s %8s %10s %7s %8s %7s %7s %6s %7s  %s\n", "run", "seed", "finished",
              "time_s", "distance_m", "crashes", "dead_end", "frames", "dropped", "scans", "stops",
              "ended");
  double t = 0, d = 0, c = 0, f = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const RunResult& r = runs[i];
    std::printf("%4zu %6llu %-8s %8.2f %10.2f %7d %8s %7llu %7llu %6llu %7llu  %s\n", i + 1,
                static_cast<unsigned long long>(r.seed), r.truth.finished ? "yes" : "no",
                run_time(r), r.truth.distance_m, r.truth.bumps,
                r.truth.dead_end_entered ? "yes" : "no", static_cast<unsigned long long>(r.frames),
                static_cast<unsigned long long>(r.truth.frames_dropped),
                static_cast<unsigned long long>(r.scans),
                static_cast<unsigned long long>(r.stops_commanded), r.end_reason.c_str());
    t += run_time(r);
    d += r.truth.distance_m;
    c += r.truth.bumps;
    f += r.truth.finished;
  }
  const double n = static_cast<double>(runs.size());
  std::printf("mean        %7.0f%% %8.2f %10.2f %7.2f\n", 100.0 * f / n, t / n, d / n, c / n);
  for (const RunResult& r : runs) {
    for (const std::string& b : r.truth.bumped)
      std::printf("  seed %llu: bumped %s\n", static_cast<unsigned long long>(r.seed), b.c_str());
    for (const std::string& e : r.events)
      std::printf("  seed %llu: %s\n", static_cast<unsigned long long>(r.seed), e.c_str());
  }
}

void write_outputs(const Options& o, const sim::World& world, const std::vector<RunResult>& runs) {
  if (o.out.empty()) return;
  std::filesystem::create_directories(o.out);
  const std::string path = o.out + "/summary.json";
  std::ofstream js(path);
  if (!js) throw std::runtime_error(path + ": cannot write");
  js << "{\"world\": " << json_string(o.world) << ", \"mode\": " << json_string(o.mode)
     << ", \"realtime\": " << (o.realtime ? "true" : "false") << ", \"runs\": [";
  double t = 0, d = 0, c = 0, de = 0, f = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const RunResult& r = runs[i];
    js << (i ? ", " : "") << "{\"seed\": " << r.seed
       << ", \"reached_goal\": " << (r.truth.finished ? "true" : "false")
       << ", \"time_s\": " << run_time(r) << ", \"distance_m\": " << r.truth.distance_m
       << ", \"crashes\": " << r.truth.bumps
       << ", \"dead_end_entered\": " << (r.truth.dead_end_entered ? "true" : "false")
       << ", \"frames\": " << r.frames << ", \"frames_dropped\": " << r.truth.frames_dropped
       << ", \"scans\": " << r.scans << ", \"stops_commanded\": " << r.stops_commanded
       << ", \"loop_hz\": " << r.loop_hz << ", \"end_reason\": " << json_string(r.end_reason)
       << ", \"events\": [";
    for (std::size_t k = 0; k < r.events.size(); ++k)
      js << (k ? ", " : "") << json_string(r.events[k]);
    js << "]}";
    t += run_time(r);
    d += r.truth.distance_m;
    c += r.truth.bumps;
    de += r.truth.dead_end_entered;
    f += r.truth.finished;
    const std::string map = o.out + "/map_" + std::to_string(r.seed) + ".png";
    if (!cv::imwrite(map, sim::render_overview(world, r.truth.path)))
      throw std::runtime_error(map + ": cannot write");
  }
  const double n = static_cast<double>(runs.size());
  js << "], \"mean\": {\"reached_goal\": " << f / n << ", \"time_s\": " << t / n
     << ", \"distance_m\": " << d / n << ", \"crashes\": " << c / n
     << ", \"dead_end_entered\": " << de / n << "}}\n";
  if (!js) throw std::runtime_error(path + ": write failed");
}

}  // namespace nearfar::firmware
