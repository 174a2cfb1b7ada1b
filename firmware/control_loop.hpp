#pragma once
// The real-time control loop: frame -> FAST-OD -> vehicle map -> plan -> wheel command, with the
// capture-to-command budget enforced (a cycle that would breach it commands a stop and is
// counted), stale inputs stopping the robot, the supervisor's heartbeat, and per-stage
// timestamps. After warm-up it must not allocate: it counts allocations on its own thread.
#include <array>
#include <cstdint>
#include <functional>

#include "firmware/latency_histogram.hpp"
#include "firmware/navigator.hpp"
#include "firmware/operator_link.hpp"
#include "firmware/recorder_slot.hpp"
#include "firmware/supervisor.hpp"
#include "hal/bumper.hpp"
#include "hal/clock.hpp"
#include "hal/drive_base.hpp"
#include "hal/pose_source.hpp"
#include "hal/range_scanner.hpp"
#include "hal/stereo_camera.hpp"

namespace nearfar::firmware {

class Recorder;

struct LoopParams {
  std::int64_t budget_ns = 300'000'000;          // capture -> command
  std::int64_t camera_max_age_ns = 300'000'000;  // no newer frame than this -> stop
  std::int64_t pose_max_age_ns = 500'000'000;
  std::int64_t poll_ns = 5'000'000;  // how often the loop looks for a new frame
  int warmup_cycles = 30;            // allocations before this are start-up
};

struct LoopDevices {
  hal::StereoCamera& camera;
  hal::DriveBase& drive;
  hal::PoseSource& pose;
  hal::Bumper& bumper;
  // The laser. When the navigator's mode needs it (fused, laser: laser_required), a scan older
  // than NearParams::laser_max_age_ns stops the robot like a stale frame does; otherwise the
  // loop only watches it (rates for the shell, the recording).
  hal::RangeScanner* laser = nullptr;
  bool laser_required = true;
};

// The operator's connections (all optional): the shell's link, the swappable recorder, and
// the autonomy state the loop starts in (hold: wait for the operator's goal or resume).
struct LoopLinks {
  OperatorLink* op = nullptr;
  RecorderSlot* recorder = nullptr;
  Autonomy initial = Autonomy::autonomous;
  std::int64_t max_jog_ns = 5'000'000'000;
};

struct LoopStats {
  std::uint64_t polls = 0, cycles = 0;  // cycles = frames processed
  std::uint64_t deadline_misses = 0, stops_commanded = 0;
  std::uint64_t stale_camera = 0, stale_pose = 0, stale_laser = 0, supervisor_stops = 0,
                blocked = 0;
  std::uint64_t operator_commands = 0, estops = 0;
  std::uint64_t heap_allocations_after_warmup = 0;
  bool alloc_counting = false;
  std::int64_t first_cycle_ns = 0, last_cycle_ns = 0;
  LatencyHistogram latency;                         // capture -> command, on the loop's clock
  std::array<LatencyHistogram, kStageCount> stage;  // wall time per stage
};

class ControlLoop {
 public:
  ControlLoop(const LoopParams& params, LoopDevices devices, hal::Clock& clock, Navigator& nav,
              Supervisor& supervisor, Recorder* recorder);
  // Before run(): replaces the fixed recorder by `links.recorder` when given.
  void attach(const LoopLinks& links);
  // From the loop's thread only (the should_stop callback): stop driving and say why (e.g. the
  // goal was reached and the firmware serves on).
  void hold(std::string_view why);
  Autonomy autonomy() const { return autonomy_; }

  // Runs on the calling thread until should_stop() (checked every poll) returns true.
  void run(const std::function<bool()>& should_stop);
  const LoopStats& stats() const { return stats_; }
  // A stall to inject for tests: from `at_ns` the loop computes for `duration_ns` once.
  void inject_stall(std::int64_t at_ns, std::int64_t duration_ns) {
    stall_at_ = at_ns;
    stall_ns_ = duration_ns;
  }

 private:
  void command_stop(std::int64_t now, std::uint64_t& reason);
  void issue(const hal::WheelCommand& cmd);
  void set_autonomy(Autonomy a, std::string_view why);
  void operator_commands(std::int64_t now);
  // The wheels' command in the current autonomy state, or false when it is zero.
  bool operator_command(std::int64_t now, hal::WheelCommand& cmd);
  void publish(std::int64_t now, bool pose_ok, const NavOutput* out);
  void watch_sensors();

  // Inputs are matched to the frame by their stamps (the newest sample taken no later than the
  // frame), not by when the loop happened to read them: the global map is written with the
  // pose at capture time, and a replay reproduces the commands whatever its compute time.
  template <class T, std::size_t N = 64>
  struct History {
    std::array<T, N> items{};
    std::size_t count = 0;
    void push(const T& v) { items[count++ % items.size()] = v; }
    const T* at_or_before(std::int64_t stamp) const {
      const std::size_t n = count < items.size() ? count : items.size();
      for (std::size_t k = 1; k <= n; ++k) {
        const T& v = items[(count - k) % items.size()];
        if (v.stamp_ns <= stamp) return &v;
      }
      return nullptr;
    }
  };

  LoopParams p_;
  LoopDevices dev_;
  hal::Clock& clock_;
  Navigator& nav_;
  Supervisor& sup_;
  Recorder* rec_;  // this poll's recorder (from slot_), or null
  RecorderSlot own_slot_;
  RecorderSlot* slot_ = &own_slot_;
  OperatorLink* op_ = nullptr;
  Autonomy autonomy_ = Autonomy::autonomous;
  std::array<char, 48> autonomy_why_{};
  std::int64_t jog_until_ns_ = 0, max_jog_ns_ = 0;
  hal::WheelCommand jog_{};
  std::uint64_t estops_seen_ = 0;
  double estop_reaction_ms_ = 0;
  bool estop_pending_ = false;
  std::int64_t estop_wall_ns_ = 0;
  hal::WheelCommand last_cmd_{};
  bool last_pose_ok_ = false, last_blocked_ = false;
  shell::MapView map_;  // sampled from the vehicle map at each frame, copied into every view
  std::array<CoarseLatency, kStageCount + 1> coarse_{};
  std::uint64_t allocs_at_warm_ = 0;
  // Sensor rates for the shell: exponential averages of the frame and scan intervals.
  double frame_dt_s_ = 0, scan_dt_s_ = 0, skew_max_ms_ = 0, cycle_wall_ms_ = 0;
  std::int64_t last_cycle_wall_ns_ = 0;
  std::int64_t last_scan_stamp_ = 0, last_view_ns_ = 0;
  std::uint64_t laser_scans_ = 0, seq_gaps_ = 0, last_seq_ = 0;
  LoopStats stats_;
  hal::StereoFrame frame_;
  hal::PoseEstimate pose_;
  hal::WheelOdometry odo_;
  hal::BumperState bumper_;
  History<hal::PoseEstimate> poses_;
  History<hal::BumperState> bumps_;
  hal::RangeScan scan_;
  History<hal::RangeScan, 8> scans_;  // 10 Hz: 0.8 s; a scan is 6 KB
  bool have_frame_ = false;
  std::int64_t stall_at_ = -1, stall_ns_ = 0;
  std::uint64_t trips_handled_ = 0;  // supervisor trips whose quick stop the loop has undone
};

}  // namespace nearfar::firmware
