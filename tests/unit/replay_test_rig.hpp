#pragma once
// The recorder/replay tests' rig: a lockstep or real-time field robot, and one loop that reads
// every device, records what it read and computes a command from all of it, run unchanged on
// a simulated robot or on a replay.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "firmware/recorder.hpp"
#include "hal/sim/sim_robot.hpp"
#include "hal/sim/world.hpp"

namespace nearfar::replay_test {

namespace fs = std::filesystem;
inline constexpr std::int64_t kMs = 1'000'000;

// A fresh directory per test and process (CTest runs tests in parallel), removed afterwards.
struct TempDir {
  explicit TempDir(const std::string& name)
      : path((fs::temp_directory_path() / ("nearfar_rr_" + name + "_" + std::to_string(::getpid())))
                 .string()) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string sub(const std::string& s) const { return path + "/" + s; }
  std::string path;
};

inline std::unique_ptr<sim::SimRobot> field_robot(bool realtime = false) {
  sim::SimRobotParams p;
  p.camera.width = 160;
  p.camera.height = 120;
  p.seed = 3;
  p.realtime = realtime;
  return sim::make_sim_robot(
      sim::load_world(std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/field.yaml"), p);
}

inline firmware::RecorderConfig config_for(sim::SimRobot& r, const std::string& dir) {
  firmware::RecorderConfig c;
  c.dir = dir;
  c.calibration = r.camera().calibration();
  c.scanner_mount = r.laser().mount();
  c.drive_limits = r.drive().limits();
  c.description = "test: world field, seed 3, 160x120";
  return c;
}

// The devices a loop sees, from a simulated robot or a replay alike.
struct Rig {
  hal::Clock& clock;
  hal::StereoCamera& camera;
  hal::RangeScanner& laser;
  hal::DriveBase& drive;
  hal::PoseSource& pose;
  hal::Bumper& bumper;
};
template <class Robot>
Rig rig_of(Robot& r) {
  return {r.clock(), r.camera(), r.laser(), r.drive(), r.pose(), r.bumper()};
}

struct Trace {
  std::vector<hal::WheelCommand> commands;
  std::vector<std::uint64_t> frames;  // a digest of each pair read
  int scans = 0, odometry = 0, poses = 0, bumps = 0;
  std::int64_t last_recorded_ns = 0;  // clock when the last record() returned
};

inline std::uint64_t digest(const cv::Mat& a, const cv::Mat& b) {
  std::uint64_t h = 1469598103934665603ull;
  for (const cv::Mat* m : {&a, &b})
    for (int y = 0; y < m->rows; ++y) {
      const std::uint8_t* p = m->ptr<std::uint8_t>(y);
      for (std::size_t i = 0; i < m->cols * m->elemSize(); ++i) h = (h ^ p[i]) * 1099511628211ull;
    }
  return h;
}

// The firmware stand-in: reads every device, records what it read, and computes a command
// from all of it, so that any difference in what a replay delivers, or when, shows up.
inline Trace run_loop(Rig d, std::int64_t period_ns, std::int64_t duration_ns,
                      firmware::Recorder* rec) {
  Trace tr;
  for (hal::Device* dev :
       std::initializer_list<hal::Device*>{&d.camera, &d.laser, &d.drive, &d.pose, &d.bumper})
    EXPECT_TRUE(dev->activate()) << dev->name();
  hal::StereoFrame frame;
  d.camera.prepare(frame);
  hal::RangeScan scan;
  hal::WheelOdometry odo;
  hal::PoseEstimate pose;
  hal::BumperState bump;
  double brightness = 0.0, nearest = 30.0;
  const std::int64_t t0 = d.clock.now_ns();
  for (std::int64_t t = t0 + period_ns; t <= t0 + duration_ns; t += period_ns) {
    d.clock.sleep_until(t);
    if (d.camera.read_latest(frame)) {
      if (rec) rec->record(frame);
      tr.frames.push_back(digest(frame.left, frame.right));
      brightness = cv::mean(frame.left)[1] / 255.0;
    }
    if (d.laser.read_latest(scan)) {
      if (rec) rec->record(scan);
      ++tr.scans;
      nearest = 30.0;
      for (int i = 0; i < scan.count; ++i)
        if (std::isfinite(scan.ranges[i])) nearest = std::min<double>(nearest, scan.ranges[i]);
    }
    if (d.drive.read_latest(odo)) {
      if (rec) rec->record(odo);
      ++tr.odometry;
    }
    if (d.pose.read_latest(pose)) {
      if (rec) rec->record(pose);
      ++tr.poses;
    }
    if (d.bumper.read_latest(bump)) {
      if (rec) rec->record(bump);
      ++tr.bumps;
    }
    d.clock.charge(1);  // a deterministic compute time: one quantum in lockstep
    const double yaw = pose.pose.yaw;
    const hal::WheelCommand cmd{0.3 + 0.2 * brightness + 0.01 * nearest - 0.2 * yaw +
                                    0.05 * odo.left_mps - (bump.pressed ? 0.3 : 0.0),
                                0.3 + 0.1 * brightness + 0.02 * nearest + 0.2 * yaw +
                                    0.05 * odo.right_mps + 1e-3 * pose.pose.y,
                                d.clock.now_ns()};
    d.drive.command(cmd);
    if (rec) rec->record(cmd);
    tr.commands.push_back(cmd);
    tr.last_recorded_ns = d.clock.now_ns();
  }
  return tr;
}

inline std::size_t mismatches(const std::vector<hal::WheelCommand>& a,
                              const std::vector<hal::WheelCommand>& b) {
  std::size_t n = a.size() > b.size() ? a.size() - b.size() : b.size() - a.size();
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i)
    if (a[i].left_mps != b[i].left_mps || a[i].right_mps != b[i].right_mps ||
        a[i].stamp_ns != b[i].stamp_ns)
      ++n;
  return n;
}

// Records `seconds` of the lockstep field run into `dir`.
inline Trace record_run(const std::string& dir, double seconds) {
  auto robot = field_robot();
  firmware::RecorderConfig rc = config_for(*robot, dir);
  rc.frame_slots = 64;  // the lockstep sim outruns the PNG encoder: no drops in this test
  firmware::Recorder rec(rc, robot->clock());
  rec.start();
  Trace tr = run_loop(rig_of(*robot), 50 * kMs, static_cast<std::int64_t>(seconds * 1e9), &rec);
  rec.stop();
  EXPECT_EQ(rec.stats().dropped_total, 0u);
  EXPECT_EQ(rec.error(), "");
  return tr;
}

inline std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace nearfar::replay_test
