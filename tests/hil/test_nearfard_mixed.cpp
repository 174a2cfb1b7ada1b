// --hal mixed: the whole firmware with its real device drivers (the SCIP 2.0 Hokuyo driver on a
// pty, the CiA 402 master on a CAN bus) against the simulator's device emulators, through the
// nearfard binary. The bytes and frames are the real robot's; the faults are the simulator's,
// acted out on the wire (a pty hang-up, an EMCY, a silent node).
#include <gtest/gtest.h>

#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "nearfard_runner.hpp"

namespace fs = std::filesystem;
using namespace nearfar_hil;

namespace {

// The simulated time of the first event line "seed S: T s DEVICE: HEALTH..." at or after
// `after_s`, or -1.
double event_time(const std::string& out, const std::string& device, const std::string& health,
                  double after_s) {
  const std::string key = " s " + device + ": " + health;
  for (std::size_t at = out.find(key); at != std::string::npos; at = out.find(key, at + 1)) {
    std::size_t b = at;
    while (b > 0 && (std::isdigit(static_cast<unsigned char>(out[b - 1])) || out[b - 1] == '.'))
      --b;
    if (b == at || b < 7 || out.compare(b - 2, 2, ": ") != 0) continue;
    const double t = std::stod(out.substr(b, at - b));
    if (t >= after_s) return t;
  }
  return -1.0;
}

}  // namespace

TEST(NearfardMixed, DrivesCourse1ThroughTheRealDriversAsWellAsThePureSimulator) {
  const fs::path d = temp_dir("mixed_course1");
  const std::string common = "--world course1 --mode fused --max-time 250 --config " +
                             sanitiser_config(d).string() + " --out ";
  // The two runs at once: each is single-threaded enough for one core.
  Result sim, mixed;
  std::thread sim_run([&] { sim = run(common + (d / "sim").string()); });
  mixed = run("--hal mixed " + common + (d / "mixed").string());
  sim_run.join();
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  ASSERT_EQ(mixed.exit_code, 0) << mixed.output;
  const std::string js_sim = slurp(d / "sim" / "summary.json");
  const std::string js = slurp(d / "mixed" / "summary.json");
  ASSERT_NE(js_sim.find("\"reached_goal\": true"), std::string::npos) << js_sim;
  EXPECT_NE(js.find("\"reached_goal\": true"), std::string::npos) << js << mixed.output;
  EXPECT_LE(json_number(js, "crashes"), json_number(js_sim, "crashes")) << js;
  // As good as the pure simulator: the drivers add a cycle or two (66.7 ms each) of latency...
  EXPECT_LE(json_number(js, "p99"), json_number(js_sim, "p99") + 2 * 66.7) << js << js_sim;
  // ...and no detour beyond the spread of the simulator's own runs. Lockstep charges measured CPU
  // time, so no two runs drive alike: 16 pairs of these runs took 99-134 s, the 134 s one a pure
  // simulator run that went 81 m where the rest went 63-69 m. A single pair's ratio carries that.
  EXPECT_LE(json_number(js, "time_s"), 1.4 * json_number(js_sim, "time_s")) << js << js_sim;
  EXPECT_EQ(json_number(js, "deadline_misses"), 0) << js;
  // Both devices came up through their drivers and stayed up.
  EXPECT_GE(event_time(mixed.output, "laser", "active", 0), 0) << mixed.output;
  EXPECT_GE(event_time(mixed.output, "drive", "active", 0), 0) << mixed.output;
  EXPECT_LT(event_time(mixed.output, "laser", "fault", 0), 0) << mixed.output;
  EXPECT_LT(event_time(mixed.output, "drive", "fault", 0), 0) << mixed.output;

  // The CAN traffic log is what can-utils reads: log2asc converts every line.
  const fs::path log = d / "mixed" / "can_1.log";
  ASSERT_TRUE(fs::exists(log)) << mixed.output;
  if (!fs::exists("/usr/bin/log2asc")) GTEST_SKIP() << "log2asc (can-utils) is not installed";
  const fs::path asc = d / "can_1.asc";
  const std::string cmd = "log2asc -I '" + log.string() + "' -O '" + asc.string() + "' can0 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(asc);
  std::size_t frames = 0, sync = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.find(" Rx ") != std::string::npos) ++frames;
    if (line.find(" 80 ") != std::string::npos) ++sync;  // the master's SYNC
  }
  std::size_t logged = 0;
  std::ifstream raw(log);
  for (std::string line; std::getline(raw, line);) ++logged;
  EXPECT_GT(logged, 10000u);
  EXPECT_EQ(frames, logged) << "log2asc read every frame of " << log;
  EXPECT_GT(sync, 1000u);
}

TEST(NearfardMixed, AnUnpluggedLaserStopsTheRobotAndIsBackWithin2sOfItsReturn) {
  const fs::path d = temp_dir("mixed_unplug");
  const Result r =
      run("--hal mixed --world lab --mode fused --max-time 16 --fault "
          "laser:disconnect@5+3 --config " +
          sanitiser_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const double lost = event_time(r.output, "laser", "fault", 4.9);
  const double back = event_time(r.output, "laser", "active", 5.0);
  ASSERT_GE(lost, 5.0) << r.output;
  EXPECT_LT(lost, 5.0 + 1.5) << "the hang-up is seen at once, a silence by the scan timeout";
  ASSERT_GE(back, 8.0) << r.output;
  EXPECT_LE(back, 8.0 + 2.0) << r.output;
  EXPECT_NE(r.output.find("1 unplugs"), std::string::npos) << r.output;
  const std::string js = slurp(d / "summary.json");
  EXPECT_GE(json_number(js, "stale_laser_stops"), 1) << "fused mode needs the laser: it stopped";
}

TEST(NearfardMixed, ADriveFaultQuickStopsBothDrivesAndIsReportedWithItsCode) {
  const fs::path d = temp_dir("mixed_drive_fault");
  const Result r =
      run("--hal mixed --world lab --mode fused --max-time 10 --fault "
          "drive:fault@5+1 --config " +
          sanitiser_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const double t = event_time(r.output, "drive", "fault", 4.9);
  ASSERT_GE(t, 5.0) << r.output;
  EXPECT_LT(t, 5.1) << r.output;
  EXPECT_NE(r.output.find("0x2310"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("drive master: fault"), std::string::npos) << r.output;
}

TEST(NearfardMixed, ASilentDriveIsCaughtByItsHeartbeatWithin100ms) {
  const fs::path d = temp_dir("mixed_drive_silent");
  const Result r =
      run("--hal mixed --world lab --mode fused --max-time 10 --fault "
          "drive:disconnect@5+1 --config " +
          sanitiser_config(d).string() + " --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const double t = event_time(r.output, "drive", "fault", 4.9);
  ASSERT_GE(t, 5.0) << r.output;
  EXPECT_LE(t, 5.1) << r.output;
  EXPECT_NE(r.output.find("heartbeat"), std::string::npos) << r.output;
}
