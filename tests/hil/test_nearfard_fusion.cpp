// Kumar et al.'s scenes in the simulated lab, through the nearfard binary: the laser alone
// drives under the table (it sees only the legs), the fused grid sees the top and goes round.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "nearfard_runner.hpp"

namespace fs = std::filesystem;
using namespace nearfar_hil;

TEST(NearfardFusion, TheLaserAloneHitsTheTable) {
  const fs::path d = temp_dir("laser");
  const Result r = run("--world lab --mode laser --max-time 60 --config " +
                       sanitiser_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_NE(js.find("\"mode\": \"laser\""), std::string::npos) << js;
  EXPECT_GE(json_number(js, "crashes"), 1) << js;
  EXPECT_NE(r.output.find("bumped table"), std::string::npos) << r.output;
}

TEST(NearfardFusion, TheFusedGridGoesRoundTheTableToTheGoalAndDrawsThePanels) {
  const fs::path d = temp_dir("fused");
  const Result r = run("--world lab --mode fused --max-time 90 --config " +
                       sanitiser_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_NE(js.find("\"mode\": \"fused\""), std::string::npos) << js;
  EXPECT_NE(js.find("\"reached_goal\": true"), std::string::npos) << js;
  EXPECT_EQ(json_number(js, "crashes"), 0) << js;
  // The first frames come before the first whole scan (10 Hz): those, and only those, stop.
  EXPECT_LE(json_number(js, "stale_laser_stops"), 3) << js;
  EXPECT_GE(json_number(js, "loop_heap_allocations"), 0) << js;
  const cv::Mat first = cv::imread((d / "fusion_1_000.png").string());
  ASSERT_FALSE(first.empty()) << "no fusion picture in " << d;
  EXPECT_EQ(first.cols, 640);  // four 320 px panels
  EXPECT_GT(first.rows, 640);  // and the legend
}

TEST(NearfardFusion, ALostLaserStopsTheRobot) {
  const fs::path d = temp_dir("laser_lost");
  const Result r =
      run("--world lab --mode fused --max-time 20 --fault laser:disconnect@5 --config " +
          sanitiser_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_GE(json_number(js, "stale_laser_stops"), 1) << js;
  EXPECT_NE(js.find("\"reached_goal\": false"), std::string::npos) << js;
}
