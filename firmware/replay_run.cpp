#include "firmware/replay_run.hpp"

#include <cstdio>

#include "firmware/control_loop.hpp"
#include "firmware/fast_drive.hpp"
#include "firmware/navigator.hpp"
#include "firmware/supervisor.hpp"
#include "hal/replay/replay_robot.hpp"
#include "hal/sim/world.hpp"

namespace nearfar::firmware {

ReplayOutcome replay_log(const Options& options, const RobotConfig& config) {
  const sim::World world = sim::load_world(sim::resolve_world(options.world));
  auto rb = replay::open_replay(options.log, config.sim.compute_quantum_s);
  const NearMode mode = near_mode_of(options.mode);
  Navigator nav(nav_params_for(config, world, rb->drive().limits(), rb->laser().mount(), mode),
                rb->camera().calibration(), world.goal);
  // The replay has no physics to protect, and its clock only moves when the loop sleeps: the
  // supervisor is built for the loop's sake but never checked.
  Supervisor sup(rb->drive(), config.supervisor_timeout_ns, config.supervisor_clear_ns);
  for (hal::Device* d : std::initializer_list<hal::Device*>{
           &rb->camera(), &rb->laser(), &rb->drive(), &rb->pose(), &rb->bumper()})
    d->activate();
  ControlLoop loop(config.loop,
                   {rb->camera(), rb->drive(), rb->pose(), rb->bumper(),
                    mode == NearMode::vision ? nullptr : &rb->laser()},
                   rb->clock(), nav, sup, nullptr);
  loop.run([&] { return rb->finished(); });
  ReplayOutcome o;
  if (const FarodWorker* far = nav.far()) {  // stopped by the loop as it ended
    o.has_farod = true;
    o.farod = far->summary();
  }
  o.truncated = rb->info().truncated;
  o.detail = rb->info().detail;
  const std::vector<hal::WheelCommand> rec = rb->recorded_commands();
  const std::vector<hal::WheelCommand>& now = rb->commanded();
  o.commands = now.size();
  o.recorded = rec.size();
  for (std::size_t i = 0; i < now.size() && i < rec.size(); ++i) {
    if (now[i].left_mps == rec[i].left_mps && now[i].right_mps == rec[i].right_mps &&
        now[i].stamp_ns == rec[i].stamp_ns) {
      ++o.identical;
    } else if (o.first_difference.empty()) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "command %zu: recorded (%.3f s, %.4f, %.4f), replayed (%.3f s, %.4f, %.4f)", i,
                    rec[i].stamp_ns * 1e-9, rec[i].left_mps, rec[i].right_mps,
                    now[i].stamp_ns * 1e-9, now[i].left_mps, now[i].right_mps);
      o.first_difference = buf;
    }
  }
  return o;
}

int replay_main(const Options& options, const RobotConfig& config) {
  const ReplayOutcome o = replay_log(options, config);
  if (o.truncated) std::printf("replay: %s\n", o.detail.c_str());
  std::printf("replay: %zu commands computed, %zu recorded, %zu identical\n", o.commands,
              o.recorded, o.identical);
  if (!o.first_difference.empty())
    std::printf("replay: first difference at %s\n", o.first_difference.c_str());
  if (o.has_farod) {
    const FarodSummary& f = o.farod;
    const FarOdConfusion& c = f.confusion_10_50;
    std::printf(
        "replay: FAR-OD %llu frames; held-out error frames %zu-%zu %.1f%% of %ld windows, whole "
        "drive %.1f%% of %ld\n",
        static_cast<unsigned long long>(f.frames), kFarodErrorFirst, kFarodErrorLast,
        100.0 * pooled_error(c), confusion_total(c), 100.0 * pooled_error(f.confusion),
        confusion_total(f.confusion));
    std::printf("replay: FAR-OD frames %zu-%zu, label as ground/obstacle/blocked: %s\n",
                kFarodErrorFirst, kFarodErrorLast, confusion_text(c).c_str());
  }
  return o.identical == o.recorded && o.commands >= o.recorded ? 0 : 1;
}

}  // namespace nearfar::firmware
