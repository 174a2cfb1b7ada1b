#include "firmware/rt/threads.hpp"

#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "firmware/service/log.hpp"

namespace nearfar::rt {
namespace {

std::atomic<bool> g_fifo_warned{false}, g_lock_warned{false};

// Through the process log: a warning-priority journal entry under systemd, and in the shell's
// `log tail`. Called from threads as they start, before they take on real-time work.
void warn_once(std::atomic<bool>& flag, const std::string& text) {
  if (flag.exchange(true)) return;
  firmware::service::Log::process().write(firmware::service::Level::warning, "rt", text);
}

// What EPERM from sched_setscheduler means on this machine.
std::string fifo_refusal(int err) {
  std::string why = std::strerror(err);
  if (err == EPERM) {
    struct rlimit rl {};
    getrlimit(RLIMIT_RTPRIO, &rl);
    why += rl.rlim_cur == 0 ? " (no CAP_SYS_NICE and RLIMIT_RTPRIO is 0"
                            : " (RLIMIT_RTPRIO allows it, so most likely RT group scheduling gives "
                              "this cgroup no runtime budget: cpu.rt_runtime_us";
    why += ")";
  }
  return why;
}

}  // namespace

const ThreadSpec& thread_spec(std::string_view name) {
  for (const ThreadSpec& s : kThreadTable)
    if (s.name == name) return s;
  throw std::invalid_argument("no thread '" + std::string(name) + "' in the thread table");
}

std::string_view policy_name(Policy p) {
  switch (p) {
    case Policy::fifo:
      return "SCHED_FIFO";
    case Policy::other:
      return "SCHED_OTHER";
    case Policy::batch:
      return "SCHED_BATCH";
    case Policy::idle:
      return "SCHED_IDLE";
  }
  return "?";
}

Policy current_policy() {
  switch (sched_getscheduler(0)) {
    case SCHED_FIFO:
      return Policy::fifo;
    case SCHED_BATCH:
      return Policy::batch;
    case SCHED_IDLE:
      return Policy::idle;
    default:
      return Policy::other;
  }
}

Policy apply_thread_spec(std::string_view name) {
  const ThreadSpec& s = thread_spec(name);
  char comm[16] = {};
  std::snprintf(comm, sizeof comm, "nf-%.*s", static_cast<int>(s.name.size()), s.name.data());
  pthread_setname_np(pthread_self(), comm);
  sched_param sp{};
  int policy = SCHED_OTHER;
  switch (s.policy) {
    case Policy::fifo:
      policy = SCHED_FIFO;
      sp.sched_priority = s.priority;
      break;
    case Policy::batch:
      policy = SCHED_BATCH;
      break;
    case Policy::idle:
      policy = SCHED_IDLE;
      break;
    case Policy::other:
      break;
  }
  const int err = pthread_setschedparam(pthread_self(), policy, &sp);
  if (err != 0 && s.policy == Policy::fifo) {
    warn_once(g_fifo_warned, "cannot run thread '" + std::string(s.name) +
                                 "' as SCHED_FIFO: " + fifo_refusal(err) +
                                 ". Running SCHED_OTHER: the capture-to-command latency is NOT "
                                 "bounded. Grant CAP_SYS_NICE (systemd: LimitRTPRIO, "
                                 "AmbientCapabilities) or run as root.");
  }
  if (s.policy != Policy::fifo && s.nice != 0) setpriority(PRIO_PROCESS, 0, s.nice);
  return current_policy();
}

bool lock_memory() {
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer maps terabytes of shadow memory: locking it would exhaust the machine.
  warn_once(g_lock_warned, "not locking memory in an AddressSanitizer build (dev preset)");
  return false;
#endif
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    warn_once(g_lock_warned, std::string("cannot lock memory (mlockall: ") + std::strerror(errno) +
                                 "): page faults may stall the loop. Grant CAP_IPC_LOCK or "
                                 "LimitMEMLOCK=infinity.");
    return false;
  }
  // What the allocator gets it keeps: no trimming of a heap's top and no mmap for large
  // blocks (each a syscall under the process's memory-map lock, and an mmap'd block is faulted
  // in afresh, under mlockall, every time it is allocated). Every thread's heap grows to its
  // high-water mark at start-up (the FAR-OD worker warms itself: FarOd::warm_up) and is reused
  // from then on. The real-time Linux wiki's recipe for locked processes.
  mallopt(M_TRIM_THRESHOLD, -1);
  mallopt(M_MMAP_MAX, 0);
  // Touch a stack's worth of pages now rather than on the first deep call in the loop.
  volatile unsigned char stack[256 * 1024];
  for (std::size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
  return true;
}

}  // namespace nearfar::rt
