#include "firmware/shell/thread_cpu.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sched.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstdlib>

namespace nearfar::firmware::shell {
namespace {

// The last field parse_stat_line needs (policy); kernels since 2.5.19 have it.
constexpr int kLastField = 41;

// Reads a whole small procfs file into buf (procfs hands a stat line over in one read, but a
// short read is not an error). False if the file is gone (thread exited) or unreadable.
bool read_small_file(const char* path, std::string& buf) {
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  buf.clear();
  char chunk[1024];
  bool ok = true;
  for (;;) {
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n > 0) {
      buf.append(chunk, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    ok = n == 0;  // ESRCH when the thread exits between open and read
    break;
  }
  ::close(fd);
  return ok && !buf.empty();
}

long clock_ticks_per_s() {
  static const long tck = [] {
    const long v = ::sysconf(_SC_CLK_TCK);
    return v > 0 ? v : 100;  // USER_HZ has been 100 on every Linux port
  }();
  return tck;
}

// Seconds since boot, the clock of stat's starttime; < 0 if unreadable. CLOCK_BOOTTIME rather
// than /proc/uptime, which the service's ProcSubset=pid hides.
double uptime_s() {
  timespec ts{};
  if (clock_gettime(CLOCK_BOOTTIME, &ts) != 0) return -1.0;
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

template <class T>
bool parse_int(std::string_view s, T& out) {
  const char* const end = s.data() + s.size();
  const auto [p, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && p == end;
}

bool is_integer_token(std::string_view s) {
  if (!s.empty() && s.front() == '-') s.remove_prefix(1);
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// The parsed lines rather than samples, so that ThreadTop sees starttime.
bool read_threads(std::vector<ParsedStat>& out) {
  out.clear();
  DIR* dir = ::opendir("/proc/self/task");
  if (!dir) return false;
  std::string buf;
  char path[64];
  while (const dirent* e = ::readdir(dir)) {
    int tid = 0;
    if (!parse_int(std::string_view(e->d_name), tid) || tid <= 0) continue;  // ".", ".."
    std::snprintf(path, sizeof path, "/proc/self/task/%d/stat", tid);
    ParsedStat st;
    if (!read_small_file(path, buf) || !parse_stat_line(buf, st)) continue;  // exited meanwhile
    out.push_back(std::move(st));
  }
  ::closedir(dir);
  std::sort(out.begin(), out.end(),
            [](const ParsedStat& a, const ParsedStat& b) { return a.tid < b.tid; });
  return true;
}

ThreadSample to_sample(const ParsedStat& st) {
  ThreadSample s;
  s.tid = st.tid;
  s.name = st.name;
  s.policy = std::string(policy_name(st.policy));
  s.priority = static_cast<int>(st.rt_priority);
  s.nice = static_cast<int>(st.nice);
  s.cpu_s = static_cast<double>(st.utime + st.stime) / static_cast<double>(clock_ticks_per_s());
  return s;
}

std::string printable(std::string_view name) {
  std::string s(name);
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = '?';
  return s;
}

}  // namespace

bool parse_stat_line(std::string_view line, ParsedStat& out) {
  if (!line.empty() && line.back() == '\n') line.remove_suffix(1);
  const std::size_t open = line.find('(');
  const std::size_t close = line.rfind(')');
  if (open == std::string_view::npos || close == std::string_view::npos || close < open)
    return false;
  if (open < 2 || line[open - 1] != ' ') return false;
  if (!parse_int(line.substr(0, open - 1), out.tid) || out.tid <= 0) return false;
  out.name = std::string(line.substr(open + 1, close - open - 1));

  // After the name: " <state> <field 4> ... ", single spaces, as the kernel prints it.
  std::string_view rest = line.substr(close + 1);
  if (rest.size() < 2 || rest[0] != ' ') return false;
  rest.remove_prefix(1);
  int field = 3;
  while (!rest.empty()) {
    const std::size_t sp = rest.find(' ');
    const std::string_view tok = rest.substr(0, sp);
    rest = sp == std::string_view::npos ? std::string_view() : rest.substr(sp + 1);
    if (field == 3) {
      if (tok.size() != 1 || tok[0] < 'A' || tok[0] > 'z') return false;
      out.state = tok[0];
    } else if (!is_integer_token(tok)) {
      return false;
    }
    bool ok = true;
    switch (field) {
      case 14:
        ok = parse_int(tok, out.utime);
        break;
      case 15:
        ok = parse_int(tok, out.stime);
        break;
      case 18:
        ok = parse_int(tok, out.priority);
        break;
      case 19:
        ok = parse_int(tok, out.nice);
        break;
      case 22:
        ok = parse_int(tok, out.starttime);
        break;
      case 40:
        ok = parse_int(tok, out.rt_priority);
        break;
      case 41:
        ok = parse_int(tok, out.policy);
        break;
      default:
        break;
    }
    if (!ok) return false;
    ++field;
  }
  return field > kLastField;
}

std::string_view policy_name(std::uint64_t sched_policy) {
  switch (sched_policy) {
    case SCHED_OTHER:
      return "other";
    case SCHED_FIFO:
      return "fifo";
    case SCHED_RR:
      return "rr";
    case SCHED_BATCH:
      return "batch";
    case SCHED_IDLE:
      return "idle";
    case 6:
      return "deadline";  // SCHED_DEADLINE: glibc's <sched.h> may not define it
    default:
      return "?";
  }
}

std::vector<ThreadSample> sample_threads() {
  std::vector<ParsedStat> stats;
  read_threads(stats);
  std::vector<ThreadSample> out;
  out.reserve(stats.size());
  for (const ParsedStat& st : stats) out.push_back(to_sample(st));
  return out;
}

std::vector<ThreadCpu> ThreadTop::update(std::int64_t now_ns) {
  std::vector<ParsedStat> stats;
  read_threads(stats);
  const double tck = static_cast<double>(clock_ticks_per_s());
  const double interval_s = primed_ ? static_cast<double>(now_ns - prev_ns_) * 1e-9 : 0.0;
  const double up_s = primed_ ? 0.0 : uptime_s();

  std::vector<ThreadCpu> rows;
  rows.reserve(stats.size());
  std::unordered_map<int, Prev> next;
  next.reserve(stats.size());
  for (const ParsedStat& st : stats) {
    const std::uint64_t ticks = st.utime + st.stime;
    next[st.tid] = {st.starttime, ticks};
    double busy_s = 0.0, span_s = 0.0;
    if (primed_) {
      std::uint64_t before = 0;  // a thread born since the last call ran only in the interval
      const auto it = prev_.find(st.tid);
      if (it != prev_.end() && it->second.starttime == st.starttime)
        before = std::min(it->second.ticks, ticks);
      busy_s = static_cast<double>(ticks - before) / tck;
      span_s = interval_s;
    } else if (up_s > 0.0) {
      busy_s = static_cast<double>(ticks) / tck;
      // At least a tick: a thread started this very tick would otherwise divide by ~0.
      span_s = std::max(up_s - static_cast<double>(st.starttime) / tck, 1.0 / tck);
    }
    rows.push_back({to_sample(st), span_s > 0.0 ? 100.0 * busy_s / span_s : 0.0});
  }
  prev_ = std::move(next);
  prev_ns_ = now_ns;
  primed_ = true;

  std::sort(rows.begin(), rows.end(), [](const ThreadCpu& a, const ThreadCpu& b) {
    if (a.cpu_percent != b.cpu_percent) return a.cpu_percent > b.cpu_percent;
    return a.s.tid < b.s.tid;
  });
  return rows;
}

std::string format_top(const std::vector<ThreadCpu>& rows) {
  std::string out;
  char line[128];
  std::snprintf(line, sizeof line, "%7s %-15s %-8s %4s %4s %6s %9s\n", "TID", "NAME", "POLICY",
                "PRIO", "NICE", "CPU%", "CPU-S");
  out += line;
  for (const ThreadCpu& r : rows) {
    // Kept inside the columns: a comm is at most 15 bytes, a tid 7 digits (pid_max <= 2^22),
    // and CPU-S drops its decimals after 11 days of one thread's CPU.
    std::snprintf(line, sizeof line,
                  r.s.cpu_s < 999999.0 ? "%7d %-15.15s %-8.8s %4d %4d %6.1f %9.2f\n"
                                       : "%7d %-15.15s %-8.8s %4d %4d %6.1f %9.0f\n",
                  r.s.tid, printable(r.s.name).c_str(), r.s.policy.c_str(), r.s.priority, r.s.nice,
                  std::clamp(r.cpu_percent, 0.0, 9999.9), std::min(r.s.cpu_s, 99999999.0));
    out += line;
  }
  return out;
}

}  // namespace nearfar::firmware::shell
