#include "firmware/control_loop.hpp"

#include <algorithm>
#include <cmath>

#include "firmware/recorder.hpp"
#include "firmware/rt/alloc_counter.hpp"

namespace nearfar::firmware {
namespace {
constexpr std::int64_t kViewEveryNs = 100'000'000;  // without frames, the view still refreshes

template <std::size_t N>
void copy_text(std::array<char, N>& dst, std::string_view text) {
  const std::size_t n = std::min(text.size(), N - 1);
  std::copy_n(text.data(), n, dst.data());
  dst[n] = '\0';
}

double ema(double avg, double x) {
  return avg == 0 ? x : 0.9 * avg + 0.1 * x;
}
}  // namespace

ControlLoop::ControlLoop(const LoopParams& params, LoopDevices devices, hal::Clock& clock,
                         Navigator& nav, Supervisor& supervisor, Recorder* recorder)
    : p_(params), dev_(devices), clock_(clock), nav_(nav), sup_(supervisor), rec_(nullptr) {
  own_slot_.install(recorder);
  dev_.camera.prepare(frame_);
  set_autonomy(Autonomy::autonomous, "started");
}

void ControlLoop::attach(const LoopLinks& links) {
  op_ = links.op;
  if (links.recorder) {
    links.recorder->install(own_slot_.current() ? own_slot_.current() : links.recorder->current());
    slot_ = links.recorder;
  }
  max_jog_ns_ = links.max_jog_ns;
  set_autonomy(links.initial, links.initial == Autonomy::hold ? "waiting for a goal" : "started");
  if (op_) op_->attach_drive(&dev_.drive);
}

void ControlLoop::set_autonomy(Autonomy a, std::string_view why) {
  autonomy_ = a;
  copy_text(autonomy_why_, why);
}

void ControlLoop::hold(std::string_view why) {
  if (autonomy_ != Autonomy::estop) set_autonomy(Autonomy::hold, why);
}

void ControlLoop::operator_commands(std::int64_t now) {
  if (!op_) return;
  if (const std::uint64_t n = op_->estop_requests(); n > estops_seen_) {
    estops_seen_ = n;
    ++stats_.estops;
    dev_.drive.quick_stop();
    set_autonomy(Autonomy::estop, "estop from the operator");
    // The loop's own stop goes out now, in this poll, not at the next frame, and the shell sees
    // the estop at once. A supervisor trip before it is not the loop's to undo any more.
    issue({0.0, 0.0, now});
    estop_reaction_ms_ = static_cast<double>(hal::wall_ns() - op_->estop_wall_ns()) * 1e-6;
    trips_handled_ = sup_.trips();
    publish(now, last_pose_ok_, nullptr);
  }
  while (op_->next_command([&](const OperatorCommand& c) {
    ++stats_.operator_commands;
    using K = OperatorCommand::Kind;
    if (autonomy_ == Autonomy::estop && c.kind != K::clear_estop) return;  // the shell refuses too
    switch (c.kind) {
      case K::clear_estop:
        if (autonomy_ == Autonomy::estop) {
          dev_.drive.activate();
          trips_handled_ = sup_.trips();
          set_autonomy(Autonomy::hold, "estop cleared");
        }
        break;
      case K::hold:
        set_autonomy(Autonomy::hold, "operator hold");
        break;
      case K::resume:
        set_autonomy(Autonomy::autonomous, "operator resume");
        break;
      case K::goal:
        nav_.set_goal({c.a, c.b});
        set_autonomy(Autonomy::autonomous, "new goal from the operator");
        break;
      case K::jog: {
        const hal::DriveLimits lim = dev_.drive.limits();
        const double half = 0.5 * c.b * lim.track_m;
        const double top = lim.max_speed_mps;
        jog_ = {std::clamp(c.a - half, -top, top), std::clamp(c.a + half, -top, top), now};
        jog_until_ns_ = now + std::min(c.duration_ns, max_jog_ns_);
        set_autonomy(Autonomy::jog, "operator jog");
        break;
      }
    }
  })) {
  }
}

bool ControlLoop::operator_command(std::int64_t now, hal::WheelCommand& cmd) {
  cmd = {0.0, 0.0, now};
  if (autonomy_ == Autonomy::jog) {
    if (now < jog_until_ns_) {
      cmd = jog_;
      cmd.stamp_ns = now;
      return true;
    }
    set_autonomy(Autonomy::hold, "jog ended");
  }
  return false;
}

void ControlLoop::watch_sensors() {
  if (have_frame_) {
    if (stats_.cycles > 0 && last_seq_ != 0 && frame_.seq > last_seq_ + 1)
      seq_gaps_ += frame_.seq - last_seq_ - 1;
    last_seq_ = frame_.seq;
    const double skew =
        static_cast<double>(std::llabs(frame_.left_stamp_ns - frame_.right_stamp_ns)) * 1e-6;
    skew_max_ms_ = std::max(skew_max_ms_, skew);
  }
}

void ControlLoop::publish(std::int64_t now, bool pose_ok, const NavOutput* out) {
  if (!op_) return;
  last_view_ns_ = now;
  OperatorView& v = op_->write_view();
  v.now_ns = now;
  v.frames = stats_.cycles;
  v.polls = stats_.polls;
  v.autonomy = autonomy_;
  v.autonomy_why = autonomy_why_;
  v.mode = nav_.mode();
  v.deadline_misses = stats_.deadline_misses;
  v.stops_commanded = stats_.stops_commanded;
  v.stale_camera = stats_.stale_camera;
  v.stale_pose = stats_.stale_pose;
  v.stale_laser = stats_.stale_laser;
  v.supervisor_stops = stats_.supervisor_stops;
  v.blocked = stats_.blocked;
  v.operator_commands = stats_.operator_commands;
  v.alloc_counting = stats_.alloc_counting;
  v.heap_allocations_after_warmup = stats_.cycles >= static_cast<std::uint64_t>(p_.warmup_cycles)
                                        ? rt::watched_allocations() - allocs_at_warm_
                                        : 0;
  const double span = static_cast<double>(stats_.last_cycle_ns - stats_.first_cycle_ns) * 1e-9;
  v.loop_hz = span > 0 && stats_.cycles > 1 ? static_cast<double>(stats_.cycles - 1) / span : 0.0;
  v.latency = coarse_;
  const hal::Device* devs[] = {&dev_.camera, dev_.laser, &dev_.drive, &dev_.pose, &dev_.bumper};
  for (std::size_t i = 0; i < v.devices.size(); ++i) {
    if (!devs[i]) {
      copy_text(v.devices[i].name, "laser");
      v.devices[i].status = {};
      v.devices[i].status.set_detail("none on this robot");
      continue;
    }
    copy_text(v.devices[i].name, devs[i]->name());
    v.devices[i].status = devs[i]->status();
  }
  v.drive_state = dev_.drive.drive_state();
  v.camera_fps = frame_dt_s_ > 0 ? 1.0 / frame_dt_s_ : 0.0;
  v.pair_skew_ms =
      have_frame_
          ? static_cast<double>(std::llabs(frame_.left_stamp_ns - frame_.right_stamp_ns)) * 1e-6
          : 0.0;
  v.pair_skew_max_ms = skew_max_ms_;
  v.camera_seq_gaps = seq_gaps_;
  v.laser_hz = scan_dt_s_ > 0 ? 1.0 / scan_dt_s_ : 0.0;
  v.laser_scans = laser_scans_;
  v.laser_in_use = dev_.laser && dev_.laser_required;
  v.pose = nav_.last_pose();
  v.pose_ok = out ? pose_ok : last_pose_ok_;
  v.goal = nav_.goal();
  v.command = last_cmd_;
  v.measured_speed_mps = 0.5 * (odo_.left_mps + odo_.right_mps);
  v.cycle_wall_ms = cycle_wall_ms_;
  v.estops = stats_.estops;
  v.estop_reaction_ms = estop_reaction_ms_;
  if (out) {
    last_blocked_ = out->blocked;
    shell::sample_vehicle_map(nav_.vehicle_map(), 0.5, map_);
    map_.has_choice = !out->decision.blocked;
    map_.chosen_yaw_rad = static_cast<float>(out->decision.heading_rad);
    map_.speed_mps = static_cast<float>(out->decision.speed_mps);
    map_.stamp_ns = frame_.left_stamp_ns;
  }
  v.plan_blocked = last_blocked_;
  v.map = map_;
  nav_.far_view(v.farod);
  op_->publish();
}

void ControlLoop::issue(const hal::WheelCommand& cmd) {
  last_cmd_ = cmd;
  dev_.drive.command(cmd);
  if (rec_) rec_->record(cmd);
}

void ControlLoop::command_stop(std::int64_t now, std::uint64_t& reason) {
  ++reason;
  ++stats_.stops_commanded;
  issue({0.0, 0.0, now});
}

void ControlLoop::run(const std::function<bool()>& should_stop) {
  stats_.alloc_counting = rt::alloc_counting_available();
  allocs_at_warm_ = rt::watched_allocations();
  rt::watch_this_thread(true);
  // FAR-OD's worker (if any) lives as long as the loop; its start allocates (a thread).
  rt::watch_this_thread(false);
  nav_.start_far(clock_.lockstep());
  rt::watch_this_thread(true);
  std::int64_t next = clock_.now_ns();
  bool stopped_for_stale = false;
  const bool laser_required = dev_.laser && dev_.laser_required;
  while (!should_stop()) {
    next += p_.poll_ns;
    // Sleeping is not the loop's work: in lockstep the simulated world advances inside these
    // calls, on this thread, and what it allocates is the world's, not the firmware's.
    rt::watch_this_thread(false);
    clock_.sleep_until(next);
    rt::watch_this_thread(true);
    std::int64_t now = clock_.now_ns();
    sup_.heartbeat(now);
    ++stats_.polls;
    // The newest FAR-OD map that is visible now (lockstep: after its compute time; this may
    // wait for the worker, which costs no simulated time: farod_worker.hpp).
    nav_.far_sync(now);
    rec_ = slot_->begin_poll();
    operator_commands(now);
    // Drives that the supervisor quick-stopped come back once it has cleared; a quick stop
    // from anyone else (an operator's estop) is not the loop's to undo.
    // (An estop that arrived since operator_commands() looked counts as one.)
    if (!sup_.tripped() && sup_.trips() > trips_handled_ &&
        dev_.drive.drive_state() == hal::DriveState::quick_stop && autonomy_ != Autonomy::estop &&
        !(op_ && op_->estop_requests() > estops_seen_)) {
      dev_.drive.activate();
      trips_handled_ = sup_.trips();
    }
    if (dev_.pose.read_latest(pose_)) {
      poses_.push(pose_);
      if (rec_) rec_->record(pose_);
    }
    if (dev_.drive.read_latest(odo_) && rec_) rec_->record(odo_);
    if (dev_.bumper.read_latest(bumper_)) {
      bumps_.push(bumper_);
      if (rec_) rec_->record(bumper_);
    }
    if (dev_.laser && dev_.laser->read_latest(scan_)) {
      scans_.push(scan_);
      if (rec_) rec_->record(scan_);
      if (last_scan_stamp_ != 0)
        scan_dt_s_ = ema(scan_dt_s_, static_cast<double>(scan_.stamp_ns - last_scan_stamp_) * 1e-9);
      last_scan_stamp_ = scan_.stamp_ns;
      ++laser_scans_;
    }
    const std::int64_t previous_frame = have_frame_ ? frame_.left_stamp_ns : 0;
    const bool fresh = dev_.camera.read_latest(frame_);
    if (!fresh) {
      // No new frame: the drives hold the last command, unless the camera has gone quiet.
      if (now - previous_frame > p_.camera_max_age_ns) {
        if (!stopped_for_stale) command_stop(now, stats_.stale_camera);
        stopped_for_stale = true;
      }
      if (now - last_view_ns_ >= kViewEveryNs) publish(now, false, nullptr);
      slot_->end_poll();
      continue;
    }
    stopped_for_stale = false;
    if (previous_frame != 0)
      frame_dt_s_ =
          ema(frame_dt_s_, static_cast<double>(frame_.left_stamp_ns - previous_frame) * 1e-9);
    have_frame_ = true;
    watch_sensors();
    if (rec_) rec_->record(frame_);
    // Compute is charged as the thread's CPU time in lockstep (see hal::thread_cpu_ns).
    const bool lockstep = clock_.lockstep();
    const std::int64_t w0 = hal::wall_ns(), c0 = lockstep ? hal::thread_cpu_ns() : 0;
    if (stall_at_ >= 0 && now >= stall_at_) {
      // Injected stall (tests): the loop is stuck in a computation, on whatever clock runs.
      const std::int64_t until = w0 + stall_ns_;
      stall_at_ = -1;
      rt::watch_this_thread(false);
      clock_.charge(stall_ns_);
      rt::watch_this_thread(true);
      while (!clock_.lockstep() && hal::wall_ns() < until) {
      }
    }
    std::array<std::int64_t, kStageCount> stage{};
    const std::int64_t capture = frame_.left_stamp_ns;
    const hal::PoseEstimate* pose = poses_.at_or_before(capture);
    const hal::BumperState* bump = bumps_.at_or_before(capture);
    const bool pose_ok = pose && capture - pose->stamp_ns <= p_.pose_max_age_ns;
    static const hal::PoseEstimate kNoPose{};
    static const hal::BumperState kNoBump{};
    const hal::RangeScan* scan = laser_required ? scans_.at_or_before(capture) : nullptr;
    const bool laser_ok =
        !laser_required || (scan && capture - scan->stamp_ns <= nav_.laser_max_age_ns());
    const NavOutput out = nav_.step(frame_, pose ? *pose : kNoPose, pose_ok, bump ? *bump : kNoBump,
                                    laser_ok ? scan : nullptr, stage);
    // The world moves on while we compute: the command lands only after it (lockstep too).
    rt::watch_this_thread(false);
    clock_.charge(lockstep ? hal::thread_cpu_ns() - c0 : hal::wall_ns() - w0);
    rt::watch_this_thread(true);
    now = clock_.now_ns();
    nav_.far_handoff(now);
    const std::int64_t latency = now - frame_.left_stamp_ns;
    stats_.latency.add(latency);
    coarse_[kStageCount].add(latency);
    for (int s = 0; s < kStageCount; ++s) {
      stats_.stage[s].add(stage[s]);
      coarse_[static_cast<std::size_t>(s)].add(stage[s]);
    }
    if (stats_.cycles % 20 == 0) {
      for (int s = 0; s < kStageCount; ++s)
        coarse_[static_cast<std::size_t>(s)].summarise(stats_.stage[s]);
      coarse_[kStageCount].summarise(stats_.latency);
    }
    if (last_cycle_wall_ns_ != 0)
      cycle_wall_ms_ = ema(cycle_wall_ms_, static_cast<double>(w0 - last_cycle_wall_ns_) * 1e-6);
    last_cycle_wall_ns_ = w0;
    if (stats_.cycles == 0) stats_.first_cycle_ns = now;
    stats_.last_cycle_ns = now;
    if (++stats_.cycles == static_cast<std::uint64_t>(p_.warmup_cycles)) {
      allocs_at_warm_ = rt::watched_allocations();
      rt::trap_on_next_allocation();
    }
    if (latency > p_.budget_ns) {
      command_stop(now, stats_.deadline_misses);
    } else if (!pose_ok) {
      command_stop(now, stats_.stale_pose);
    } else if (!laser_ok || !out.laser_ok) {
      command_stop(now, stats_.stale_laser);
    } else if (sup_.tripped()) {
      command_stop(now, stats_.supervisor_stops);
    } else if (autonomy_ == Autonomy::autonomous) {
      hal::WheelCommand cmd = out.command;
      cmd.stamp_ns = now;
      if (out.blocked) ++stats_.blocked;
      issue(cmd);
    } else {
      hal::WheelCommand cmd;
      operator_command(now, cmd);
      issue(cmd);
    }
    publish(now, pose_ok, &out);
    last_pose_ok_ = pose_ok;
    slot_->end_poll();
  }
  rec_ = nullptr;
  rt::watch_this_thread(false);
  nav_.stop_far();
  if (stats_.cycles >= static_cast<std::uint64_t>(p_.warmup_cycles))
    stats_.heap_allocations_after_warmup = rt::watched_allocations() - allocs_at_warm_;
}

}  // namespace nearfar::firmware
