// The candump -L log: format and parse round trips, the malformed lines the parser must name,
// LogWriter's accounting under short writes, a full pipe and a failing disk, and can-utils'
// log2asc reading what we write (when can-utils is installed).
#include "drivers/can/candump_log.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers::can;
namespace fs = std::filesystem;

Frame data_frame(std::uint32_t id, bool extended, std::size_t len, std::uint8_t seed = 0) {
  Frame f;
  f.id = id;
  f.extended = extended;
  f.len = static_cast<std::uint8_t>(len);
  for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(seed + 37 * i + 1);
  return f;
}

std::string format(const Frame& f, std::string_view iface, std::int64_t stamp) {
  char buf[kMaxLogLine];
  const std::size_t n = format_line(f, iface, stamp, buf);
  return std::string(buf, n);
}

// Every frame kind, every payload length: the set the round trips and log2asc use.
std::vector<Frame> sample_frames() {
  std::vector<Frame> v;
  for (std::size_t len = 0; len <= 8; ++len) {
    v.push_back(data_frame(0x123, false, len, static_cast<std::uint8_t>(len)));
    v.push_back(data_frame(0x1ABCDE00 + static_cast<std::uint32_t>(len), true, len));
  }
  v.push_back(data_frame(0x000, false, 1));
  v.push_back(data_frame(0x7FF, false, 2));
  v.push_back(data_frame(0x00000005, true, 3));  // extended, although it would fit in 11 bits
  v.push_back(data_frame(0x1FFFFFFF, true, 8));
  for (std::uint8_t len : {0, 1, 4, 8}) {
    Frame r = data_frame(0x0AB + len, len % 2 == 0, 0);
    r.rtr = true;
    r.len = len;
    v.push_back(r);
  }
  Frame err = data_frame(kErrBusOff | kErrCrtl, false, 8);
  err.error = true;
  v.push_back(err);
  return v;
}

TEST(CandumpLog, WritesTheCandumpConventions) {
  Frame f = data_frame(0x123, false, 4);
  f.data = {0xDE, 0xAD, 0xBE, 0xEF};
  EXPECT_EQ(format(f, "can0", 1'700'000'000'123'456'789), "(1700000000.123456) can0 123#DEADBEEF\n")
      << "microseconds, truncated";
  EXPECT_EQ(format(data_frame(0x5, false, 0), "vcan0", 1'000), "(0000000000.000001) vcan0 005#\n");
  EXPECT_EQ(format(data_frame(0x5, true, 0), "can0", 0), "(0000000000.000000) can0 00000005#\n");
  Frame rtr = data_frame(0x321, false, 0);
  rtr.rtr = true;
  EXPECT_EQ(format(rtr, "can0", 0), "(0000000000.000000) can0 321#R\n");
  rtr.len = 4;
  EXPECT_EQ(format(rtr, "can0", 0), "(0000000000.000000) can0 321#R4\n");
  Frame err = data_frame(kErrBusOff, false, 8);
  err.data = {};
  err.error = true;
  EXPECT_EQ(format(err, "can0", 0), "(0000000000.000000) can0 20000040#0000000000000000\n");
}

TEST(CandumpLog, RefusesWhatItCannotWrite) {
  char small[20];
  EXPECT_EQ(format_line(data_frame(0x1, false, 8), "can0", 0, small), 0u);
  char buf[kMaxLogLine];
  const Frame ok = data_frame(0x1, false, 1);
  EXPECT_EQ(format_line(ok, "can0", -1, buf), 0u);
  EXPECT_EQ(format_line(ok, "", 0, buf), 0u);
  EXPECT_EQ(format_line(ok, "can 0", 0, buf), 0u);
  EXPECT_EQ(format_line(ok, "sixteen_chars_if", 0, buf), 0u);
  Frame bad = ok;
  bad.len = 9;
  EXPECT_EQ(format_line(bad, "can0", 0, buf), 0u);
  bad = data_frame(0x800, false, 0);
  EXPECT_EQ(format_line(bad, "can0", 0, buf), 0u);
  bad = data_frame(0x20000000, true, 0);
  EXPECT_EQ(format_line(bad, "can0", 0, buf), 0u);
  // The longest line there is fits kMaxLogLine exactly as documented.
  const Frame longest = data_frame(0x1FFFFFFF, true, 8);
  const std::int64_t max_stamp = std::numeric_limits<std::int64_t>::max();
  const std::size_t n = format_line(longest, "fifteen_chars_i", max_stamp, buf);
  EXPECT_GT(n, 0u);
  EXPECT_LE(n, kMaxLogLine);
}

TEST(CandumpLog, RoundTripsEveryFrameKindAndLength) {
  std::int64_t stamp = 1'700'000'000'000'000'000;
  for (const Frame& f : sample_frames()) {
    stamp += 1'234'567'000;  // whole microseconds survive exactly
    const std::string line = format(f, "can1", stamp);
    ASSERT_FALSE(line.empty()) << f.id;
    LogParseError err;
    const auto e = parse_line(line, &err);
    ASSERT_TRUE(e) << line << to_string(err);
    EXPECT_EQ(e->frame, f) << line;
    EXPECT_EQ(e->iface, "can1");
    EXPECT_EQ(e->stamp_ns, stamp);
    EXPECT_EQ(e->frame.stamp_ns, stamp);
    // And the text is a fixed point: format(parse(line)) == line.
    EXPECT_EQ(format(e->frame, e->iface, e->stamp_ns), line);
  }
}

TEST(CandumpLog, AcceptsWhatCanUtilsAccepts) {
  const auto e = parse_line("(12.5)   vcan10 1ab#de.ad.BE.ef R\r\n");
  ASSERT_TRUE(e);
  EXPECT_EQ(e->stamp_ns, 12'500'000'000);
  EXPECT_EQ(e->iface, "vcan10");
  EXPECT_EQ(e->frame.id, 0x1ABu);
  EXPECT_EQ(e->frame.len, 4);
  EXPECT_EQ(e->frame.data[3], 0xEF);
  const auto r = parse_line("(1.000000) can0 12345678#r");
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->frame.rtr && r->frame.extended);
  EXPECT_EQ(r->frame.len, 0);
}

TEST(CandumpLog, NamesWhatIsWrongAndWhere) {
  struct Case {
    const char* line;
    const char* what;  // a piece of the message
    std::size_t column;
  };
  const Case cases[] = {
      {"", "'('", 1},
      {"1700000000.123456) can0 123#00", "'('", 1},
      {"(x) can0 123#00", "seconds", 2},
      {"(12345678901.0) can0 123#00", "10 digits", 12},
      {"(17 can0 123#00", "'.'", 4},
      {"(17.) can0 123#00", "fraction", 5},
      {"(17.5 can0 123#00", "')'", 6},
      {"(17.5)can0 123#00", "space after the timestamp", 7},
      {"(17.5) ", "interface", 8},
      {"(17.5) can0", "frame after the interface", 12},
      {"(17.5) sixteen_chars_if 123#", "15 characters", 8},
      {"(17.5) can0 1234#00", "3-digit", 17},
      {"(17.5) can0 12#00", "3-digit", 15},
      {"(17.5) can0 12G#00", "3-digit", 15},
      {"(17.5) can0 123", "3-digit", 16},
      {"(17.5) can0 800#00", "above 7FF", 13},
      {"(17.5) can0 40000000#", "bits above 29", 13},
      {"(17.5) can0 123##100", "CAN FD", 17},
      {"(17.5) can0 20000040#R", "error frame cannot be a remote", 22},
      {"(17.5) can0 123#R9", "above 8", 18},
      {"(17.5) can0 123#R44", "unexpected characters", 19},
      {"(17.5) can0 123#0G", "not hexadecimal", 18},
      {"(17.5) can0 123#XY", "not hexadecimal", 17},
      {"(17.5) can0 123#ABC", "odd number", 19},
      {"(17.5) can0 123#A.BC", "odd number", 17},
      {"(17.5) can0 123#000102030405060708", "more than 8", 33},
      {"(17.5) can0 123#00 X", "after the frame", 20},
      {"(17.5) can0 123#00 R R", "after the frame", 22},
  };
  for (const Case& c : cases) {
    LogParseError err;
    EXPECT_FALSE(parse_line(c.line, &err)) << c.line;
    const std::string msg = to_string(err);
    EXPECT_NE(msg.find(c.what), std::string::npos) << c.line << " -> " << msg;
    EXPECT_EQ(err.offset + 1, c.column) << c.line << " -> " << msg;
    EXPECT_EQ(msg.rfind("column " + std::to_string(c.column) + ": ", 0), 0u) << msg;
  }
  EXPECT_FALSE(parse_line("(17.5) can0 123#00 R R"));  // without an error out-parameter
}

TEST(CandumpLog, FormatParseAndAppendDoNotAllocate) {
  EXPECT_EQ(probe_news(), 2);
  const int fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  ASSERT_GE(fd, 0);
  LogWriter w(fd, 4096);
  const std::vector<Frame> frames = sample_frames();
  std::size_t parsed = 0;
  const Allocations n = count_allocations([&] {
    char buf[kMaxLogLine];
    for (int rep = 0; rep < 20; ++rep) {
      for (const Frame& f : frames) {
        const std::size_t len = format_line(f, "can0", rep * 1000, buf);
        parsed += parse_line(std::string_view(buf, len)).has_value();
        w.append(f, "can0", rep * 1000);
      }
    }
    w.flush();
  });
  EXPECT_EQ(n.news, 0);
  if (n.mallocs >= 0) {
    EXPECT_EQ(n.mallocs, 0);
  }
  EXPECT_EQ(parsed, 20 * frames.size());
  EXPECT_EQ(w.stats().lines_written, 20 * frames.size());
  ::close(fd);
}

fs::path temp_file(const char* name) {
  return fs::temp_directory_path() /
         (std::string("nearfar_candump_") + name + "_" + std::to_string(::getpid()) + ".log");
}

std::vector<std::string> read_lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> v;
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

TEST(LogWriter, RejectsBadArgumentsAndBadLines) {
  EXPECT_THROW(LogWriter(-1), std::invalid_argument);
  EXPECT_THROW(LogWriter(1, kMaxLogLine - 1), std::invalid_argument);
  std::string why;
  EXPECT_EQ(LogWriter::open_append("/nonexistent_dir/x.log", &why), -1);
  EXPECT_NE(why.find("/nonexistent_dir/x.log"), std::string::npos) << why;
  const int fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  LogWriter w(fd, kMaxLogLine);
  Frame bad = data_frame(0x1, false, 0);
  bad.len = 9;
  EXPECT_FALSE(w.append(bad, "can0", 0));
  EXPECT_FALSE(w.append_line("no newline"));
  EXPECT_FALSE(w.append_line("two\nlines\n"));
  EXPECT_EQ(w.stats().lines_rejected, 3u);
  EXPECT_EQ(w.stats().lines_appended, 0u);
  ::close(fd);
}

TEST(LogWriter, AppendsWholeLinesToAFileInOrder) {
  const fs::path path = temp_file("append");
  fs::remove(path);
  std::string why;
  const int fd = LogWriter::open_append(path, &why);
  ASSERT_GE(fd, 0) << why;
  ASSERT_EQ(::write(fd, "(1.0) can9 001#\n", 16), 16) << "an existing line must be kept";
  const std::vector<Frame> frames = sample_frames();
  constexpr int kReps = 100;
  {
    LogWriter w(fd, 1024);
    for (int rep = 0; rep < kReps; ++rep)
      for (const Frame& f : frames) ASSERT_TRUE(w.append(f, "can0", std::int64_t{rep} * 1000));
    EXPECT_GT(w.stats().write_calls, 1u) << "writes in batches as it goes";
    EXPECT_TRUE(w.flush());
    EXPECT_EQ(w.stats().lines_written, kReps * frames.size());
    EXPECT_EQ(w.pending_lines(), 0u);
    EXPECT_EQ(w.stats().lines_dropped + w.stats().write_failures, 0u);
  }
  ::close(fd);
  const std::vector<std::string> lines = read_lines(path);
  ASSERT_EQ(lines.size(), 1 + kReps * frames.size());
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const auto e = parse_line(lines[i]);
    ASSERT_TRUE(e) << lines[i];
    EXPECT_EQ(e->frame, frames[(i - 1) % frames.size()]);
    EXPECT_EQ(e->stamp_ns, static_cast<std::int64_t>((i - 1) / frames.size()) * 1000);
  }
  fs::remove(path);
}

// Reads what the pipe holds now.
std::string drain(int fd) {
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;)
    out.append(buf, static_cast<std::size_t>(n));
  return out;
}

std::vector<std::int64_t> stamps_of(const std::string& text) {
  std::vector<std::int64_t> v;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) {
    const auto e = parse_line(l);
    EXPECT_TRUE(e) << "a torn or corrupt line: " << l;
    if (e) v.push_back(e->stamp_ns);
  }
  return v;
}

TEST(LogWriter, ShortWritesAndAFullPipeLoseNothingUncounted) {
  int p[2];
  ASSERT_EQ(::pipe2(p, O_NONBLOCK | O_CLOEXEC), 0);
  ASSERT_GT(::fcntl(p[1], F_SETPIPE_SZ, 4096), 0);
  LogWriter w(p[1], 16384);
  const Frame f = data_frame(0x1ABCDEF0, true, 8);
  constexpr int kLines = 2000;
  std::string got;
  int accepted = 0;
  for (int i = 0; i < kLines; ++i) {
    accepted += w.append(f, "can0", std::int64_t{i} * 1000);
    if (i % 500 == 499) got += drain(p[0]);  // a slow reader
  }
  EXPECT_GT(w.stats().short_writes, 0u);
  EXPECT_GT(w.stats().would_block, 0u);
  EXPECT_GT(w.stats().lines_dropped, 0u) << "the reader is slower than the writer";
  EXPECT_EQ(w.stats().lines_appended + w.stats().lines_dropped, static_cast<std::uint64_t>(kLines));
  EXPECT_EQ(w.stats().lines_appended, static_cast<std::uint64_t>(accepted));
  // Drain everything: every accepted line arrives, whole and in order.
  for (int guard = 0; guard < 100 && !w.flush(); ++guard) got += drain(p[0]);
  got += drain(p[0]);
  EXPECT_EQ(w.pending_lines(), 0u);
  const std::vector<std::int64_t> stamps = stamps_of(got);
  EXPECT_EQ(stamps.size(), static_cast<std::size_t>(accepted));
  EXPECT_EQ(w.stats().lines_written, stamps.size());
  EXPECT_TRUE(std::is_sorted(stamps.begin(), stamps.end()));
  EXPECT_EQ(std::adjacent_find(stamps.begin(), stamps.end()), stamps.end()) << "a line twice";
  ::close(p[0]);
  ::close(p[1]);
}

TEST(LogWriter, AFailingDiskIsCountedAndNoLineVanishes) {
  const int fd = ::open("/dev/full", O_WRONLY | O_CLOEXEC);  // every write fails with ENOSPC
  if (fd < 0) GTEST_SKIP() << "no /dev/full here";
  {
    LogWriter w(fd, 1024);  // destroyed (its last flush) before fd is closed
    constexpr int kLines = 200;
    for (int i = 0; i < kLines; ++i) w.append(data_frame(0x10, false, 8), "can0", i);
    EXPECT_FALSE(w.flush());
    const LogWriterStats& s = w.stats();
    EXPECT_GT(s.write_failures, 0u);
    EXPECT_EQ(s.last_errno, ENOSPC);
    EXPECT_EQ(s.lines_written, 0u);
    EXPECT_GT(s.lines_dropped, 0u);
    EXPECT_EQ(s.lines_appended + s.lines_dropped, static_cast<std::uint64_t>(kLines));
    EXPECT_EQ(w.pending_lines(), s.lines_appended) << "kept for when the disk recovers";
  }
  ::close(fd);
}

TEST(CandumpLog, Log2ascReadsEveryFrameWeWrite) {
  const char* tool = "/usr/bin/log2asc";
  if (::access(tool, X_OK) != 0) GTEST_SKIP() << tool << " missing (apt-get install can-utils)";
  const fs::path path = temp_file("log2asc");
  fs::remove(path);
  const std::vector<Frame> frames = sample_frames();
  {
    const int fd = LogWriter::open_append(path);
    ASSERT_GE(fd, 0);
    LogWriter w(fd);
    std::int64_t t = 1'700'000'000'000'000'000;
    for (const Frame& f : frames) {
      ASSERT_TRUE(w.append(f, "can0", t += 1000));
      ASSERT_TRUE(w.append(data_frame(0x7AA, false, 1), "can1", t += 1000));  // not asked for
    }
    ASSERT_TRUE(w.flush());
    ::close(fd);
  }
  const std::string cmd = std::string(tool) + " -I " + path.string() + " can0";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr) << cmd;
  std::vector<std::string> rows;  // the event lines, after the date/base/events header
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) {
    std::string l(buf);
    if (!l.empty() && l[0] == ' ') rows.push_back(l);
  }
  ASSERT_EQ(::pclose(p), 0) << cmd;
  ASSERT_EQ(rows.size(), frames.size()) << cmd << ": one row per can0 frame, none for can1";
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    std::istringstream row(rows[i]);
    double time = 0;
    int channel = 0;
    std::string id;
    row >> time >> channel >> id;
    EXPECT_EQ(channel, 1) << rows[i];
    if (f.error) {
      EXPECT_EQ(id, "ErrorFrame") << rows[i];
      continue;
    }
    EXPECT_EQ(id.back() == 'x', f.extended) << rows[i];
    EXPECT_EQ(std::strtoul(id.c_str(), nullptr, 16), f.id) << rows[i];
    std::string dir, kind;
    int dlc = -1;
    row >> dir >> kind >> dlc;
    EXPECT_EQ(dir, "Rx") << rows[i];
    EXPECT_EQ(kind, f.rtr ? "r" : "d") << rows[i];
    EXPECT_EQ(dlc, f.len) << rows[i];
    for (std::size_t b = 0; !f.rtr && b < f.len; ++b) {
      std::string byte;
      row >> byte;
      EXPECT_EQ(std::strtoul(byte.c_str(), nullptr, 16), f.data[b]) << rows[i] << " byte " << b;
    }
  }
  fs::remove(path);
}

}  // namespace
