#include "firmware/service/log.hpp"

#include <sys/stat.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdlib>
#include <stdexcept>

namespace nearfar::firmware::service {

namespace {

constexpr std::string_view kProgram = "nearfard";

std::string_view level_upper(Level level) {
  switch (level) {
    case Level::error:
      return "ERROR";
    case Level::warning:
      return "WARNING";
    case Level::notice:
      return "NOTICE";
    case Level::info:
      return "INFO";
    case Level::debug:
      return "DEBUG";
  }
  return "?";
}

std::int64_t mono_now_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool is_continuation(unsigned char c) {
  return (c & 0xC0) == 0x80;
}

// Length of the well-formed UTF-8 sequence (RFC 3629: no overlongs, no surrogates, nothing above
// U+10FFFF) that starts at s[i] with a byte >= 0x80; 0 if there is none.
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto at = [&](std::size_t k) -> unsigned {
    return i + k < s.size() ? static_cast<unsigned char>(s[i + k]) : 0u;
  };
  const unsigned c = at(0);
  std::size_t n;
  unsigned lo = 0x80, hi = 0xBF;  // the allowed range of the second byte
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (at(1) < lo || at(1) > hi) return 0;
  for (std::size_t k = 2; k < n; ++k)
    if (!is_continuation(static_cast<unsigned char>(at(k))) || i + k >= s.size()) return 0;
  return n;
}

// One line of printable UTF-8 of at most max bytes (see log.hpp); reuses out's buffer.
void sanitize(std::string_view in, std::size_t max, std::string& out) {
  out.clear();
  bool cut = false;
  for (std::size_t i = 0; i < in.size();) {
    const auto c = static_cast<unsigned char>(in[i]);
    std::size_t len = 1;
    char replacement = 0;  // 0: copy the sequence
    if (c == '\n' || c == '\r' || c == '\t') {
      replacement = ' ';
    } else if (c < 0x20 || c == 0x7F) {
      replacement = '?';
    } else if (c >= 0x80) {
      len = utf8_length(in, i);
      const auto c1 = len > 1 ? static_cast<unsigned char>(in[i + 1]) : 0u;
      if (len == 0) {
        len = 1;
        replacement = '?';
      } else if (c == 0xC2 && c1 <= 0x9F) {
        replacement = '?';  // C1 controls (U+0080..U+009F): 8-bit CSI and friends
      } else if (c == 0xE2 && c1 == 0x80 &&
                 (static_cast<unsigned char>(in[i + 2]) == 0xA8 ||
                  static_cast<unsigned char>(in[i + 2]) == 0xA9)) {
        replacement = ' ';  // line and paragraph separators
      }
    }
    const std::size_t add = replacement ? 1 : len;
    if (out.size() + add > max) {
      cut = true;
      break;
    }
    if (replacement) {
      out.push_back(replacement);
    } else {
      out.append(in.data() + i, len);
    }
    i += len;
  }
  if (!cut) return;
  constexpr std::string_view kMark = "...";
  // out is well-formed UTF-8, so dropping continuation bytes then one more drops one character.
  while (!out.empty() && out.size() + kMark.size() > max) {
    while (!out.empty() && is_continuation(static_cast<unsigned char>(out.back()))) out.pop_back();
    if (!out.empty()) out.pop_back();
  }
  if (out.size() + kMark.size() <= max) out.append(kMark);
}

}  // namespace

std::string_view level_name(Level level) {
  switch (level) {
    case Level::error:
      return "error";
    case Level::warning:
      return "warning";
    case Level::notice:
      return "notice";
    case Level::info:
      return "info";
    case Level::debug:
      return "debug";
  }
  return "?";
}

bool parse_level(std::string_view name, Level& out) {
  for (Level l : {Level::error, Level::warning, Level::notice, Level::info, Level::debug}) {
    if (name == level_name(l)) {
      out = l;
      return true;
    }
  }
  return false;
}

bool Log::is_journal_stream(int fd) {
  const char* e = std::getenv("JOURNAL_STREAM");
  if (e == nullptr || fd < 0) return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long dev = std::strtoull(e, &end, 10);
  if (end == e || *end != ':' || errno != 0) return false;
  const char* ino_start = end + 1;
  const unsigned long long ino = std::strtoull(ino_start, &end, 10);
  if (end == ino_start || *end != '\0' || errno != 0) return false;
  struct stat st {};
  if (::fstat(fd, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev &&
         static_cast<unsigned long long>(st.st_ino) == ino;
}

Log::Log(std::size_t ring_lines, std::FILE* sink)
    : sink_(sink), journal_(sink != nullptr && is_journal_stream(::fileno(sink))) {
  if (ring_lines == 0) throw std::invalid_argument("Log: ring_lines must be >= 1, got 0");
  ring_.resize(ring_lines);
  line_.reserve(kMaxOriginBytes + kMaxTextBytes + 32);
}

Log& Log::process() {
  static Log* const log = new Log();
  return *log;
}

void Log::write(Level level, std::string_view origin, std::string_view text) {
  if (!enabled(level)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const std::int64_t now = mono_now_ns();
  std::lock_guard lock(mu_);
  LogEntry& e = ring_[next_];
  e.mono_ns = now;
  e.level = level;
  sanitize(origin, kMaxOriginBytes, e.origin);
  sanitize(text, kMaxTextBytes, e.text);
  next_ = (next_ + 1) % ring_.size();
  if (stored_ < ring_.size()) ++stored_;
  written_.fetch_add(1, std::memory_order_relaxed);
  if (sink_ == nullptr) return;
  line_.clear();
  if (journal_) {
    line_.push_back('<');
    line_.push_back(static_cast<char>('0' + static_cast<int>(level)));
    line_.push_back('>');
  } else {
    line_.append(kProgram).append(": ").append(level_upper(level)).push_back(' ');
  }
  if (!e.origin.empty()) line_.append(e.origin).append(": ");
  line_.append(e.text).push_back('\n');
  // One fwrite per line: a stream to journald gets whole lines, never interleaved pieces.
  std::fwrite(line_.data(), 1, line_.size(), sink_);
  std::fflush(sink_);
}

void Log::writef(Level level, const char* origin, const char* fmt, ...) {
  if (!enabled(level)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  // Larger than kMaxTextBytes, so that write() sees the text was longer and marks the cut.
  char buf[2 * kMaxTextBytes];
  va_list ap;
  va_start(ap, fmt);
  const int n = std::vsnprintf(buf, sizeof(buf), fmt, ap);
  va_end(ap);
  const std::string_view text =
      n < 0 ? std::string_view("(unprintable log format)")
            : std::string_view(buf, std::min<std::size_t>(n, sizeof(buf) - 1));
  write(level, origin ? origin : "", text);
}

std::vector<LogEntry> Log::tail(std::size_t n) const {
  std::lock_guard lock(mu_);
  const std::size_t k = std::min(n, stored_);
  std::vector<LogEntry> out;
  out.reserve(k);
  const std::size_t size = ring_.size();
  for (std::size_t i = 0; i < k; ++i) out.push_back(ring_[(next_ + size - k + i) % size]);
  return out;
}

}  // namespace nearfar::firmware::service
