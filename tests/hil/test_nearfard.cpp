// The whole firmware, as a user runs it, on the simulated robot: the nearfard binary.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "nav/core/calibration.hpp"

namespace fs = std::filesystem;

namespace {

struct Result {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

Result run(const std::string& args) {
  const std::string cmd = std::string(NEARFARD_PATH) + " " + args + " 2>&1";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) r.output += buf;
  const int st = pclose(p);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path temp_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("nearfar_hil_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// 160x120 keeps the sanitised build quick; everything else is the shipped configuration.
fs::path small_config(const fs::path& dir) {
  std::string cfg = slurp(fs::path(NEARFAR_SOURCE_DIR) / "firmware/config/nearfar.yaml");
  cfg.replace(cfg.find("width: 320"), 10, "width: 160");
  cfg.replace(cfg.find("height: 240"), 11, "height: 120");
  const fs::path p = dir / "robot.yaml";
  std::ofstream(p) << cfg;
  return p;
}

}  // namespace

TEST(Nearfard, DrivesTheFieldRouteToTheGoal) {
  const fs::path d = temp_dir("field");
  const Result r =
      run("--world field --config " + small_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("finished"), std::string::npos) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_NE(js.find("\"reached_goal\": true"), std::string::npos) << js;
  EXPECT_NE(js.find("\"crashes\": 0"), std::string::npos) << js;
  EXPECT_TRUE(fs::exists(d / "map_1.png"));
}

TEST(Nearfard, DumpWritesFramesDepthCalibrationAndOverview) {
  const fs::path d = temp_dir("dump");
  const Result r = run("--world course1 --dump 3 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d_", i);
    const cv::Mat left = cv::imread((d / "frames" / (std::string(name) + "left.png")).string());
    const cv::Mat depth = cv::imread((d / "frames" / (std::string(name) + "depth_mm.png")).string(),
                                     cv::IMREAD_UNCHANGED);
    ASSERT_EQ(left.cols, 320);
    ASSERT_EQ(depth.type(), CV_16UC1);
    EXPECT_TRUE(fs::exists(d / "frames" / (std::string(name) + "right.png")));
  }
  EXPECT_FALSE(fs::exists(d / "frames" / "000003_left.png"));
  const nearfar::StereoCalibration c = nearfar::read_calibration((d / "calib.yaml").string());
  EXPECT_EQ(c.width, 320);
  EXPECT_NEAR(c.baseline_m, 0.12, 1e-9);
  EXPECT_NEAR(c.camera_pitch_deg, 12.0, 1e-9);
  EXPECT_TRUE(fs::exists(d / "overview.png"));
}

TEST(Nearfard, BadWorldFileNamesFileLineAndKeyAndExits2) {
  const fs::path d = temp_dir("badworld");
  const fs::path w = d / "broken.yaml";
  std::ofstream(w)
      << "name: broken\nterrain:\n  origin: [0, 0]\n  size: [10, 10]\n  resolutoin: 0.5\n";
  const Result r = run("--world " + w.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find(w.string() + ":5: terrain.resolutoin"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("resolution"), std::string::npos) << r.output;  // did you mean
}

TEST(Nearfard, BadOptionsAndConfigAreRefusedWithoutMotion) {
  Result r = run("--runs many");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--runs"), std::string::npos);
  r = run("--fault camera:explode@1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("explode"), std::string::npos) << r.output;
  const fs::path d = temp_dir("badcfg");
  std::ofstream(d / "c.yaml") << "camera:\n  width: 99999\n";
  r = run("--config " + (d / "c.yaml").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("c.yaml:2: camera.width"), std::string::npos) << r.output;
  r = run("--world no_such_world");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("no_such_world"), std::string::npos) << r.output;
}

TEST(Nearfard, DriveFaultStopsTheRobotAndIsReported) {
  const fs::path d = temp_dir("fault");
  std::ofstream(d / "s.txt") << "0.8 0.8 6\n";
  const Result r = run("--world field --config " + small_config(d).string() + " --script " +
                       (d / "s.txt").string() + " --fault drive:fault@2+10 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("drive: fault (drive fault)"), std::string::npos) << r.output;
  // 2 s at up to 0.8 m/s, then a 3 m/s^2 quick stop: well under 2 m.
  const std::string js = slurp(d / "summary.json");
  const auto pos = js.find("\"distance_m\": ");
  ASSERT_NE(pos, std::string::npos);
  EXPECT_LT(std::stod(js.substr(pos + 14)), 1.8) << js;
}
