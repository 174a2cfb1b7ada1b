#pragma once
// What one run did: the referee's truth from the simulator, and the firmware's own counters.
#include <cstdint>
#include <string>
#include <vector>

#include "firmware/farod_worker.hpp"
#include "hal/sim/sim_robot.hpp"

namespace nearfar::firmware {

struct LoopSummary {
  double latency_p50_ms = 0.0, latency_p99_ms = 0.0, latency_max_ms = 0.0;
  std::uint64_t deadline_misses = 0, stale_camera = 0, stale_pose = 0, stale_laser = 0,
                supervisor_trips = 0;
  std::uint64_t cycles = 0, blocked_cycles = 0;
  std::string sched_policy;            // of the control thread: SCHED_FIFO or SCHED_OTHER
  std::int64_t heap_allocations = -1;  // on the loop thread after warm-up; -1 = not counted
  std::vector<std::pair<std::string, double>> stage_p99_ms;
};

struct RunResult {
  std::uint64_t seed = 0;
  sim::Truth truth;
  std::string end_reason;
  std::uint64_t ticks = 0, frames = 0, scans = 0, odometry = 0, poses = 0;
  std::uint64_t stops_commanded = 0;
  double loop_hz = 0.0;
  std::vector<std::string> events;  // "T s DEVICE: health (detail)" on every change
  bool has_loop = false;            // the perception loop ran (--mode fast)
  bool reboot_requested = false;    // the shell's `reboot` ended it (exit code 3)
  LoopSummary loop;
  bool has_farod = false;  // --mode far / far-trained
  FarodSummary farod;
};

}  // namespace nearfar::firmware
