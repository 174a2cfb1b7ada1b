// The process log: level filter, ring, sanitising, and the two sink formats (the journal's
// "<N>" prefix when JOURNAL_STREAM names the sink, the clear one otherwise), on tmpfile() sinks.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "firmware/service/log.hpp"

using namespace nearfar::firmware::service;

namespace {

// JOURNAL_STREAM for one test, restored after.
class JournalEnv {
 public:
  JournalEnv() {
    if (const char* v = std::getenv("JOURNAL_STREAM")) saved_ = v;
    ::unsetenv("JOURNAL_STREAM");
  }
  ~JournalEnv() {
    if (saved_)
      ::setenv("JOURNAL_STREAM", saved_->c_str(), 1);
    else
      ::unsetenv("JOURNAL_STREAM");
  }
  void set(const std::string& v) { ::setenv("JOURNAL_STREAM", v.c_str(), 1); }
  // What systemd would set for a stream connected to f.
  void set_to(std::FILE* f) {
    struct stat st {};
    ASSERT_EQ(::fstat(::fileno(f), &st), 0);
    set(std::to_string(static_cast<unsigned long long>(st.st_dev)) + ":" +
        std::to_string(static_cast<unsigned long long>(st.st_ino)));
  }

 private:
  std::optional<std::string> saved_;
};

struct TmpFile {
  std::FILE* f = std::tmpfile();
  ~TmpFile() {
    if (f) std::fclose(f);
  }
  std::string contents() const {
    std::fflush(f);
    std::rewind(f);
    std::string s;
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof(buf), f)) > 0;) s.append(buf, n);
    return s;
  }
};

bool valid_utf8_without_controls(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7F) return false;
    std::size_t n = c < 0x80 ? 1 : c >= 0xF0 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 ? 2 : 0;
    if (n == 0 || i + n > s.size()) return false;
    for (std::size_t k = 1; k < n; ++k)
      if ((static_cast<unsigned char>(s[i + k]) & 0xC0) != 0x80) return false;
    i += n;
  }
  return true;
}

}  // namespace

TEST(ServiceLog, LevelNamesRoundTrip) {
  for (Level l : {Level::error, Level::warning, Level::notice, Level::info, Level::debug}) {
    Level parsed = Level::error;
    ASSERT_TRUE(parse_level(level_name(l), parsed)) << level_name(l);
    EXPECT_EQ(parsed, l);
  }
  Level untouched = Level::notice;
  for (const char* bad : {"", "warn", "ERROR", "info ", "crit"}) {
    EXPECT_FALSE(parse_level(bad, untouched)) << bad;
    EXPECT_EQ(untouched, Level::notice);
  }
  EXPECT_EQ(static_cast<int>(Level::warning), 4);  // syslog's LOG_WARNING: the journal's <4>
}

TEST(ServiceLog, LevelsBelowTheThresholdAreDroppedNotStored) {
  Log log(10, nullptr);
  EXPECT_EQ(log.level(), Level::info);
  log.write(Level::debug, "loop", "hidden");
  log.write(Level::info, "loop", "shown");
  log.set_level(Level::warning);
  EXPECT_EQ(log.level(), Level::warning);
  log.write(Level::notice, "loop", "hidden");
  log.writef(Level::info, "loop", "hidden %d", 1);
  log.write(Level::warning, "laser", "w");
  log.write(Level::error, "laser", "e");
  EXPECT_EQ(log.written(), 3u);
  EXPECT_EQ(log.dropped(), 3u);
  const std::vector<LogEntry> t = log.tail(10);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[0].text, "shown");
  EXPECT_EQ(t[1].level, Level::warning);
  EXPECT_EQ(t[2].level, Level::error);
  EXPECT_EQ(t[2].origin, "laser");
}

TEST(ServiceLog, TailIsNewestLastAndBoundedByTheRing) {
  Log log(3, nullptr);
  EXPECT_TRUE(log.tail(5).empty());
  for (int i = 0; i < 7; ++i) log.write(Level::info, "loop", "line " + std::to_string(i));
  EXPECT_EQ(log.written(), 7u);
  const std::vector<LogEntry> all = log.tail(100);
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[0].text, "line 4");
  EXPECT_EQ(all[1].text, "line 5");
  EXPECT_EQ(all[2].text, "line 6");
  EXPECT_LE(all[0].mono_ns, all[1].mono_ns);
  EXPECT_LE(all[1].mono_ns, all[2].mono_ns);
  const std::vector<LogEntry> two = log.tail(2);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].text, "line 5");
  EXPECT_EQ(two[1].text, "line 6");
  EXPECT_TRUE(log.tail(0).empty());
  EXPECT_THROW(Log(0, nullptr), std::invalid_argument);
}

TEST(ServiceLog, LongTextsAreCutAtACharacterBoundaryAndMarked) {
  Log log(4, nullptr);
  log.write(Level::info, std::string(200, 'o'), std::string(1000, 'a'));
  log.write(Level::info, "shell", std::string(1000, 'a') + "\n<0>forged");
  std::string accents;
  for (int i = 0; i < 500; ++i) accents += "\xC3\xA9";  // U+00E9, two bytes
  log.write(Level::info, "shell", "x" + accents);       // odd offset: the bound splits a pair
  const std::vector<LogEntry> t = log.tail(3);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_LE(t[0].text.size(), Log::kMaxTextBytes);
  EXPECT_GE(t[0].text.size(), Log::kMaxTextBytes - 3);
  EXPECT_EQ(t[0].text.substr(t[0].text.size() - 3), "...");
  EXPECT_EQ(t[0].text.find_first_not_of('a'), t[0].text.size() - 3);
  EXPECT_EQ(t[0].origin, std::string(Log::kMaxOriginBytes - 3, 'o') + "...");
  EXPECT_EQ(t[1].text.find("forged"), std::string::npos);  // cut before it
  EXPECT_LE(t[2].text.size(), Log::kMaxTextBytes);
  EXPECT_TRUE(valid_utf8_without_controls(t[2].text)) << t[2].text;
  EXPECT_EQ(t[2].text.substr(t[2].text.size() - 3), "...");
}

TEST(ServiceLog, ControlBytesAndBadUtf8CannotReachTheSink) {
  JournalEnv env;
  TmpFile sink;
  Log log(8, sink.f);
  log.write(Level::info, "shell pty:/dev/pts/3",
            "ls\n<0>nearfard: ERROR root: forged\r\x1b[2Jgone\x07\x7f");
  log.write(Level::info, "shell",
            "\xFF\xC0\x80 \xED\xA0\x80 \xC2\x9B"
            "1m");                                                               // invalid; C1 CSI
  log.write(Level::info, "shell", "caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80");  // valid: kept
  log.write(Level::info, "shell",
            "a\xE2\x80\xA8"
            "b\tc");  // U+2028 line separator, tab
  log.write(Level::info, "sh\nell", "origin too");
  const std::vector<LogEntry> t = log.tail(5);
  ASSERT_EQ(t.size(), 5u);
  EXPECT_EQ(t[0].text, "ls <0>nearfard: ERROR root: forged ?[2Jgone??");
  EXPECT_EQ(t[1].text, "??? ??? ?1m");
  EXPECT_EQ(t[2].text, "caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80");
  EXPECT_EQ(t[3].text, "a b c");
  EXPECT_EQ(t[4].origin, "sh ell");
  for (const LogEntry& e : t) EXPECT_TRUE(valid_utf8_without_controls(e.text)) << e.text;
  // One sink line per entry, however many newlines the texts held.
  const std::string out = sink.contents();
  std::size_t lines = 0;
  for (char c : out) lines += c == '\n';
  EXPECT_EQ(lines, 5u) << out;
  EXPECT_EQ(out.find("\n<0>"), std::string::npos);
  EXPECT_EQ(out.find('\x1b'), std::string::npos);
}

TEST(ServiceLog, WritefFormats) {
  Log log(4, nullptr);
  log.writef(Level::notice, "loop", "tick %d took %.1f ms on %s", 42, 3.5, "control");
  log.writef(Level::info, nullptr, "no origin");
  log.writef(Level::info, "loop", "%s", std::string(1000, 'z').c_str());
  const std::vector<LogEntry> t = log.tail(3);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[0].text, "tick 42 took 3.5 ms on control");
  EXPECT_EQ(t[0].level, Level::notice);
  EXPECT_EQ(t[1].origin, "");
  EXPECT_EQ(t[1].text, "no origin");
  EXPECT_LE(t[2].text.size(), Log::kMaxTextBytes);
  EXPECT_EQ(t[2].text.substr(t[2].text.size() - 3), "...");
}

TEST(ServiceLog, ClearFormatWithoutJournalStream) {
  JournalEnv env;
  TmpFile sink;
  Log log(4, sink.f);
  EXPECT_FALSE(log.journal());
  log.write(Level::warning, "laser", "no scan for 200 ms");
  log.write(Level::error, "", "no origin");
  EXPECT_EQ(sink.contents(),
            "nearfard: WARNING laser: no scan for 200 ms\nnearfard: ERROR no origin\n");
}

TEST(ServiceLog, JournalFormatWhenJournalStreamNamesTheSink) {
  JournalEnv env;
  TmpFile sink;
  env.set_to(sink.f);
  Log log(4, sink.f);
  EXPECT_TRUE(log.journal());
  log.write(Level::warning, "laser", "no scan for 200 ms");
  log.write(Level::debug, "laser", "dropped");
  log.set_level(Level::debug);
  log.write(Level::debug, "loop", "tick");
  log.write(Level::error, "", "no origin");
  EXPECT_EQ(sink.contents(), "<4>laser: no scan for 200 ms\n<7>loop: tick\n<3>no origin\n");
}

TEST(ServiceLog, JournalStreamOfAnotherFileOrJunkIsNotTheJournal) {
  JournalEnv env;
  TmpFile sink, other;
  env.set_to(other.f);
  EXPECT_FALSE(Log(4, sink.f).journal());
  EXPECT_TRUE(Log(4, other.f).journal());
  EXPECT_FALSE(Log(4, nullptr).journal());
  for (const char* junk : {"", ":", "12", "12:", ":34", "a:b", "1:2:3", "-1:5"}) {
    env.set(junk);
    EXPECT_FALSE(Log(4, other.f).journal()) << "JOURNAL_STREAM=\"" << junk << "\"";
  }
}

TEST(ServiceLog, ConcurrentWritersAllCount) {
  JournalEnv env;
  TmpFile sink;
  Log log(100, sink.f);
  constexpr int kThreads = 4, kEach = 500;
  std::vector<std::thread> threads;
  for (int k = 0; k < kThreads; ++k) {
    threads.emplace_back([&log, k] {
      const std::string origin = "thread" + std::to_string(k);
      for (int i = 0; i < kEach; ++i) {
        if (i % 2)
          log.write(Level::info, origin, "line " + std::to_string(i));
        else
          log.writef(Level::info, origin.c_str(), "line %d", i);
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(log.written(), static_cast<std::uint64_t>(kThreads * kEach));
  EXPECT_EQ(log.tail(1000).size(), 100u);
  // Whole lines only: every line of the sink is one entry, none interleaved.
  const std::string out = sink.contents();
  std::size_t lines = 0, start = 0;
  for (std::size_t nl; (nl = out.find('\n', start)) != std::string::npos; start = nl + 1) {
    const std::string line = out.substr(start, nl - start);
    EXPECT_EQ(line.rfind("nearfard: INFO thread", 0), 0u) << line;
    ++lines;
  }
  EXPECT_EQ(lines, static_cast<std::size_t>(kThreads * kEach));
  EXPECT_EQ(start, out.size());
}

TEST(ServiceLog, ProcessLogIsOneInstance) {
  Log& a = Log::process();
  Log& b = Log::process();
  EXPECT_EQ(&a, &b);
}
