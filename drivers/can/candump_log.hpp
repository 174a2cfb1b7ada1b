#pragma once
// The candump -L log format, one frame per line, which can-utils reads back (canplayer,
// log2asc, log2long) and which the robot's CAN traffic log uses:
//
//   (1700000000.123456) can0 123#DEADBEEF        standard id: 3 hex digits
//   (1700000000.123456) can0 12345678#0102       extended id: 8 hex digits
//   (1700000000.123456) can0 123#R               remote request, len 0
//   (1700000000.123456) can0 123#R4              remote request, len 4 (can-utils prints a
//                                                 non-zero RTR length as one digit)
//   (1700000000.123456) can0 20000040#0000000000000000   error frame: CAN_ERR_FLAG | class bits
//
// Hex is upper case; the seconds are zero-padded to 10 digits, the fraction is microseconds
// (stamps are truncated to whole microseconds). The stamp is whatever clock the caller logs on.
//
// The parser also takes what can-utils' own parser takes: lower-case hex, '.' between data
// bytes, 'r' for 'R', 1..9 fraction digits, several spaces before the interface (candump pads
// names to a common width), and candump -x's trailing direction letter (T or R), ignored.
// It refuses CAN FD lines (`##`).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/can/can_frame.hpp"

namespace nearfar::drivers::can {

// The longest line format_line() writes, '\n' included (a 15-character interface name, an
// 8-digit id and 8 data bytes).
constexpr std::size_t kMaxLogLine = 64;
constexpr std::uint32_t kLogErrFlag = 0x20000000;  // CAN_ERR_FLAG in an error frame's logged id

// Writes one line, '\n' included, into out. Returns its length; 0 (nothing usable written) when
// out is too small, stamp_ns is negative, iface is empty, longer than 15 characters or holds
// whitespace, or the frame is not a classic CAN frame (len > 8, id out of range, rtr and error
// both set). No heap allocation.
std::size_t format_line(const Frame& frame, std::string_view iface, std::int64_t stamp_ns,
                        std::span<char> out);

struct LogEntry {
  Frame frame;             // frame.stamp_ns == stamp_ns
  std::string_view iface;  // a view into the parsed line
  std::int64_t stamp_ns = 0;
};

struct LogParseError {
  std::size_t offset = 0;  // 0-based character offset into the line where it went wrong
  const char* what = "";   // what was expected or found (static text)
};
// "column 27: expected '#' after a 3-digit (standard) or 8-digit (extended) identifier"
std::string to_string(const LogParseError& e);

// One line, with or without its line ending. nullopt, with *error saying what and where, when
// it is not a candump -L classic CAN line. No heap allocation.
std::optional<LogEntry> parse_line(std::string_view line, LogParseError* error = nullptr);

struct LogWriterStats {
  std::uint64_t lines_appended = 0;  // accepted into the buffer
  std::uint64_t lines_written = 0;   // handed whole to the kernel
  std::uint64_t lines_dropped = 0;   // not accepted: the buffer was full (the file is failing or
                                     // not keeping up)
  std::uint64_t lines_rejected = 0;  // not accepted: not loggable (see format_line)
  std::uint64_t bytes_written = 0;
  std::uint64_t write_calls = 0, short_writes = 0, would_block = 0, interrupted = 0;
  std::uint64_t write_failures = 0;  // write() calls that failed (ENOSPC, EIO, EBADF, ...)
  int last_errno = 0;
};

// Appends candump -L lines to a descriptor through a fixed buffer, for a non-real-time logging
// thread. Every call makes at most one write() (flush() excepted), and only of whole lines from
// the buffer's start, so that with O_APPEND concurrent writers do not split each other's lines.
// A short write keeps the rest for the next call. A line that does not fit in the buffer is
// dropped and counted, never silently lost: appended == written + pending_lines() always, and
// every refused line is in lines_dropped or lines_rejected.
class LogWriter {
 public:
  // fd stays the caller's (not closed here) and must outlive the writer. Throws
  // std::invalid_argument when fd < 0 or capacity < kMaxLogLine.
  explicit LogWriter(int fd, std::size_t capacity = 64 * 1024);
  ~LogWriter();  // one last flush()
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  // Opens (creating, mode 0644) path for O_APPEND writing. -1, with `why` naming the path and
  // the errno text, on failure.
  static int open_append(const std::string& path, std::string* why = nullptr);

  // Formats and buffers one line; writes once the buffer is half full. False when the line was
  // rejected or dropped (counted). No heap allocation.
  bool append(const Frame& frame, std::string_view iface, std::int64_t stamp_ns);
  // A preformatted line; it must end in '\n' and hold no other '\n' (else rejected).
  bool append_line(std::string_view line);
  // Writes until the buffer is empty, the descriptor would block, or a write fails. True when
  // nothing is pending afterwards. No heap allocation.
  bool flush();

  std::size_t pending_bytes() const { return used_; }
  std::uint64_t pending_lines() const { return stats_.lines_appended - stats_.lines_written; }
  const LogWriterStats& stats() const { return stats_; }

 private:
  bool push(std::string_view line);  // at most one write()
  bool write_once();

  int fd_;
  std::vector<char> buf_;
  std::size_t used_ = 0;
  LogWriterStats stats_;
};

}  // namespace nearfar::drivers::can
