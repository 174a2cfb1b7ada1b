#include "firmware/linux_run.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <thread>
#include <vector>

#include "drivers/can/can_link.hpp"
#include "drivers/can/socketcan.hpp"
#include "drivers/v4l2/libv4l2_io.hpp"
#include "firmware/control_loop.hpp"
#include "firmware/fast_drive.hpp"
#include "firmware/mixed_devices.hpp"
#include "firmware/navigator.hpp"
#include "firmware/operator_side.hpp"
#include "firmware/rt/threads.hpp"
#include "firmware/service/log.hpp"
#include "firmware/supervisor.hpp"
#include "hal/clock.hpp"
#include "hal/linux/absent_bumper.hpp"
#include "hal/linux/can_drive_base.hpp"
#include "hal/linux/odometry_pose.hpp"
#include "hal/linux/urg_scanner.hpp"
#include "hal/linux/v4l2_camera.hpp"
#include "nav/stereo/camera_info.hpp"

namespace nearfar::firmware {
namespace {

constexpr std::int64_t kMs = 1'000'000;

linux_hal::V4l2CameraParams camera_params(const RobotConfig& config) {
  const CameraDeviceConfig& c = config.devices.camera;
  if (c.calibration.empty())
    throw std::invalid_argument(
        "devices.camera.calibration: required for --hal linux (an OpenCV stereoCalibrate file "
        "or nearfar's calib.yaml)");
  linux_hal::V4l2CameraParams p;
  p.capture.layout = c.right.empty() ? drivers::v4l2::StereoLayout::side_by_side
                                     : drivers::v4l2::StereoLayout::two_devices;
  p.capture.left_path = c.left;
  p.capture.right_path = c.right;
  p.capture.width = c.width;
  p.capture.height = c.height;
  p.capture.fps = c.fps;
  p.capture.max_skew_ns = c.max_skew_ns;
  p.rig = read_stereo_calibration(c.calibration);
  const sim::CameraParams& g = config.sim.camera;
  p.mount.mount_x_m = g.mount_x_m;
  p.mount.camera_height_m = g.height_m;
  p.mount.camera_pitch_deg = g.pitch_deg;
  // The config places the rig's centre; the calibration's frame is the left camera's.
  const double baseline = cv::norm(p.rig.T);
  p.mount.mount_y_m = g.mount_y_m + 0.5 * (baseline > 0 ? baseline : g.baseline_m);
  return p;
}

// The navigator's map: the robot starts at the odometry origin, facing +x.
NavParams linux_nav_params(const RobotConfig& config, const hal::DriveLimits& limits,
                           const hal::ScannerMount& laser, NearMode mode) {
  NavParams np = config.nav;
  np.near.mode = mode;
  np.laser_mount = laser;
  np.track_m = limits.track_m;
  np.max_wheel_mps = limits.max_speed_mps;
  const double half = 0.5 * np.global_map.width * np.global_map.resolution_m;
  np.global_map.origin_x = -half;
  np.global_map.origin_y = -half;
  np.global_map.height = np.global_map.width;
  return np;
}

}  // namespace

int linux_main(const Options& opt, const RobotConfig& config) {
  hal::MonotonicClock clock(true);
  const auto now = [&clock] { return clock.now_ns(); };
  drivers::v4l2::LibV4l2Io v4l2;
  std::unique_ptr<linux_hal::V4l2Camera> camera;
  std::unique_ptr<linux_hal::UrgScanner> laser;
  drivers::can::SocketCan can(now);
  std::unique_ptr<linux_hal::CanDriveBase> drive;
  linux_hal::OdometryPose pose(config.sim.drive.track_m);
  linux_hal::AbsentBumper bumper;
  const NearMode mode = near_mode_of(opt.mode);
  std::unique_ptr<Navigator> nav;
  try {
    camera = std::make_unique<linux_hal::V4l2Camera>(camera_params(config), v4l2, now);
    laser = std::make_unique<linux_hal::UrgScanner>(
        urg_scanner_params(config, config.devices.laser.path), now);
    drive = std::make_unique<linux_hal::CanDriveBase>(can, can_drive_params(config));
    drive->feed_pose(&pose);
    nav =
        std::make_unique<Navigator>(linux_nav_params(config, drive->limits(), laser->mount(), mode),
                                    camera->calibration(), Vec2{opt.goal_x, opt.goal_y});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfard: %s\n", e.what());
    return 2;
  }
  // Bus-off recovery by the controller itself; vcan and adapters without it say so, once.
  drivers::can::CanLink link(config.devices.drive.interface);
  if (const auto r =
          link.set_restart_ms(static_cast<std::uint32_t>(config.devices.drive.restart_ns / kMs));
      !r)
    // Without CAP_NET_ADMIN (the service) this fails, and nearfar-can.service has set it.
    service::Log::process().write(service::Level::info, "can",
                                  r.message + " (continuing; nearfar-can.service sets it)");

  DriverCounters counters;
  RecorderConfig rc;
  rc.calibration = camera->calibration();
  rc.scanner_mount = laser->mount();
  rc.drive_limits = drive->limits();
  rc.description = "nearfard --hal linux --mode " + opt.mode;
  std::unique_ptr<OperatorSide> ops;
  try {
    ops = std::make_unique<OperatorSide>(
        opt, config,
        OperatorSideParams{"linux", rc, &clock, [&counters] { return counters.text(); }});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfard: %s\n", e.what());
    return 2;
  }
  Supervisor sup(*drive, config.supervisor_timeout_ns, config.supervisor_clear_ns);
  ops->attach(sup);
  for (hal::Device* d :
       std::initializer_list<hal::Device*>{camera.get(), laser.get(), drive.get(), &pose, &bumper})
    d->activate();

  std::atomic<bool> done{false};
  std::vector<std::thread> io;
  io.emplace_back([&] {
    rt::apply_thread_spec("devio");
    while (!done.load()) camera->pump(50);
  });
  io.emplace_back([&] {
    rt::apply_thread_spec("devio");
    while (!done.load()) {
      laser->pump(10);
      counters.publish(*laser, clock.now_ns());
    }
  });
  io.emplace_back([&] {
    rt::apply_thread_spec("devio");
    std::int64_t next_open = 0;
    std::string said;
    while (!done.load()) {
      if (!can.is_open() && clock.now_ns() >= next_open) {
        std::string why;
        if (!can.open(config.devices.drive.interface, &why)) {
          if (why != said)
            service::Log::process().write(service::Level::error, "can",
                                          why + " (retrying every second)");
          said = why;
          next_open = clock.now_ns() + 1000 * kMs;
        }
      }
      // The master starts once there is a bus to start it on.
      if (can.is_open()) {
        can.wait(2);
        drive->pump(clock.now_ns());
        counters.publish(*drive, clock.now_ns());
      } else {
        clock.sleep_until(clock.now_ns() + 2 * kMs);
      }
    }
  });
  std::thread supervisor = start_supervisor_thread(sup, clock, done);
  ControlLoop loop(config.loop,
                   {*camera, *drive, pose, bumper, laser.get(), mode != NearMode::vision}, clock,
                   *nav, sup, nullptr);
  // Serving without a goal, the robot holds until the operator gives one (`goal X Y`).
  loop.attach({&ops->link(), &ops->recorder_slot(),
               opt.has_goal ? Autonomy::autonomous : Autonomy::hold, config.shell.max_jog_ns});
  ops->start();
  ops->status(opt.has_goal ? "driving to the goal" : "holding: waiting for a goal");
  bool reached = false;
  std::thread control([&] {
    rt::apply_thread_spec("control");
    Vec2 held_at{1e300, 1e300};
    loop.run([&] {
      if (ops->should_stop()) return true;
      const Pose2& p = nav->last_pose();
      const Vec2 g = nav->goal();
      reached = loop.autonomy() == Autonomy::autonomous &&
                std::hypot(p.x - g.x, p.y - g.y) < opt.goal_radius_m;
      if (!opt.serve) return reached;
      if (reached && (g.x != held_at.x || g.y != held_at.y)) {
        loop.hold("goal reached");
        held_at = g;
      }
      return false;
    });
  });
  control.join();
  ops->stop();
  drive->quick_stop();
  for (int i = 0; i < 50; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  drive->deactivate();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  done = true;
  supervisor.join();
  for (std::thread& t : io) t.join();

  const LoopStats& s = loop.stats();
  std::printf(
      "nearfard --hal linux: %s after %llu cycles; latency p99 %.1f ms, %llu deadline "
      "misses, %llu stale-camera and %llu stale-laser stops, %llu supervisor trips\n",
      reached                   ? "goal reached"
      : ops->reboot_requested() ? "reboot requested"
                                : "stopped by signal",
      static_cast<unsigned long long>(s.cycles), s.latency.quantile_ms(0.99),
      static_cast<unsigned long long>(s.deadline_misses),
      static_cast<unsigned long long>(s.stale_camera),
      static_cast<unsigned long long>(s.stale_laser), static_cast<unsigned long long>(sup.trips()));
  std::printf("  %s\n  %s\n", laser_report(*laser).c_str(), drive_report(*drive).c_str());
  for (hal::Device* d : std::initializer_list<hal::Device*>{camera.get(), laser.get(), drive.get(),
                                                            &pose, &bumper}) {
    const hal::DeviceStatus st = d->status();
    std::printf("  %s: %s (%s), %llu errors\n", std::string(d->name()).c_str(),
                std::string(to_string(st.health)).c_str(), std::string(st.detail_view()).c_str(),
                static_cast<unsigned long long>(st.errors));
  }
  return ops->reboot_requested() ? kRebootExitCode : 0;
}

}  // namespace nearfar::firmware
