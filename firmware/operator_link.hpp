#pragma once
// The operator's window into the loop and the loop's one door for operator commands (the
// diagnostics shell is the operator). Both directions are lock-free handoffs owned by the
// loop's side: the loop publishes an OperatorView every frame (a triple buffer: the shell sees
// the newest, never a queue) and drains OperatorCommands from a single-producer ring at every
// poll. Nothing here can make the loop wait for the shell.
//
// Who may drive: the loop's autonomy state. autonomous: the planner commands the wheels;
// hold: the wheels are commanded to zero (drives enabled); jog: the operator's V, W for a
// bounded time, then hold; estop: the drives are quick-stopped and the loop commands zero until
// an operator clears it (which leaves hold, never autonomous: resuming is a decision of its own).
#include <array>
#include <atomic>
#include <cstdint>
#include <string_view>

#include "firmware/latency_histogram.hpp"
#include "firmware/navigator.hpp"
#include "firmware/shell/map_view.hpp"
#include "hal/device.hpp"
#include "hal/drive_base.hpp"
#include "hal/latest_slot.hpp"
#include "hal/spsc_ring.hpp"

namespace nearfar::firmware {

enum class Autonomy : std::uint8_t { autonomous, hold, jog, estop };
constexpr std::string_view to_string(Autonomy a) {
  switch (a) {
    case Autonomy::autonomous:
      return "autonomous";
    case Autonomy::hold:
      return "hold";
    case Autonomy::jog:
      return "jog";
    case Autonomy::estop:
      return "ESTOP";
  }
  return "?";
}

struct OperatorCommand {
  enum class Kind : std::uint8_t { clear_estop, hold, resume, jog, goal };
  Kind kind = Kind::hold;
  double a = 0.0, b = 0.0;        // jog: v (m/s), w (rad/s); goal: x, y (odometry frame, m)
  std::int64_t duration_ns = 0;   // jog
  std::int64_t requested_ns = 0;  // wall clock when the shell sent it (for the log)
};

// A coarse latency histogram the shell can print: bins below 1, 2, 5, ... 300 ms, and above.
inline constexpr std::array<double, 9> kCoarseEdgesMs = {1, 2, 5, 10, 20, 50, 100, 200, 300};
struct CoarseLatency {
  std::array<std::uint64_t, kCoarseEdgesMs.size() + 1> counts{};
  float p50_ms = 0, p99_ms = 0, max_ms = 0;
  void add(std::int64_t ns) {
    const double ms = static_cast<double>(ns) * 1e-6;
    std::size_t b = 0;
    while (b < kCoarseEdgesMs.size() && ms >= kCoarseEdgesMs[b]) ++b;
    ++counts[b];
  }
  void summarise(const LatencyHistogram& h) {
    p50_ms = static_cast<float>(h.quantile_ms(0.5));
    p99_ms = static_cast<float>(h.quantile_ms(0.99));
    max_ms = static_cast<float>(h.max_ms());
  }
};

struct DeviceView {
  std::array<char, 16> name{};
  hal::DeviceStatus status;
};

// Everything the shell shows about the loop, copied by the loop once per frame (a few kB).
struct OperatorView {
  std::int64_t now_ns = 0;  // the loop's clock
  std::uint64_t frames = 0, polls = 0;
  Autonomy autonomy = Autonomy::hold;
  std::array<char, 48> autonomy_why{};  // why it is in this state ("goal reached", "estop ...")
  NearMode mode = NearMode::vision;
  // Counters (ControlLoop's LoopStats).
  std::uint64_t deadline_misses = 0, stops_commanded = 0, stale_camera = 0, stale_pose = 0,
                stale_laser = 0, supervisor_stops = 0, blocked = 0, operator_commands = 0;
  std::uint64_t heap_allocations_after_warmup = 0;
  bool alloc_counting = false;
  double loop_hz = 0;
  // Per stage, then the whole capture-to-command latency (the last entry).
  std::array<CoarseLatency, kStageCount + 1> latency;
  // Devices: camera, laser, drive, pose, bumper.
  std::array<DeviceView, 5> devices{};
  hal::DriveState drive_state = hal::DriveState::disabled;
  // Sensors as the loop sees them.
  double camera_fps = 0, pair_skew_ms = 0, pair_skew_max_ms = 0;
  std::uint64_t camera_seq_gaps = 0;
  double laser_hz = 0;
  std::uint64_t laser_scans = 0;
  bool laser_in_use = false;
  // Where the robot is and what it does.
  Pose2 pose;
  bool pose_ok = false;
  Vec2 goal;
  hal::WheelCommand command;
  double measured_speed_mps = 0;  // the encoders' mean wheel speed
  bool plan_blocked = false;
  // estop: when the loop saw the request and how long after it the stop command went out.
  std::uint64_t estops = 0;
  double estop_reaction_ms = 0;  // wall time from the shell's request to the loop's stop
  double cycle_wall_ms = 0;      // wall time per loop cycle (frame to frame), averaged
  shell::MapView map;
  FarodView farod;  // navigator.hpp; running false: FAST-OD only
};

// What the loop learns from the operator; the shell's side of the handoffs. Construct before
// the loop; the shell (one thread) is the only producer of commands and the only consumer of
// views.
class OperatorLink {
 public:
  OperatorLink() : commands_(32) {}

  // Shell side.
  bool send(const OperatorCommand& c) {
    return commands_.try_push([&](OperatorCommand& slot) { slot = c; });
  }
  // estop goes around the ring: the drives are quick-stopped at once, from the caller's thread
  // (DriveBase::quick_stop is callable from any thread), and the loop, at its next poll,
  // latches estop and commands zero from then on.
  void estop(std::int64_t wall_ns) {
    estop_wall_ns_.store(wall_ns, std::memory_order_relaxed);
    estop_requests_.fetch_add(1, std::memory_order_acq_rel);
    if (hal::DriveBase* d = drive_.load(std::memory_order_acquire)) d->quick_stop();
  }
  // The newest view; false before the loop's first publish.
  bool fetch() {
    if (view_.fetch()) have_view_ = true;
    return have_view_;
  }
  const OperatorView& view() const { return view_.read_buffer(); }

  // Loop side.
  void attach_drive(hal::DriveBase* drive) { drive_.store(drive, std::memory_order_release); }
  template <class F>
  bool next_command(F&& consume) {
    return commands_.try_pop(consume);
  }
  std::uint64_t estop_requests() const { return estop_requests_.load(std::memory_order_acquire); }
  std::int64_t estop_wall_ns() const { return estop_wall_ns_.load(std::memory_order_relaxed); }
  OperatorView& write_view() { return view_.write_buffer(); }
  void publish() { view_.publish(); }

 private:
  hal::SpscRing<OperatorCommand> commands_;
  hal::LatestSlot<OperatorView> view_;
  bool have_view_ = false;
  std::atomic<hal::DriveBase*> drive_{nullptr};
  std::atomic<std::uint64_t> estop_requests_{0};
  std::atomic<std::int64_t> estop_wall_ns_{0};
};

}  // namespace nearfar::firmware
