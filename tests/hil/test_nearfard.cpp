// The whole firmware, as a user runs it, on the simulated robot: the nearfard binary.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "nav/core/calibration.hpp"
#include "nearfard_runner.hpp"

namespace fs = std::filesystem;
using namespace nearfar_hil;

namespace {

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
  // A file where a directory belongs, and the other way round, named as such before any run.
  r = run("--out " + (d / "c.yaml").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--out " + (d / "c.yaml").string() + ": exists and is not a directory"),
            std::string::npos)
      << r.output;
  r = run("--world field --mode route --script " + d.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--script " + d.string() + ": cannot open for reading (Is a directory)"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("distance"), std::string::npos) << r.output;  // no run report
}

TEST(Nearfard, DriveFaultStopsTheRobotAndIsReported) {
  const fs::path d = temp_dir("fault");
  std::ofstream(d / "s.txt") << "0.8 0.8 6\n";
  const Result r =
      run("--world field --mode route --config " + small_config(d).string() + " --script " +
          (d / "s.txt").string() + " --fault drive:fault@2+10 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("drive: fault (drive fault)"), std::string::npos) << r.output;
  // 2 s at up to 0.8 m/s, then a 3 m/s^2 quick stop: well under 2 m.
  const std::string js = slurp(d / "summary.json");
  const auto pos = js.find("\"distance_m\": ");
  ASSERT_NE(pos, std::string::npos);
  EXPECT_LT(std::stod(js.substr(pos + 14)), 1.8) << js;
}

namespace {

// The sanitised build computes several times slower than release: the supervisor's timeout is
// raised for these runs so that it judges stalls, not the sanitiser.
fs::path fast_config(const fs::path& dir) {
  const fs::path p = small_config(dir);
  std::ofstream(p, std::ios::app) << "";
  std::string cfg = slurp(p);
  cfg.replace(cfg.find("supervisor_timeout_ms: 100"), 26, "supervisor_timeout_ms: 600");
  std::ofstream(p) << cfg;
  return p;
}

}  // namespace

TEST(Nearfard, FastModeSeesAndAvoidsTheYardObstaclesAndReachesTheGoal) {
  const fs::path d = temp_dir("fast");
  const Result r = run("--world yard --max-time 60 --config " + fast_config(d).string() +
                       " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_NE(js.find("\"reached_goal\": true"), std::string::npos) << js;
  EXPECT_EQ(json_number(js, "crashes"), 0) << js;
  EXPECT_EQ(json_number(js, "deadline_misses"), 0) << js;
  EXPECT_GT(json_number(js, "p99"), 0) << js;  // latency_ms.p99
  EXPECT_NE(js.find("\"loop_sched_policy\": \"SCHED_"), std::string::npos) << js;
  EXPECT_GE(json_number(js, "loop_heap_allocations"), 0) << js;  // counted
  EXPECT_TRUE(fs::exists(d / "map_1.png"));
  EXPECT_TRUE(fs::exists(d / "map_1.pgm"));
  EXPECT_TRUE(fs::exists(d / "map_1.yaml"));
}

TEST(Nearfard, ReplayOfARecordedRunGivesIdenticalCommands) {
  const fs::path d = temp_dir("replay");
  const std::string cfg = fast_config(d).string();
  Result r = run("--world yard --max-time 6 --config " + cfg + " --record " + (d / "log").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("--hal replay --log " + (d / "log" / "seed_1").string() + " --world yard --config " +
          cfg);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("identical"), std::string::npos) << r.output;
}

TEST(Nearfard, ATruncatedLogReplaysUpToItsLastWholeRecordAndSaysSo) {
  const fs::path d = temp_dir("trunc");
  const std::string cfg = fast_config(d).string();
  Result r = run("--world yard --max-time 4 --config " + cfg + " --record " + (d / "log").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const fs::path rec = d / "log" / "seed_1" / "records.bin";
  fs::resize_file(rec, fs::file_size(rec) * 2 / 3 + 7);  // cut mid-record
  r = run("--hal replay --log " + (d / "log" / "seed_1").string() + " --world yard --config " +
          cfg);
  EXPECT_NE(r.output.find("truncated"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("identical"), std::string::npos) << r.output;
}

TEST(Nearfard, AStalledLoopIsCaughtByTheSupervisor) {
  const fs::path d = temp_dir("stall");
  const Result r = run("--world yard --max-time 8 --stall 3+1.5 --config " +
                       fast_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_EQ(json_number(js, "supervisor_trips"), 1) << js;
  EXPECT_NE(r.output.find("supervisor stopped the drives"), std::string::npos) << r.output;
}
