#include "firmware/fast_drive.hpp"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "firmware/control_loop.hpp"
#include "firmware/navigator.hpp"
#include "firmware/operator_side.hpp"
#include "firmware/recorder.hpp"
#include "firmware/rt/threads.hpp"
#include "firmware/supervisor.hpp"
#include "nav/fusion/fusion_panels.hpp"
#include "nav/map/map_export.hpp"

namespace nearfar::firmware {
namespace {
constexpr std::int64_t kMs = 1'000'000;
}

NearMode near_mode_of(const std::string& mode) {
  if (mode == "fused") return NearMode::fused;
  if (mode == "laser") return NearMode::laser;
  return NearMode::vision;
}

NavParams nav_params_for(const RobotConfig& config, const sim::World& world,
                         const hal::DriveLimits& limits, const hal::ScannerMount& laser,
                         NearMode mode) {
  NavParams np = config.nav;
  np.near.mode = mode;
  np.laser_mount = laser;
  np.track_m = limits.track_m;
  np.max_wheel_mps = limits.max_speed_mps;
  // The global map covers the world's terrain.
  const sim::HeightField& tf = world.terrain;
  const double res = np.global_map.resolution_m;
  np.global_map.origin_x = tf.origin_x;
  np.global_map.origin_y = tf.origin_y;
  np.global_map.width = static_cast<int>((tf.nx - 1) * tf.resolution / res) + 1;
  np.global_map.height = static_cast<int>((tf.ny - 1) * tf.resolution / res) + 1;
  return np;
}

RunResult run_fast(sim::SimRobot& robot, const RobotConfig& config, const Options& options,
                   const DeviceOverrides& overrides) {
  hal::RangeScanner& laser = overrides.laser ? *overrides.laser : robot.laser();
  hal::DriveBase& drive = overrides.drive ? *overrides.drive : robot.drive();
  RunResult r;
  r.seed = robot.params().seed;
  r.has_loop = true;
  const sim::World& world = robot.world();
  hal::Clock& clock = robot.clock();
  const NearMode mode = near_mode_of(options.mode);
  Navigator nav(nav_params_for(config, world, drive.limits(), laser.mount(), mode),
                robot.camera().calibration(), world.goal);
  Supervisor sup(drive, config.supervisor_timeout_ns, config.supervisor_clear_ns);
  std::unique_ptr<Recorder> recorder;
  RecorderConfig rc;
  rc.calibration = robot.camera().calibration();
  rc.scanner_mount = laser.mount();
  rc.drive_limits = drive.limits();
  rc.description = "nearfard --mode " + options.mode + ", world " + world.name + ", seed " +
                   std::to_string(r.seed);
  if (!options.record.empty()) {
    rc.dir = options.record + "/seed_" + std::to_string(r.seed);
    recorder = std::make_unique<Recorder>(rc, clock);
    recorder->start();
  }
  OperatorSide ops(options, config,
                   {overrides.drive ? "mixed" : "sim", rc, &clock, overrides.driver_counters});
  for (hal::Device* d : std::initializer_list<hal::Device*>{&robot.camera(), &laser, &drive,
                                                            &robot.pose(), &robot.bumper()})
    if (!d->activate()) r.events.push_back(std::string(d->name()) + ": refused to activate");

  if (recorder && clock.lockstep()) {
    // Lockstep runs faster than real time, faster than a disk takes PNGs: the simulated world
    // waits for the writer (which costs no simulated time) rather than the recorder dropping.
    Recorder* rec = recorder.get();
    robot.add_periodic(5 * kMs, [rec](std::int64_t) {
      while (rec->frames_pending() + 2 >= rec->frame_capacity() && !rec->stats().failed)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    });
  }
  ops.attach(sup);
  std::atomic<bool> done{false};
  std::thread supervisor_thread;
  if (clock.lockstep()) {
    robot.add_periodic(5 * kMs, [&sup](std::int64_t now) { sup.check(now); });
  } else {
    supervisor_thread = start_supervisor_thread(sup, clock, done);
  }
  ControlLoop loop(
      config.loop,
      {robot.camera(), drive, robot.pose(), robot.bumper(), &laser, mode != NearMode::vision},
      clock, nav, sup, recorder.get());
  loop.attach({&ops.link(), &ops.recorder_slot(), Autonomy::autonomous, config.shell.max_jog_ns});
  // The fusion pictures leave the loop through a ring and are drawn and written here, on a
  // SCHED_OTHER thread (a full ring drops a picture, never delays the loop).
  std::thread pictures;
  std::uint64_t pictures_written = 0;
  if (mode != NearMode::vision && !options.out.empty()) {
    std::filesystem::create_directories(options.out);
    pictures = std::thread([&] {
      rt::apply_thread_spec("pictures");
      auto drain = [&] {
        while (nav.pictures().try_pop([&](const FusionSnapshot& s) {
          char name[64];
          std::snprintf(name, sizeof name, "/fusion_%llu_%03llu.png",
                        static_cast<unsigned long long>(r.seed),
                        static_cast<unsigned long long>(pictures_written));
          if (cv::imwrite(options.out + name,
                          fusion_panels(s.scene, s.laser, s.vision, s.fused, 320)))
            ++pictures_written;
        })) {
        }
      };
      while (!done.load()) {
        drain();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      drain();
    });
  }
  if (options.stall_at_s >= 0)
    loop.inject_stall(static_cast<std::int64_t>(options.stall_at_s * 1e9),
                      static_cast<std::int64_t>(options.stall_s * 1e9));
  robot.start();
  rt::Policy policy = rt::Policy::other;
  const std::int64_t t0 = clock.now_ns();
  const auto max_ns = static_cast<std::int64_t>(options.max_time_s * 1e9);
  ops.start();
  ops.status("driving " + world.name + " (hal " + options.hal + ", mode " + options.mode + ")");
  bool held = false;
  std::thread control([&] {
    policy = rt::apply_thread_spec("control");
    loop.run([&] {
      if (ops.should_stop()) return true;
      if (!options.serve) return robot.finished() || clock.now_ns() - t0 > max_ns;
      // Serving: the firmware outlives the course; at the finish it holds and serves on.
      if (robot.finished() && !held) {
        loop.hold("goal reached");
        held = true;
      }
      return false;
    });
  });
  control.join();
  ops.stop();
  r.reboot_requested = ops.reboot_requested();
  done = true;
  if (supervisor_thread.joinable()) supervisor_thread.join();
  if (pictures.joinable()) pictures.join();
  drive.command({0.0, 0.0, clock.now_ns()});
  robot.stop();
  if (recorder) recorder->stop();

  r.truth = robot.truth();
  r.end_reason = r.truth.finished ? "finished" : "time limit";
  if (!r.truth.finished && stop_signalled()) r.end_reason = "stopped by signal";
  if (!r.truth.finished && r.reboot_requested) r.end_reason = "reboot requested";
  const LoopStats& s = loop.stats();
  r.frames = s.cycles;
  r.ticks = s.polls;
  r.stops_commanded = s.stops_commanded;
  const double span = static_cast<double>(s.last_cycle_ns - s.first_cycle_ns) * 1e-9;
  r.loop_hz = span > 0 && s.cycles > 1 ? static_cast<double>(s.cycles - 1) / span : 0.0;
  LoopSummary& L = r.loop;
  L.latency_p50_ms = s.latency.quantile_ms(0.5);
  L.latency_p99_ms = s.latency.quantile_ms(0.99);
  L.latency_max_ms = s.latency.max_ms();
  L.deadline_misses = s.deadline_misses;
  L.stale_camera = s.stale_camera;
  L.stale_pose = s.stale_pose;
  L.stale_laser = s.stale_laser;
  L.supervisor_trips = sup.trips();
  L.cycles = s.cycles;
  L.blocked_cycles = s.blocked;
  L.sched_policy = std::string(rt::policy_name(policy));
  L.heap_allocations =
      s.alloc_counting ? static_cast<std::int64_t>(s.heap_allocations_after_warmup) : -1;
  for (int i = 0; i < kStageCount; ++i)
    L.stage_p99_ms.emplace_back(std::string(kStageNames[i]), s.stage[i].quantile_ms(0.99));
  if (!options.out.empty()) {
    std::filesystem::create_directories(options.out);
    const std::string base = options.out + "/map_" + std::to_string(r.seed);
    write_map_png(nav.global_map(), r.truth.path, base + ".png");
    write_ros_map(nav.global_map(), base);
  }
  return r;
}

}  // namespace nearfar::firmware
