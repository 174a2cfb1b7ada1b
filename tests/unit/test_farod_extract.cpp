// nearfar-tool farod-extract, run as a program on a short log recorded here from the simulated
// robot in front of a box, a bush and a wall: the shard has the trainer's shapes, every class the
// scene holds, frame counts that follow --every, bytes that repeat run to run; a damaged log, a
// directory that is no log and a bad --every are refused with exit 2, naming what is wrong.
// The shipped model (nav/farod/models) loads in the firmware's FeatureNet, and with its default
// parameters tells this scene's (never trained on) ground windows from its obstacle windows.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "firmware/recorder.hpp"
#include "hal/sim/sim_robot.hpp"
#include "hal/sim/world.hpp"
#include "nav/core/yaml.hpp"
#include "nav/farod/feature_net.hpp"

namespace {

namespace fs = std::filesystem;
using namespace nearfar;

const std::string kTool = NEARFAR_BINARY_DIR "/tools/nearfar-tool";
constexpr std::int64_t kMs = 1'000'000;

// Flat grass; a box and a bush at 5-8 m ahead (obstacles on their footlines, and blockers of the
// windows behind them), a wall past the label range.
const char* kWorld = R"(name: extract_test
seed: 5
terrain: {origin: [-5, -15], size: [35, 30], resolution: 0.5, material: grass}
surfaces:
  - {material: dirt, path: [[-5, 0], [30, 0]], width: 2.5}
obstacles:
  - {type: box, at: [6.5, 1.2], size: [0.8, 0.8, 0.9], material: wood}
  - {type: bush, at: [7.5, -1.8], radius: 0.8, height: 1.2, density: 0.5}
  - {type: wall, path: [[14, -6], [14, 6]], height: 1.5}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [25, 0], radius: 2}
)";

struct Dir {
  explicit Dir(const std::string& name)
      : path((fs::temp_directory_path() / ("nearfar_fx_" + name + "_" + std::to_string(::getpid())))
                 .string()) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Dir() { fs::remove_all(path); }
  std::string sub(const std::string& s) const { return path + "/" + s; }
  std::string path;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// One log for the whole file: rendering is the slow part under the sanitizers.
class FarOdExtract : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new Dir("suite");
    std::ofstream(dir_->sub("world.yaml")) << kWorld;
    sim::SimRobotParams p;
    p.seed = 5;
    auto robot = sim::make_sim_robot(sim::load_world(dir_->sub("world.yaml")), p);
    firmware::RecorderConfig rc;
    rc.dir = dir_->sub("log");
    rc.calibration = robot->camera().calibration();
    rc.scanner_mount = robot->laser().mount();
    rc.drive_limits = robot->drive().limits();
    rc.description = "nearfard --mode fast, world extract_test, seed 5";
    rc.frame_slots = 64;  // lockstep outruns the PNG encoder; no drops here
    firmware::Recorder rec(rc, robot->clock());
    rec.start();
    hal::Clock& clock = robot->clock();
    robot->camera().activate();
    robot->pose().activate();
    robot->drive().activate();
    hal::StereoFrame frame;
    robot->camera().prepare(frame);
    hal::PoseEstimate pose;
    const std::int64_t t0 = clock.now_ns();
    for (std::int64_t t = t0 + 20 * kMs; t <= t0 + 1600 * kMs; t += 20 * kMs) {
      clock.sleep_until(t);
      if (robot->camera().read_latest(frame)) {
        rec.record(frame);
        ++frames_;
      }
      if (robot->pose().read_latest(pose)) rec.record(pose);
      robot->drive().command({0.4, 0.4, clock.now_ns()});  // slowly towards the box
    }
    rec.stop();
    ASSERT_EQ(rec.error(), "");
    ASSERT_EQ(rec.stats().dropped_total, 0u);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!fs::exists(kTool)) GTEST_SKIP() << kTool << " is not built (target nearfar-tool)";
  }

  // Runs the tool; returns its exit status, stderr in `err`.
  static int run(const std::string& args, std::string& err) {
    const std::string errfile = dir_->sub("stderr.txt");
    const std::string cmd =
        "'" + kTool + "' farod-extract " + args + " > /dev/null 2> '" + errfile + "'";
    const int status = std::system(cmd.c_str());
    err = slurp(errfile);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  static Dir* dir_;
  static int frames_;
};
Dir* FarOdExtract::dir_ = nullptr;
int FarOdExtract::frames_ = 0;

struct Npy {
  std::vector<long> shape;
  std::string data;
};

// Parses the .npy the README specifies (and nothing else): magic, version 1.0, header, bytes.
Npy read_npy(const std::string& path) {
  const std::string b = slurp(path);
  Npy n;
  EXPECT_GE(b.size(), 10u) << path;
  if (b.size() < 10) return n;
  EXPECT_EQ(b.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8)) << path;
  const std::size_t len = static_cast<unsigned char>(b[8]) | static_cast<unsigned char>(b[9]) << 8;
  EXPECT_EQ((10 + len) % 64, 0u) << path;
  const std::string header = b.substr(10, len);
  EXPECT_NE(header.find("'descr': '|u1'"), std::string::npos) << header;
  EXPECT_NE(header.find("'fortran_order': False"), std::string::npos) << header;
  EXPECT_EQ(header.back(), '\n');
  const std::string shape_text = header.substr(header.find("'shape': (") + 10);
  std::string dims = shape_text.substr(0, shape_text.find(')'));
  std::stringstream ss(dims);
  for (std::string d; std::getline(ss, d, ',');)
    if (d.find_first_not_of(' ') != std::string::npos) n.shape.push_back(std::stol(d));
  n.data = b.substr(10 + len);
  return n;
}

// The integer after "KEY": (no std::regex: GCC 12's <regex> trips -Wmaybe-uninitialized in the
// sanitised -O1 build).
long meta_number(const std::string& meta, const std::string& key) {
  const std::string tag = "\"" + key + "\": ";
  const std::size_t at = meta.find(tag);
  if (at == std::string::npos) {
    ADD_FAILURE() << "no " << key << " in " << meta;
    return -1;
  }
  const std::size_t begin = at + tag.size();
  const std::size_t end = meta.find_first_not_of("-0123456789", begin);
  return std::stol(meta.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
}

TEST_F(FarOdExtract, ShardHasTheTrainersShapesAndEveryClassOfTheScene) {
  std::string err;
  ASSERT_EQ(run(dir_->sub("log") + " " + dir_->sub("shard") + " --every 2", err), 0) << err;
  const Npy w = read_npy(dir_->sub("shard/windows.npy"));
  const Npy l = read_npy(dir_->sub("shard/labels.npy"));
  ASSERT_EQ(w.shape.size(), 4u);
  ASSERT_EQ(l.shape.size(), 1u);
  const long n = l.shape[0];
  EXPECT_EQ(w.shape, (std::vector<long>{n, 11, 20, 3}));
  EXPECT_EQ(static_cast<long>(w.data.size()), n * 11 * 20 * 3);
  ASSERT_EQ(static_cast<long>(l.data.size()), n);
  std::array<long, 4> count{};
  for (const char c : l.data) ++count[std::min<std::size_t>(static_cast<unsigned char>(c), 3)];
  EXPECT_EQ(count[3], 0) << "a label outside 0..2";
  EXPECT_GT(count[0], 0) << "no ground window";
  EXPECT_GT(count[1], 0) << "no obstacle window (box and bush at 5-8 m)";
  // The windows are image content, not zeroed (invalid) bands.
  long zero = 0;
  for (long i = 0; i < n; ++i)
    if (w.data.find_first_not_of('\0', static_cast<std::size_t>(i) * 660) >=
        static_cast<std::size_t>(i + 1) * 660)
      ++zero;
  EXPECT_EQ(zero, 0);

  const std::string meta = slurp(dir_->sub("shard/meta.json"));
  EXPECT_NE(meta.find("\"world\": \"extract_test\""), std::string::npos) << meta;
  EXPECT_EQ(meta_number(meta, "seed"), 5);
  EXPECT_EQ(meta_number(meta, "frames_in_log"), frames_);
  EXPECT_EQ(meta_number(meta, "frames"), (frames_ + 1) / 2);
  EXPECT_EQ(meta_number(meta, "windows"), n);
  EXPECT_EQ(meta_number(meta, "ground"), count[0]);
  EXPECT_EQ(meta_number(meta, "obstacle"), count[1]);
  EXPECT_EQ(meta_number(meta, "blocked"), count[2]);
  EXPECT_NE(meta.find("\"source\": \"" + dir_->sub("log") + "\""), std::string::npos) << meta;
}

TEST_F(FarOdExtract, SameLogGivesTheSameBytesAndEveryThinsTheFrames) {
  std::string err;
  ASSERT_EQ(run(dir_->sub("log") + " " + dir_->sub("a") + " --every 3", err), 0) << err;
  ASSERT_EQ(run(dir_->sub("log") + " " + dir_->sub("b") + " --every 3", err), 0) << err;
  ASSERT_EQ(run(dir_->sub("log") + " " + dir_->sub("c") + " --every 1", err), 0) << err;
  EXPECT_EQ(slurp(dir_->sub("a/windows.npy")), slurp(dir_->sub("b/windows.npy")));
  EXPECT_EQ(slurp(dir_->sub("a/labels.npy")), slurp(dir_->sub("b/labels.npy")));
  const std::string m3 = slurp(dir_->sub("a/meta.json")), m1 = slurp(dir_->sub("c/meta.json"));
  EXPECT_EQ(meta_number(m3, "frames"), (frames_ + 2) / 3);
  EXPECT_EQ(meta_number(m1, "frames"), frames_);
  // Every frame labelled accumulates more evidence, and more frames give more windows.
  EXPECT_GT(meta_number(m1, "windows"), meta_number(m3, "windows"));
}

TEST_F(FarOdExtract, RefusesWhatIsNotAGoodLog) {
  std::string err;
  // Not a log at all.
  fs::create_directories(dir_->sub("empty"));
  EXPECT_EQ(run(dir_->sub("empty") + " " + dir_->sub("o1"), err), 2);
  EXPECT_NE(err.find(dir_->sub("empty")), std::string::npos) << err;
  EXPECT_NE(err.find("not a nearfar log"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_->sub("o1/windows.npy")));

  // A damaged header record.
  fs::copy(dir_->sub("log"), dir_->sub("badhead"), fs::copy_options::recursive);
  {
    std::fstream f(dir_->sub("badhead/records.bin"),
                   std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(20);
    f.put('\x5a');
  }
  EXPECT_EQ(run(dir_->sub("badhead") + " " + dir_->sub("o2"), err), 2);
  EXPECT_NE(err.find(dir_->sub("badhead") + "/records.bin"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_->sub("o2/windows.npy")));

  // An image damaged inside (same length, garbage in its compressed data).
  fs::copy(dir_->sub("log"), dir_->sub("badpng"), fs::copy_options::recursive);
  const std::string png = dir_->sub("badpng/frames/000004_left.png");
  ASSERT_TRUE(fs::exists(png));
  {
    const auto size = static_cast<long>(fs::file_size(png));
    std::fstream f(png, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(size / 2);
    for (int i = 0; i < 64; ++i) f.put(static_cast<char>(i * 37 + 11));
  }
  EXPECT_EQ(run(dir_->sub("badpng") + " " + dir_->sub("o3"), err), 2);
  EXPECT_NE(err.find("000004_left.png"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_->sub("o3/windows.npy")));

  // Bad arguments.
  EXPECT_EQ(run(dir_->sub("log") + " " + dir_->sub("o4") + " --every 0", err), 2);
  EXPECT_NE(err.find("--every"), std::string::npos) << err;
  EXPECT_EQ(run(dir_->sub("log"), err), 2);
  EXPECT_NE(err.find("LOGDIR OUTDIR"), std::string::npos) << err;
}

TEST_F(FarOdExtract, ShippedModelTellsGroundFromObstaclesInAnUnseenScene) {
  const std::string models = NEARFAR_SOURCE_DIR "/nav/farod/models";
  if (!fs::exists(models + "/farod_net.onnx"))
    GTEST_SKIP() << models << "/farod_net.onnx is not there (scripts/farod-model makes it)";
  std::uintmax_t bytes = 0;
  for (const auto& e : fs::directory_iterator(models)) bytes += fs::file_size(e.path());
  EXPECT_LT(bytes, 2'000'000u) << "the model files must stay under 2 MB";

  std::string err;
  ASSERT_EQ(run(dir_->sub("log") + " " + dir_->sub("m") + " --every 1", err), 0) << err;
  const Npy w = read_npy(dir_->sub("m/windows.npy"));
  const Npy l = read_npy(dir_->sub("m/labels.npy"));
  const auto n = static_cast<std::size_t>(l.shape.at(0));
  std::vector<cv::Mat> views;
  for (std::size_t i = 0; i < n; ++i)
    views.emplace_back(11, 20, CV_8UC3, const_cast<char*>(w.data.data() + i * 660));
  FeatureNet net = FeatureNet::from_file(models + "/farod_net.onnx");
  std::vector<float> f(n * kFeatureNetOutputs);
  net.extract(views, f);

  const yaml::Node d = yaml::load_file(models + "/farod_defaults.yaml");
  EXPECT_EQ(d.at("features").as_int(), kFeatureNetOutputs);
  std::array<std::vector<double>, 3> rows;
  const char* names[] = {"ground", "obstacle", "blocked"};
  for (int c = 0; c < 3; ++c) rows[c] = d.at("weights").at(names[c]).as_doubles(241);
  // Ground against obstacle, the distinction the far map is for: per class, the share of its
  // windows whose obstacle logit beats the ground logit the other way round.
  std::array<long, 2> total{}, wrong{};
  for (std::size_t i = 0; i < n; ++i) {
    const int label = static_cast<unsigned char>(l.data[i]);
    if (label > 1) continue;
    double z[2];
    for (int c = 0; c < 2; ++c) {
      z[c] = rows[c][240];
      for (int k = 0; k < 240; ++k) z[c] += rows[c][k] * f[i * 240 + k];
    }
    ++total[label];
    if ((z[1] > z[0]) != (label == 1)) ++wrong[label];
  }
  ASSERT_GT(total[0], 0);
  ASSERT_GT(total[1], 0);
  const double balanced = 0.5 * (double(wrong[0]) / total[0] + double(wrong[1]) / total[1]);
  EXPECT_LT(balanced, 0.3) << "ground " << wrong[0] << "/" << total[0] << " wrong, obstacle "
                           << wrong[1] << "/" << total[1] << " wrong (chance: 0.5)";
}

}  // namespace
