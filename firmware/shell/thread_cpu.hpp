#pragma once
// The shell's `top`: CPU time per thread of this process, with each thread's scheduling policy
// and priority, from Linux's /proc/self/task/<tid>/stat (proc(5)). On the robot it answers "is
// the loop starved, and by whom": FAR-OD runs SCHED_IDLE and may eat every spare cycle, which is
// fine, while a SCHED_OTHER thread at 100% next to a FIFO loop is not.
//
// Everything comes from the one stat line per thread (name, times, policy, priority), so one
// read gives one consistent snapshot even if the thread exits or its tid is reused between
// reads. Non-real-time: reads /proc and allocates. Never blocks for long (procfs reads do not
// wait on I/O).
#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace nearfar::firmware::shell {

// The fields of one /proc/<pid>/task/<tid>/stat line that `top` uses (proc(5) numbering).
struct ParsedStat {
  int tid = 0;                    // field 1
  std::string name;               // field 2 without its parentheses: the raw comm, up to 15 bytes
  char state = '?';               // field 3
  std::uint64_t utime = 0;        // field 14, clock ticks
  std::uint64_t stime = 0;        // field 15, clock ticks
  std::int64_t priority = 0;      // field 18: -1 - rt_priority for RT policies, else 20 + nice
  std::int64_t nice = 0;          // field 19
  std::uint64_t starttime = 0;    // field 22, clock ticks after boot
  std::uint64_t rt_priority = 0;  // field 40: 1..99 for fifo/rr, 0 otherwise
  std::uint64_t policy = 0;       // field 41: SCHED_* number
};

// Parses one stat line (a trailing newline is allowed). The name may hold spaces and ')' (any
// thread can call itself "a) b"), so it runs from the first '(' to the LAST ')'. False for
// anything else than "<tid> (<name>) <state> <integers...>" with at least 41 fields; `out` is
// then unspecified.
bool parse_stat_line(std::string_view line, ParsedStat& out);

// "fifo", "rr", "other", "batch", "idle", "deadline", or "?" for a SCHED_* number.
std::string_view policy_name(std::uint64_t sched_policy);

struct ThreadSample {
  int tid = 0;
  std::string name;
  std::string policy;  // "fifo", "rr", "other", "batch", "idle" (see policy_name)
  int priority = 0;    // sched_getparam's sched_priority: 1..99 for fifo/rr, 0 otherwise
  int nice = 0;        // what orders "other" and "batch" threads (thread table's nice)
  double cpu_s = 0.0;  // user + system time since the thread started
};

// Every thread of this process, in /proc order (ascending tid). Threads that exit while being
// read are skipped, never an error; an unreadable /proc gives an empty list.
std::vector<ThreadSample> sample_threads();

struct ThreadCpu {
  ThreadSample s;
  double cpu_percent = 0.0;  // of one CPU, over the interval of ThreadTop::update
};

class ThreadTop {
 public:
  // now_ns: a real-time monotonic clock (CLOCK_MONOTONIC, the hal's steady clock), since CPU
  // time is real time; a simulated clock would make the percentages meaningless.
  // The first call gives each thread's average since it started (stat's starttime against
  // /proc/uptime); later calls the share since the previous call, for threads born since then
  // their CPU time over the whole interval. Sorted by cpu_percent descending (then by tid).
  std::vector<ThreadCpu> update(std::int64_t now_ns);

 private:
  struct Prev {
    std::uint64_t starttime;  // tells a reused tid from the thread seen before
    std::uint64_t ticks;
  };
  bool primed_ = false;
  std::int64_t prev_ns_ = 0;
  std::unordered_map<int, Prev> prev_;
};

// A fixed-width table, one header line and one line per thread, every line '\n'-terminated:
//     TID NAME            POLICY   PRIO NICE   CPU%     CPU-S
// Bytes of a name a terminal would interpret (control bytes, non-ASCII) are shown as '?'.
std::string format_top(const std::vector<ThreadCpu>& rows);

}  // namespace nearfar::firmware::shell
