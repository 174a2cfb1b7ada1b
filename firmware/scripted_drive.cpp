#include "firmware/scripted_drive.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "nav/core/calibration.hpp"
#include "nav/core/pure_pursuit.hpp"

namespace nearfar::firmware {
namespace {

constexpr double kNs = 1e9;

std::string event(double t, std::string_view dev, const hal::DeviceStatus& s) {
  char buf[192];
  std::snprintf(buf, sizeof buf, "%.2f s %.*s: %.*s%s%.*s%s", t, static_cast<int>(dev.size()),
                dev.data(), static_cast<int>(to_string(s.health).size()),
                to_string(s.health).data(), s.detail[0] ? " (" : "",
                static_cast<int>(s.detail_view().size()), s.detail.data(), s.detail[0] ? ")" : "");
  return buf;
}

}  // namespace

std::vector<ScriptStep> load_script(const std::string& path) {
  require_readable(path, "--script");  // a directory would read as a script of no steps
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read script");
  std::vector<ScriptStep> steps;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    line = line.substr(0, line.find('#'));
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    ScriptStep s;
    std::string extra;
    if (!(ls >> s.left_mps >> s.right_mps >> s.seconds) || (ls >> extra) || !(s.seconds > 0) ||
        !std::isfinite(s.left_mps) || !std::isfinite(s.right_mps))
      throw std::runtime_error(path + ":" + std::to_string(n) +
                               ": expected 'LEFT_MPS RIGHT_MPS SECONDS' with SECONDS > 0");
    steps.push_back(s);
  }
  if (steps.empty()) throw std::runtime_error(path + ": script has no steps");
  return steps;
}

RunResult run_scripted(sim::SimRobot& robot, const RobotConfig& config, const Options& options,
                       const std::vector<ScriptStep>& script) {
  RunResult r;
  r.seed = robot.params().seed;
  hal::Clock& clock = robot.clock();
  std::array<hal::Device*, 5> devices{&robot.camera(), &robot.laser(), &robot.drive(),
                                      &robot.pose(), &robot.bumper()};
  std::array<hal::DeviceStatus, 5> last{};
  for (hal::Device* d : devices) d->activate();
  hal::StereoFrame frame;
  robot.camera().prepare(frame);
  hal::RangeScan scan;
  hal::WheelOdometry odo;
  hal::PoseEstimate pose;
  hal::BumperState bumper;
  bool have_pose = false;
  robot.start();

  const hal::DriveLimits lim = robot.drive().limits();
  const std::vector<Vec2>& route = robot.world().route;
  if (script.empty() && route.size() < 2)
    throw std::runtime_error(robot.world().file + ": world has no route; give --script FILE");
  const auto period = static_cast<std::int64_t>(config.control.period_s * kNs);
  const std::int64_t t0 = clock.now_ns();
  std::int64_t next = t0, next_recover = t0;
  std::size_t segment = 0, step = 0;
  double step_end = script.empty() ? 0.0 : script[0].seconds;
  for (;;) {
    next += period;
    clock.sleep_until(next);
    const std::int64_t now = clock.now_ns();
    const double t = static_cast<double>(now - t0) / kNs;
    if (robot.truth().finished) {
      r.end_reason = "finished";
      break;
    }
    if (t > options.max_time_s) {
      r.end_reason = "time limit";
      break;
    }
    if (options.dump > 0 && robot.truth().frames >= static_cast<std::uint64_t>(options.dump)) {
      r.end_reason = "dumped " + std::to_string(options.dump) + " frames";
      break;
    }
    hal::ComputeScope compute(clock);
    ++r.ticks;
    r.frames += robot.camera().read_latest(frame);
    r.scans += robot.laser().read_latest(scan);
    r.odometry += robot.drive().read_latest(odo);
    if (robot.pose().read_latest(pose)) {
      ++r.poses;
      have_pose = true;
    }
    robot.bumper().read_latest(bumper);
    for (std::size_t i = 0; i < devices.size(); ++i) {
      const hal::DeviceStatus s = devices[i]->status();
      if (s.health != last[i].health || s.detail_view() != last[i].detail_view())
        r.events.push_back(event(t, devices[i]->name(), s));
      last[i] = s;
    }
    // Devices in fault: try to bring them back once a second, as a real driver reopens.
    if (now >= next_recover) {
      next_recover = now + static_cast<std::int64_t>(kNs);
      for (hal::Device* d : devices)
        if (d->status().health == hal::Health::fault && d->recover()) d->activate();
      // A drive whose fault was reset comes back disabled: enable it again.
      if (robot.drive().drive_state() == hal::DriveState::disabled) robot.drive().activate();
    }
    hal::WheelCommand cmd{0.0, 0.0, now};
    const bool pose_ok = have_pose && static_cast<double>(now - pose.stamp_ns) / kNs <=
                                          config.control.pose_max_age_s;
    const bool drive_ok = robot.drive().drive_state() == hal::DriveState::enabled;
    if (!script.empty()) {
      while (step < script.size() && t > step_end) {
        if (++step < script.size()) step_end += script[step].seconds;
      }
      if (step >= script.size()) {
        r.end_reason = "script complete";
        robot.drive().command(cmd);
        break;
      }
      cmd.left_mps = script[step].left_mps;
      cmd.right_mps = script[step].right_mps;
    } else if (pose_ok) {
      const PursuitResult pp = pure_pursuit(route, pose.pose, config.control.lookahead_m, segment);
      segment = pp.segment;
      if (pp.remaining_m < 0.3) {
        r.end_reason = "route complete";
        robot.drive().command(cmd);
        break;
      }
      // Slow down in tight turns and near the end so the pursuit stays on the line.
      double v = config.control.speed_mps / (1.0 + 1.5 * std::fabs(pp.curvature));
      v = std::min(v, 0.5 + pp.remaining_m);
      const double w = v * pp.curvature;
      cmd.left_mps = v - 0.5 * w * lim.track_m;
      cmd.right_mps = v + 0.5 * w * lim.track_m;
      const double peak = std::max(std::fabs(cmd.left_mps), std::fabs(cmd.right_mps));
      if (peak > lim.max_speed_mps) {
        cmd.left_mps *= lim.max_speed_mps / peak;
        cmd.right_mps *= lim.max_speed_mps / peak;
      }
    }
    // Stop on a stale pose (route mode), a pressed bumper or a drive that is not enabled.
    if ((script.empty() && !pose_ok) || bumper.pressed || !drive_ok) {
      cmd.left_mps = cmd.right_mps = 0.0;
      ++r.stops_commanded;
    }
    robot.drive().command(cmd);
  }
  robot.stop();
  r.truth = robot.truth();
  const double elapsed = static_cast<double>(clock.now_ns() - t0) / kNs;
  r.loop_hz = elapsed > 0 ? static_cast<double>(r.ticks) / elapsed : 0.0;
  return r;
}

}  // namespace nearfar::firmware
