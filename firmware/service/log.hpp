#pragma once
// The process log: one line per event, to a sink (stderr) and into a bounded ring that the shell
// shows ("log tail"). Journal-aware: under systemd, stderr is a stream to journald, which reads
// a "<N>" line prefix as the syslog priority (SyslogLevelPrefix=, on by default) and stamps
// time and process itself; elsewhere lines carry the program and level in clear.
//
//   journal:   "<4>laser: no scan for 200 ms"
//   otherwise: "nearfard: WARNING laser: no scan for 200 ms"
//
// The sink counts as the journal when the stream systemd announced in JOURNAL_STREAM
// ("<st_dev>:<st_ino>" in decimal, systemd.exec(5)) is the sink's own file descriptor
// (fstat), checked once at construction: a stderr redirected elsewhere by a wrapper script
// keeps the clear format even though JOURNAL_STREAM was inherited.
//
// Every text is one line of printable UTF-8, whoever wrote it (the shell logs what operators
// type): CR, LF and TAB become spaces, every other control byte (ESC included), C1 control
// character and byte of invalid UTF-8 becomes '?', and U+2028/U+2029 become spaces. A forged
// "<0>" or a terminal escape sequence therefore cannot reach the journal or a console. Texts are
// cut to kMaxTextBytes at a character boundary, ending in "..." when cut; origins to
// kMaxOriginBytes.
//
// Thread-safe: one mutex around the ring and the sink. The real-time threads (the control loop,
// the supervisor) never call it: they publish counters, and a non-real-time thread logs them.
// A write can block while the sink does (journald's pipe full, a console stopped with ^S), which
// only a non-real-time thread may afford. Bounded memory: ring_lines entries of at most
// kMaxTextBytes + kMaxOriginBytes bytes each.
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace nearfar::firmware::service {

enum class Level { error = 3, warning = 4, notice = 5, info = 6, debug = 7 };  // syslog priorities

// "error", "warning", "notice", "info", "debug".
std::string_view level_name(Level level);
// The inverse of level_name (exact, lower case). False, and `out` untouched, for anything else.
bool parse_level(std::string_view name, Level& out);

struct LogEntry {
  std::int64_t mono_ns;  // CLOCK_MONOTONIC of the host (the process's, not the simulated, clock)
  Level level;
  std::string origin;  // e.g. "shell pty:/dev/pts/3", "loop", "laser"
  std::string text;
};

class Log {
 public:
  static constexpr std::size_t kMaxTextBytes = 300;
  static constexpr std::size_t kMaxOriginBytes = 64;

  // ring_lines >= 1 (else std::invalid_argument); sink nullptr = ring only. The threshold
  // starts at info.
  explicit Log(std::size_t ring_lines = 500, std::FILE* sink = stderr);
  Log(const Log&) = delete;
  Log& operator=(const Log&) = delete;

  // The process-wide instance (ring of 500 lines, to stderr). Never destroyed, so that threads
  // still logging while the process exits do not meet a dead object.
  static Log& process();

  // Entries less severe than the threshold (a larger Level value) are dropped: not stored, not
  // printed, counted in dropped().
  void set_level(Level threshold) { threshold_.store(threshold, std::memory_order_relaxed); }
  Level level() const { return threshold_.load(std::memory_order_relaxed); }
  bool enabled(Level l) const { return static_cast<int>(l) <= static_cast<int>(level()); }

  void write(Level level, std::string_view origin, std::string_view text);
  // printf-style; a text longer than the ring keeps is cut as write() cuts it.
  void writef(Level level, const char* origin, const char* fmt, ...)
      __attribute__((format(printf, 4, 5)));

  // The newest min(n, stored) entries, oldest first (newest last).
  std::vector<LogEntry> tail(std::size_t n) const;
  std::uint64_t written() const { return written_.load(std::memory_order_relaxed); }
  std::uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  // The sink is the journal stream (see above): lines carry "<N>".
  bool journal() const { return journal_; }

  // True if fd is the stream named by JOURNAL_STREAM in the environment.
  static bool is_journal_stream(int fd);

 private:
  std::FILE* sink_;
  bool journal_;
  std::atomic<Level> threshold_{Level::info};
  std::atomic<std::uint64_t> written_{0}, dropped_{0};
  mutable std::mutex mu_;
  std::vector<LogEntry> ring_;  // ring_lines slots, reused
  std::size_t next_ = 0;        // slot of the next entry
  std::size_t stored_ = 0;      // min(entries written, ring size)
  std::string line_;            // the sink line, reused
};

}  // namespace nearfar::firmware::service
