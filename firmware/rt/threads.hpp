#pragma once
// The firmware's threads, from one table (PX4's work-queue table, ArduPilot's scheduler table):
// name, scheduling policy, priority and role. Every thread applies its row at start. Distinct
// SCHED_FIFO priorities, because equal-priority FIFO threads never rotate.
#include <string>
#include <string_view>

namespace nearfar::rt {

enum class Policy { fifo, other, batch, idle };

struct ThreadSpec {
  std::string_view name;
  Policy policy;
  int priority;  // SCHED_FIFO 1..99; ignored otherwise
  int nice;      // SCHED_OTHER/BATCH
  std::string_view role;
};

inline constexpr ThreadSpec kThreadTable[] = {
    {"supervisor", Policy::fifo, 80, 0, "loop heartbeat watch; stops the drives on a stall"},
    {"control", Policy::fifo, 70, 0, "frame -> FAST-OD -> vehicle map -> plan -> wheel command"},
    {"devio", Policy::fifo, 60, 0, "device readers: bytes -> timestamped messages"},
    {"sim", Policy::other, 0, 0, "the simulated world, in --realtime runs"},
    {"recorder", Policy::other, 0, 5, "writes recorded inputs to disk"},
    {"pictures", Policy::other, 0, 10, "draws and writes the fusion pictures"},
    {"shell", Policy::other, 0, 5, "diagnostics shell sessions: serial, pty, Unix socket"},
    {"farod", Policy::idle, 0, 19, "FAR-OD: long-range learning, whatever CPU is left"},
};

const ThreadSpec& thread_spec(std::string_view name);  // throws for a name not in the table

// Applies the row to the calling thread (name, policy, priority). When the kernel refuses
// SCHED_FIFO (no CAP_SYS_NICE, or RT group scheduling without a budget), the thread runs
// SCHED_OTHER and one loud warning says why, once per process. Returns the policy in force.
Policy apply_thread_spec(std::string_view name);
std::string_view policy_name(Policy p);
Policy current_policy();

// mlockall(MCL_CURRENT | MCL_FUTURE) and a prefaulted stack, so that page faults cannot stall
// the loop. Without CAP_IPC_LOCK it warns once, loudly, and carries on. True if locked.
bool lock_memory();

}  // namespace nearfar::rt
