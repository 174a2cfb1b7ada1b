#include "drivers/can/candump_log.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace nearfar::drivers::can {
namespace {

constexpr std::size_t kMaxIfname = 15;  // IFNAMSIZ - 1
constexpr std::uint32_t kSffMask = 0x7FF, kEffMask = 0x1FFFFFFF;
constexpr char kHex[] = "0123456789ABCDEF";

bool is_space(char c) {
  return c == ' ' || c == '\t';
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// Appends to a caller-sized buffer; format_line() checks the worst case up front.
struct Out {
  char* p;
  void put(char c) { *p++ = c; }
  void hex(std::uint32_t v, int digits) {
    for (int i = digits - 1; i >= 0; --i) put(kHex[(v >> (4 * i)) & 0xF]);
  }
  void dec(std::uint64_t v, int min_digits) {
    char tmp[20];
    int n = 0;
    do {
      tmp[n++] = static_cast<char>('0' + v % 10);
      v /= 10;
    } while (v > 0 || n < min_digits);
    while (n > 0) put(tmp[--n]);
  }
};

}  // namespace

std::size_t format_line(const Frame& f, std::string_view iface, std::int64_t stamp_ns,
                        std::span<char> out) {
  if (stamp_ns < 0 || iface.empty() || iface.size() > kMaxIfname) return 0;
  if (std::any_of(iface.begin(), iface.end(), [](char c) { return c <= ' ' || c == 0x7F; }))
    return 0;
  if (f.len > 8 || (f.rtr && f.error)) return 0;
  if (f.id > ((f.extended || f.error) ? kEffMask : kSffMask)) return 0;
  // "(" 10+ "." 6 ") " iface " " id "#" data "\n"; an int64 stamp has at most 10 digits of seconds.
  const std::size_t id_digits = (f.extended || f.error) ? 8 : 3;
  const std::size_t body = f.rtr ? (f.len ? 2 : 1) : 2u * f.len;
  const std::size_t need = 1 + 10 + 1 + 6 + 2 + iface.size() + 1 + id_digits + 1 + body + 1;
  if (out.size() < need) return 0;

  Out o{out.data()};
  o.put('(');
  o.dec(static_cast<std::uint64_t>(stamp_ns / 1'000'000'000), 10);
  o.put('.');
  o.dec(static_cast<std::uint64_t>(stamp_ns % 1'000'000'000 / 1000), 6);
  o.put(')');
  o.put(' ');
  for (char c : iface) o.put(c);
  o.put(' ');
  if (f.error)
    o.hex(kLogErrFlag | f.id, 8);
  else
    o.hex(f.id, static_cast<int>(id_digits));
  o.put('#');
  if (f.rtr) {
    o.put('R');
    if (f.len) o.put(static_cast<char>('0' + f.len));
  } else {
    for (std::size_t i = 0; i < f.len; ++i) o.hex(f.data[i], 2);
  }
  o.put('\n');
  return static_cast<std::size_t>(o.p - out.data());
}

std::string to_string(const LogParseError& e) {
  return "column " + std::to_string(e.offset + 1) + ": " + e.what;
}

std::optional<LogEntry> parse_line(std::string_view line, LogParseError* error) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  std::size_t i = 0;
  auto fail = [&](const char* what) -> std::optional<LogEntry> {
    if (error) *error = {i, what};
    return std::nullopt;
  };
  auto at = [&](std::size_t k) { return k < line.size() ? line[k] : '\0'; };
  auto digits = [&](int max, std::uint64_t& v) {
    int n = 0;
    v = 0;
    while (n < max && at(i) >= '0' && at(i) <= '9') {
      v = v * 10 + static_cast<std::uint64_t>(at(i++) - '0');
      ++n;
    }
    return n;
  };

  LogEntry e;
  if (at(i) != '(') return fail("expected '(' opening the timestamp");
  ++i;
  std::uint64_t sec = 0, frac = 0;
  if (digits(10, sec) == 0) return fail("expected the seconds of the timestamp");
  if (at(i) >= '0' && at(i) <= '9') return fail("timestamp seconds longer than 10 digits");
  if (sec > 9'223'372'035) return fail("timestamp out of range");
  if (at(i) != '.') return fail("expected '.' in the timestamp");
  ++i;
  const int nfrac = digits(9, frac);
  if (nfrac == 0) return fail("expected the fractional seconds of the timestamp");
  if (at(i) >= '0' && at(i) <= '9') return fail("timestamp fraction longer than 9 digits");
  for (int k = nfrac; k < 9; ++k) frac *= 10;
  if (at(i) != ')') return fail("expected ')' closing the timestamp");
  ++i;
  e.stamp_ns = static_cast<std::int64_t>(sec * 1'000'000'000 + frac);

  if (!is_space(at(i))) return fail("expected a space after the timestamp");
  while (is_space(at(i))) ++i;
  const std::size_t if_start = i;
  while (i < line.size() && !is_space(line[i])) ++i;
  if (i == if_start) return fail("expected an interface name");
  if (i - if_start > kMaxIfname) {
    i = if_start;
    return fail("interface name longer than 15 characters");
  }
  e.iface = line.substr(if_start, i - if_start);
  if (!is_space(at(i))) return fail("expected a space and a frame after the interface name");
  while (is_space(at(i))) ++i;

  Frame& f = e.frame;
  const std::size_t id_start = i;
  std::uint32_t id = 0;
  while (hex_value(at(i)) >= 0) id = (id << 4) | static_cast<std::uint32_t>(hex_value(at(i++)));
  const std::size_t id_digits = i - id_start;
  if (at(i) != '#' || (id_digits != 3 && id_digits != 8))
    return fail("expected '#' after a 3-digit (standard) or 8-digit (extended) hex identifier");
  if (id_digits == 3) {
    if (id > kSffMask) {
      i = id_start;
      return fail("standard identifier above 7FF");
    }
  } else if (id & kLogErrFlag) {
    f.error = true;
  } else {
    f.extended = true;
  }
  if (id & ~(kEffMask | kLogErrFlag)) {
    i = id_start;
    return fail("identifier has bits above 29 set other than the error flag 20000000");
  }
  f.id = id & kEffMask;
  ++i;  // '#'

  if (at(i) == '#') return fail("CAN FD frames ('##') are not supported");
  if (at(i) == 'R' || at(i) == 'r') {
    if (f.error) return fail("an error frame cannot be a remote request");
    f.rtr = true;
    ++i;
    if (at(i) >= '0' && at(i) <= '9') {
      if (at(i) > '8') return fail("remote request length above 8");
      f.len = static_cast<std::uint8_t>(at(i++) - '0');
    }
  } else {
    while (i < line.size() && !is_space(line[i])) {
      if (line[i] == '.') {  // can-utils' optional byte separator
        ++i;
        continue;
      }
      const int hi = hex_value(line[i]);
      if (hi < 0) return fail("data is not hexadecimal");
      const char next = at(i + 1);
      if (next == '\0' || next == '.' || is_space(next))
        return fail("odd number of hex digits in the data");
      const int lo = hex_value(next);
      if (lo < 0) {
        ++i;
        return fail("data is not hexadecimal");
      }
      if (f.len == 8) return fail("more than 8 data bytes");
      f.data[f.len++] = static_cast<std::uint8_t>(hi << 4 | lo);
      i += 2;
    }
  }
  if (i < line.size() && !is_space(line[i])) return fail("unexpected characters in the frame");
  while (is_space(at(i))) ++i;
  // candump -x appends the direction (T: sent by this host, R: received).
  if ((at(i) == 'T' || at(i) == 'R') && (i + 1 == line.size() || is_space(at(i + 1)))) ++i;
  while (is_space(at(i))) ++i;
  if (i != line.size()) return fail("unexpected text after the frame");
  f.stamp_ns = e.stamp_ns;
  return e;
}

LogWriter::LogWriter(int fd, std::size_t capacity) : fd_(fd) {
  if (fd < 0) throw std::invalid_argument("LogWriter: fd must be an open descriptor (got < 0)");
  if (capacity < kMaxLogLine)
    throw std::invalid_argument("LogWriter: capacity must be >= " + std::to_string(kMaxLogLine) +
                                " bytes (one line), got " + std::to_string(capacity));
  buf_.resize(capacity);
}

LogWriter::~LogWriter() {
  flush();
}

int LogWriter::open_append(const std::string& path, std::string* why) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0 && why)
    *why = "can log " + path + ": cannot open for appending: " + std::strerror(errno);
  return fd;
}

bool LogWriter::write_once() {
  if (used_ == 0) return true;
  ++stats_.write_calls;
  const ssize_t n = ::write(fd_, buf_.data(), used_);
  if (n < 0) {
    const int err = errno;
    if (err == EINTR) {
      ++stats_.interrupted;
    } else if (err == EAGAIN || err == EWOULDBLOCK) {
      ++stats_.would_block;
    } else {
      ++stats_.write_failures;
      stats_.last_errno = err;
    }
    return false;
  }
  const auto done = static_cast<std::size_t>(n);
  stats_.bytes_written += done;
  stats_.lines_written +=
      static_cast<std::uint64_t>(std::count(buf_.data(), buf_.data() + done, '\n'));
  if (done < used_) {
    ++stats_.short_writes;
    std::memmove(buf_.data(), buf_.data() + done, used_ - done);
  }
  used_ -= done;
  return done > 0;
}

bool LogWriter::push(std::string_view line) {
  bool wrote = false;
  if (buf_.size() - used_ < line.size()) {
    write_once();
    wrote = true;
  }
  if (buf_.size() - used_ < line.size()) {
    ++stats_.lines_dropped;
    return false;
  }
  std::memcpy(buf_.data() + used_, line.data(), line.size());
  used_ += line.size();
  ++stats_.lines_appended;
  // Writing in half-buffer batches keeps syscalls few and leaves room while a write is short.
  if (!wrote && used_ >= buf_.size() / 2) write_once();
  return true;
}

bool LogWriter::append(const Frame& frame, std::string_view iface, std::int64_t stamp_ns) {
  char line[kMaxLogLine];
  const std::size_t n = format_line(frame, iface, stamp_ns, line);
  if (n == 0) {
    ++stats_.lines_rejected;
    return false;
  }
  return push(std::string_view(line, n));
}

bool LogWriter::append_line(std::string_view line) {
  if (line.empty() || line.back() != '\n' || std::count(line.begin(), line.end(), '\n') != 1 ||
      line.size() > buf_.size()) {
    ++stats_.lines_rejected;
    return false;
  }
  return push(line);
}

bool LogWriter::flush() {
  while (used_ > 0 && write_once()) {
  }
  return used_ == 0;
}

}  // namespace nearfar::drivers::can
