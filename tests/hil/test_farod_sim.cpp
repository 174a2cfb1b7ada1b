// FAR-OD in the firmware, through the nearfard binary in lockstep on course 1: --mode far runs
// the worker and fills the summary's farod block and pictures; --save-params writes the
// classifier's parameters, which --mode far-trained then loads, and refuses to start without.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "nearfard_runner.hpp"

namespace fs = std::filesystem;
using namespace nearfar_hil;

namespace {

// The text of the first run's "farod": {...} object (no nested braces but time_ms's).
std::string farod_block(const std::string& js) {
  const auto at = js.find("\"farod\": {");
  if (at == std::string::npos) return "";
  int depth = 0;
  for (std::size_t i = at + 9; i < js.size(); ++i) {
    if (js[i] == '{') ++depth;
    if (js[i] == '}' && --depth == 0) return js.substr(at, i - at + 1);
  }
  return "";
}

// The entries of the array "key": [...]: NaN for null (in "error_rate", a frame without
// held-out windows).
std::vector<double> numbers(const std::string& block, const std::string& key) {
  std::vector<double> out;
  const std::string head = "\"" + key + "\": [";
  const auto at = block.find(head);
  if (at == std::string::npos) return out;
  const auto end = block.find(']', at);
  std::stringstream s(block.substr(at + head.size(), end - at - head.size()));
  std::string item;
  while (std::getline(s, item, ',')) {
    if (item.find("null") != std::string::npos)
      out.push_back(std::nan(""));
    else
      out.push_back(std::stod(item));
  }
  return out;
}

// The 9 entries of the 3 x 3 array "key": [[a, b, c], [d, e, f], [g, h, i]], row by row.
std::vector<double> matrix(const std::string& block, const std::string& key) {
  std::vector<double> out;
  const std::string head = "\"" + key + "\": [[";
  const auto at = block.find(head);
  if (at == std::string::npos) return out;
  std::string body = block.substr(at + head.size(), block.find("]]", at) - at - head.size());
  std::replace(body.begin(), body.end(), '[', ',');
  std::replace(body.begin(), body.end(), ']', ',');
  std::stringstream s(body);
  std::string item;
  while (std::getline(s, item, ','))
    if (item.find_first_of("0123456789") != std::string::npos) out.push_back(std::stod(item));
  return out;
}

// The sanitiser config, copied elsewhere, with the random-weight test model (no defaults): the
// sanitised build computes it fast enough for many FAR-OD frames in a short run, and these
// tests are about the wiring, not about what the shipped model learns.
fs::path farod_config(const fs::path& dir) {
  const fs::path p = sanitiser_config(dir);
  std::string cfg = slurp(p);
  for (const auto& [key, value] :
       {std::pair<std::string, std::string>{"    model: ",
                                            NEARFAR_SOURCE_DIR "/tests/data/farod/good.onnx"},
        {"    defaults: ", "\"\""}}) {
    const auto at = cfg.find(key);
    if (at == std::string::npos) continue;
    const auto end = cfg.find('\n', at);
    cfg.replace(at, end - at, key + value);
  }
  std::ofstream(p) << cfg;
  return p;
}

}  // namespace

TEST(FarodSim, FarModeFillsTheSummaryAndDrawsThePictures) {
  const fs::path d = temp_dir("farod_far");
  const fs::path params = d / "warmup.yaml";
  const Result r = run("--mode far --max-time 8 --config " + farod_config(d).string() +
                       " --save-params " + params.string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("FAR-OD (far):"), std::string::npos) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_NE(js.find("\"mode\": \"far\""), std::string::npos) << js;
  const std::string f = farod_block(js);
  ASSERT_FALSE(f.empty()) << js;
  EXPECT_GT(json_number(f, "frames"), 0) << f;
  EXPECT_GT(json_number(f, "hz"), 0) << f;
  EXPECT_GT(json_number(f, "p99"), 0) << f;
  EXPECT_GE(json_number(f, "p99"), json_number(f, "p50")) << f;
  // At most one frame per nav.farod.min_period_ms (200 ms) of the 15 Hz camera's.
  EXPECT_LE(json_number(f, "hz"), 5.01) << f;
  const std::vector<double> err = numbers(f, "error_rate");
  const std::vector<double> held = numbers(f, "held_out");
  EXPECT_EQ(err.size(), static_cast<std::size_t>(json_number(f, "frames"))) << f;
  ASSERT_EQ(held.size(), err.size()) << f;
  int finite = 0;
  double wrong = 0, windows = 0;
  for (std::size_t i = 0; i < err.size(); ++i) {
    EXPECT_EQ(std::isnan(err[i]), held[i] == 0) << "frame " << i << ": " << f;
    if (std::isnan(err[i])) continue;  // null: nothing held out that frame
    ++finite;
    EXPECT_TRUE(std::isfinite(err[i]) && err[i] >= 0 && err[i] <= 1) << f;
    if (i >= 10 && i <= 50) {
      wrong += err[i] * held[i];
      windows += held[i];
    }
  }
  EXPECT_GT(finite, 0) << "no frame had held-out windows: " << f;
  // The figure of merit pools frames 10-50's held-out windows.
  EXPECT_EQ(json_number(f, "held_out_10_50"), windows) << f;
  if (windows > 0) {
    EXPECT_NEAR(json_number(f, "error_rate_mean_10_50"), wrong / windows, 1e-6) << f;
  }
  // ... which the confusion of those frames holds, label by prediction: its off-diagonal is
  // the same figure; the whole run's confusion holds every held-out window.
  const std::vector<double> c = matrix(f, "confusion_10_50"), all = matrix(f, "confusion");
  ASSERT_EQ(c.size(), 9u) << f;
  ASSERT_EQ(all.size(), 9u) << f;
  EXPECT_EQ(std::accumulate(c.begin(), c.end(), 0.0), windows) << f;
  EXPECT_EQ(std::accumulate(all.begin(), all.end(), 0.0),
            std::accumulate(held.begin(), held.end(), 0.0))
      << f;
  if (windows > 0) {
    EXPECT_NEAR(1.0 - (c[0] + c[4] + c[8]) / windows, json_number(f, "error_rate_mean_10_50"), 1e-6)
        << f;
  }
  // The loop still never allocates with the worker beside it.
  EXPECT_EQ(json_number(js, "loop_heap_allocations"), 0) << js;
  const cv::Mat first = cv::imread((d / "farod_1_000.png").string());
  ASSERT_FALSE(first.empty()) << "no FAR-OD picture in " << d;
  EXPECT_EQ(first.cols, 3 * 320);  // input, stereo labels, map
  EXPECT_FALSE(cv::imread((d / "farod_error.png").string()).empty());
  EXPECT_TRUE(fs::exists(params)) << r.output;

  // Mode 3 from those parameters.
  const fs::path d3 = temp_dir("farod_trained");
  const Result t = run("--mode far-trained --max-time 3 --farod-params " + params.string() +
                       " --config " + farod_config(d3).string() + " --out " + d3.string());
  ASSERT_EQ(t.exit_code, 0) << t.output;
  EXPECT_NE(t.output.find("FAR-OD parameters loaded from " + params.string()), std::string::npos)
      << t.output;
}

TEST(FarodSim, AReplayWithFarModeMeasuresTheClassifierOnTheRecordedFrames) {
  const fs::path d = temp_dir("farod_replay");
  const std::string cfg = farod_config(d).string();
  Result r = run("--mode far --max-time 4 --config " + cfg + " --record " + (d / "log").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("--hal replay --mode far --log " + (d / "log" / "seed_1").string() + " --config " + cfg);
  // "replay: FAR-OD N frames; held-out error frames 10-50 E% of W windows, whole drive ..."
  // and the confusion of those W windows.
  const auto at = r.output.find("replay: FAR-OD ");
  ASSERT_NE(at, std::string::npos) << r.output;
  EXPECT_GT(std::stoi(r.output.substr(at + 15)), 10) << r.output;
  const auto of = r.output.find("% of ", at);
  ASSERT_NE(of, std::string::npos) << r.output;
  const int windows = std::stoi(r.output.substr(of + 5));
  const auto c = r.output.find("ground/obstacle/blocked: ", at);
  ASSERT_NE(c, std::string::npos) << r.output;
  std::string line = r.output.substr(c + 25, r.output.find('\n', c) - c - 25);
  for (char& ch : line)
    if (!std::isdigit(static_cast<unsigned char>(ch))) ch = ' ';
  std::stringstream in(line);
  int sum = 0, v = 0, n = 0;
  while (in >> v) {
    sum += v;
    ++n;
  }
  EXPECT_EQ(n, 9) << line;
  EXPECT_EQ(sum, windows) << r.output;
}

TEST(FarodSim, FarTrainedRefusesToStartWithoutParameters) {
  const fs::path d = temp_dir("farod_noparams");
  const Result r =
      run("--mode far-trained --max-time 2 --farod-params " + (d / "none.yaml").string() +
          " --config " + farod_config(d).string() + " --out " + d.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("none.yaml"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("far-trained"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "summary.json"));
}
