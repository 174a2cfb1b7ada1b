// The shell's `top`: per-thread CPU time, policy and priority from /proc/self/task/*/stat.
#include "firmware/shell/thread_cpu.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace nearfar::firmware::shell;

int my_tid() {
  return static_cast<int>(::syscall(SYS_gettid));
}

std::int64_t monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// A stat line as Linux 6.x prints it (52 fields) with the given name and the fields `top` reads
// set to distinct values, so that a parser reading the wrong field is caught.
std::string stat_line(int tid, const std::string& name) {
  std::vector<std::string> f(53, "0");
  f[1] = std::to_string(tid);
  f[2] = "(" + name + ")";
  f[3] = "S";
  f[14] = "1234";                  // utime
  f[15] = "567";                   // stime
  f[18] = "-71";                   // priority: -1 - rt_priority
  f[19] = "0";                     // nice
  f[22] = "987654";                // starttime
  f[25] = "18446744073709551615";  // rsslim = RLIM_INFINITY: beyond int64
  f[40] = "70";                    // rt_priority
  f[41] = "1";                     // SCHED_FIFO
  std::string s;
  for (std::size_t i = 1; i < f.size(); ++i) s += (i > 1 ? " " : "") + f[i];
  return s + "\n";
}

TEST(ThreadCpu, ParsesTheFieldsTopUses) {
  ParsedStat st;
  ASSERT_TRUE(parse_stat_line(stat_line(4242, "control"), st));
  EXPECT_EQ(st.tid, 4242);
  EXPECT_EQ(st.name, "control");
  EXPECT_EQ(st.state, 'S');
  EXPECT_EQ(st.utime, 1234u);
  EXPECT_EQ(st.stime, 567u);
  EXPECT_EQ(st.priority, -71);
  EXPECT_EQ(st.starttime, 987654u);
  EXPECT_EQ(st.rt_priority, 70u);
  EXPECT_EQ(st.policy, 1u);
  EXPECT_EQ(policy_name(st.policy), "fifo");
}

// A comm may hold spaces, parentheses and a ") S 1 2" that looks like the fields that follow.
TEST(ThreadCpu, NameWithSpacesAndParensIsParsedWhole) {
  for (const std::string name : {"a b", "x) y", "(p)", ") S 1 2 3", "))", "", "w(x) (y)z"}) {
    ParsedStat st;
    ASSERT_TRUE(parse_stat_line(stat_line(17, name), st)) << name;
    EXPECT_EQ(st.name, name);
    EXPECT_EQ(st.tid, 17) << name;
    EXPECT_EQ(st.utime, 1234u) << name;
    EXPECT_EQ(st.policy, 1u) << name;
  }
}

TEST(ThreadCpu, MalformedStatLinesAreRefused) {
  const std::string good = stat_line(5, "ok");
  ParsedStat st;
  ASSERT_TRUE(parse_stat_line(good, st));
  std::vector<std::string> bad = {
      "",
      "\n",
      "5",
      "5 (ok",                                     // no ')'
      "5 ok) S 1",                                 // no '('
      good.substr(0, good.size() / 2),             // cut short
      "x" + good,                                  // tid not a number
      "-5" + good.substr(1),                       // negative tid
      good.substr(good.find('(')),                 // no tid
      "5(ok) " + good.substr(good.find(')') + 2),  // no space before '('
  };
  std::string s = good;
  s.replace(s.find(" 1234 "), 6, " 12x4 ");  // a non-numeric field
  bad.push_back(s);
  s = good;
  s.replace(s.find(") S "), 4, ") SS ");  // a state of two letters
  bad.push_back(s);
  s = good;
  s.replace(s.find(" 1234 "), 6, "  1234 ");  // an empty field
  bad.push_back(s);
  // 40 fields: policy (field 41) missing.
  std::string forty = good;
  for (int i = 0; i < 12; ++i) forty = forty.substr(0, forty.find_last_of(' '));
  bad.push_back(forty);
  for (const std::string& line : bad) EXPECT_FALSE(parse_stat_line(line, st)) << "'" << line << "'";
}

TEST(ThreadCpu, SamplesIncludeTheCallingThreadWithItsPolicy) {
  const std::vector<ThreadSample> all = sample_threads();
  const auto me =
      std::find_if(all.begin(), all.end(), [](const ThreadSample& s) { return s.tid == my_tid(); });
  ASSERT_NE(me, all.end());
  char name[16] = {};
  pthread_getname_np(pthread_self(), name, sizeof name);
  EXPECT_EQ(me->name, name);
  EXPECT_EQ(me->policy, policy_name(static_cast<std::uint64_t>(sched_getscheduler(0))));
  sched_param sp{};
  sched_getparam(0, &sp);
  EXPECT_EQ(me->priority, sp.sched_priority);
  EXPECT_GE(me->cpu_s, 0.0);
}

// Threads starting and exiting while /proc is read: each is seen whole or not at all.
TEST(ThreadCpu, ThreadsExitingMidReadAreSkipped) {
  std::atomic<bool> stop{false};
  std::thread churn([&] {
    while (!stop) std::thread([] {}).join();
  });
  for (int i = 0; i < 200; ++i) {
    for (const ThreadSample& s : sample_threads()) {
      ASSERT_GT(s.tid, 0);
      ASSERT_NE(s.policy, "?");
    }
  }
  stop = true;
  churn.join();
}

// A spinning thread named "busy" against one named "idle" that sleeps: compared with each
// other, not with a time, so a loaded machine slows both without failing the test.
TEST(ThreadCpu, BusyThreadShowsMoreCpuThanIdleThread) {
  std::atomic<bool> stop{false};
  std::atomic<int> named{0};
  std::mutex m;
  std::condition_variable cv;
  std::thread busy([&] {
    pthread_setname_np(pthread_self(), "busy");
    ++named;
    volatile std::uint64_t n = 0;
    while (!stop.load(std::memory_order_relaxed)) n = n + 1;
  });
  std::thread idle([&] {
    pthread_setname_np(pthread_self(), "idle");
    ++named;
    std::unique_lock<std::mutex> lock(m);
    cv.wait(lock, [&] { return stop.load(); });
  });
  while (named < 2) std::this_thread::yield();

  ThreadTop top;
  top.update(monotonic_ns());  // the baseline: averages since start
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::vector<ThreadCpu> rows = top.update(monotonic_ns());
  {
    std::lock_guard<std::mutex> lock(m);
    stop = true;
  }
  cv.notify_all();
  busy.join();
  idle.join();

  const auto find = [&](const char* name) {
    return std::find_if(rows.begin(), rows.end(),
                        [&](const ThreadCpu& r) { return r.s.name == name; });
  };
  const auto b = find("busy"), i = find("idle");
  ASSERT_NE(b, rows.end());
  ASSERT_NE(i, rows.end());
  EXPECT_GT(b->cpu_percent, i->cpu_percent);
  EXPECT_GT(b->s.cpu_s, i->s.cpu_s);
  EXPECT_LT(b - rows.begin(), i - rows.begin()) << "rows are sorted by cpu_percent descending";
  for (std::size_t k = 1; k < rows.size(); ++k)
    EXPECT_GE(rows[k - 1].cpu_percent, rows[k].cpu_percent);

  // The table shows both, every line the width of the header.
  const std::string table = format_top(rows);
  EXPECT_NE(table.find("busy"), std::string::npos);
  EXPECT_NE(table.find("idle"), std::string::npos);
  std::istringstream in(table);
  std::string line, header;
  std::getline(in, header);
  EXPECT_NE(header.find("TID"), std::string::npos);
  EXPECT_NE(header.find("CPU%"), std::string::npos);
  int lines = 0;
  while (std::getline(in, line)) {
    EXPECT_EQ(line.size(), header.size()) << line;
    ++lines;
  }
  EXPECT_EQ(lines, static_cast<int>(rows.size()));
}

TEST(ThreadCpu, FormatTopKeepsColumnsForHostileNames) {
  ThreadCpu r;
  r.s = {1, "ab\ncd\x1b[2J", "other", 0, 0, 1.5};
  ThreadCpu wide;
  wide.s = {4194303, "fifteen-chars-x", "deadline", 99, -20, 12345678.9};
  wide.cpu_percent = 100.0;
  const std::string t = format_top({r, wide});
  EXPECT_EQ(t.find('\x1b'), std::string::npos);
  std::istringstream in(t);
  std::string header, line;
  std::getline(in, header);
  int lines = 0;
  while (std::getline(in, line)) {
    EXPECT_EQ(line.size(), header.size()) << line;
    ++lines;
  }
  EXPECT_EQ(lines, 2) << "a newline in a name must not start a new row";
}

}  // namespace
