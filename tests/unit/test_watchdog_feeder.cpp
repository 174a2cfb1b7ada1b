// WatchdogFeeder: when the supervisor may send WATCHDOG=1. A simulated loop (a heartbeat stamp
// and a tick counter) and a supervisor polling every 5 ms, all on a simulated clock.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "firmware/service/watchdog_feeder.hpp"

using namespace nearfar::firmware::service;

#include "alloc_probe.hpp"

namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kPoll = 5 * kMs;  // the supervisor's check period

// The loop as the supervisor sees it, and the supervisor's polling.
struct Rig {
  WatchdogFeeder feeder;
  std::int64_t now = 0;
  std::int64_t last_beat = 0;
  std::uint64_t ticks = 0;
  std::vector<std::int64_t> feeds;  // times should_feed said yes

  explicit Rig(WatchdogFeederParams p) : feeder(p) {}

  // Runs the supervisor until `until`; the loop ticks every 10 ms if `loop_ticks`, and stamps
  // its heartbeat if `loop_stamps` (a loop stuck in a path that still stamps does not tick).
  void run(std::int64_t until, bool loop_ticks, bool loop_stamps) {
    while (now + kPoll <= until) {
      now += kPoll;
      if (now % (10 * kMs) == 0) {
        if (loop_ticks) ++ticks;
        if (loop_stamps) last_beat = now;
      }
      if (feeder.should_feed(now, last_beat, ticks)) feeds.push_back(now);
    }
  }
  std::size_t feeds_after(std::int64_t t) const {
    std::size_t n = 0;
    for (std::int64_t f : feeds) n += f > t;
    return n;
  }
};

WatchdogFeederParams params() {
  return {100 * kMs, 50 * kMs};  // WATCHDOG_USEC = 200 ms; the loop's heartbeat timeout
}

}  // namespace

TEST(WatchdogFeeder, FeedsEveryPeriodWhileTheLoopTicks) {
  Rig r(params());
  EXPECT_FALSE(r.feeder.should_feed(0, 0, 0));  // the first call takes the baseline
  r.run(1000 * kMs, true, true);
  ASSERT_GE(r.feeds.size(), 2u);
  EXPECT_EQ(r.feeds.front(), 100 * kMs);  // one period after the baseline
  for (std::size_t i = 1; i < r.feeds.size(); ++i) {
    EXPECT_GE(r.feeds[i] - r.feeds[i - 1], r.feeder.params().period_ns);
    EXPECT_LT(r.feeds[i] - r.feeds[i - 1], r.feeder.params().period_ns + kPoll);
  }
  EXPECT_EQ(r.feeder.fed(), r.feeds.size());
  EXPECT_EQ(r.feeder.withheld(), 0u);
  // Between the baseline and 1 s: a feed per period, never more.
  EXPECT_EQ(r.feeds.size(), static_cast<std::size_t>(1000 * kMs / r.feeder.params().period_ns));
}

TEST(WatchdogFeeder, FrozenLoopStopsFeedingAndCountsWithheldPeriods) {
  Rig r(params());
  r.feeder.should_feed(0, 0, 0);
  r.run(1000 * kMs, true, true);
  const std::size_t before = r.feeds.size();
  const std::int64_t frozen_at = r.now;
  r.run(3000 * kMs, false, false);  // frozen: no ticks, no heartbeat
  // At most one more feed, for ticks made before the freeze, and only while the stamp is young.
  for (std::size_t i = before; i < r.feeds.size(); ++i)
    EXPECT_LT(r.feeds[i] - frozen_at, r.feeder.params().loop_timeout_ns);
  EXPECT_LE(r.feeds.size() - before, 1u);
  EXPECT_EQ(r.feeder.fed(), r.feeds.size());
  // Withheld once per period of the 2 s freeze (give or take the one at its edges).
  const auto periods = static_cast<std::uint64_t>(2000 * kMs / r.feeder.params().period_ns);
  EXPECT_GE(r.feeder.withheld(), periods - 1);
  EXPECT_LE(r.feeder.withheld(), periods);
}

TEST(WatchdogFeeder, StampingWithoutTickingIsNotAlive) {
  Rig r(params());
  r.feeder.should_feed(0, 0, 0);
  r.run(500 * kMs, true, true);
  const std::uint64_t fed = r.feeder.fed();
  ASSERT_GT(fed, 0u);
  const std::int64_t stuck_at = r.now;
  r.run(1500 * kMs, false, true);  // the heartbeat stays young, the counter does not move
  EXPECT_LE(r.feeder.fed() - fed, 1u);
  EXPECT_EQ(r.feeds_after(stuck_at + r.feeder.params().period_ns), 0u);
  EXPECT_GE(r.feeder.withheld(), 8u);
}

// A clock step can leave a stamp that looks stale while the loop ticks; without a young stamp
// the feeder does not take the ticks alone as proof either.
TEST(WatchdogFeeder, TickingWithAStaleHeartbeatIsNotAlive) {
  Rig r(params());
  r.feeder.should_feed(0, 0, 0);
  r.run(500 * kMs, true, true);
  const std::int64_t stale_from = r.now;
  r.run(1500 * kMs, true, false);
  EXPECT_EQ(r.feeds_after(stale_from + r.feeder.params().loop_timeout_ns), 0u);
  EXPECT_GT(r.feeder.withheld(), 0u);
}

TEST(WatchdogFeeder, FeedingResumesAtOnceWhenTheLoopResumes) {
  Rig r(params());
  r.feeder.should_feed(0, 0, 0);
  r.run(1000 * kMs, true, true);
  r.run(2000 * kMs, false, false);
  const std::uint64_t fed_frozen = r.feeder.fed();
  const std::uint64_t withheld = r.feeder.withheld();
  ASSERT_GT(withheld, 0u);
  const std::int64_t resumed_at = r.now;
  r.run(3000 * kMs, true, true);
  ASSERT_GT(r.feeder.fed(), fed_frozen);
  // Feeding was due all along, so the first alive poll (the first tick) feeds.
  EXPECT_LE(r.feeds[fed_frozen] - resumed_at, 10 * kMs);
  EXPECT_EQ(r.feeder.withheld(), withheld);  // no more withholding once alive
  EXPECT_GE(r.feeder.fed() - fed_frozen, 9u);
}

TEST(WatchdogFeeder, AClockSteppedBackDoesNotPostponeFeeding) {
  WatchdogFeeder f(params());
  f.should_feed(10'000 * kMs, 10'000 * kMs, 0);
  EXPECT_TRUE(f.should_feed(10'100 * kMs, 10'100 * kMs, 10));
  // The clock goes back by 5 s: the loop's new stamps and ticks prove it alive, so the feeder
  // feeds rather than wait 5 s for "a period since the last feed".
  EXPECT_TRUE(f.should_feed(5'000 * kMs, 5'000 * kMs, 11));
  EXPECT_FALSE(f.should_feed(5'005 * kMs, 5'005 * kMs, 12));  // and then the period again
  EXPECT_TRUE(f.should_feed(5'100 * kMs, 5'100 * kMs, 20));
  EXPECT_EQ(f.fed(), 3u);
}

TEST(WatchdogFeeder, ParamsFromWatchdogUsecAreHalfThePeriod) {
  const WatchdogFeederParams p = watchdog_feeder_params(3'000'000, 100 * kMs);
  EXPECT_EQ(p.period_ns, 1500 * kMs);
  EXPECT_EQ(p.loop_timeout_ns, 100 * kMs);
  EXPECT_GT(watchdog_feeder_params(std::numeric_limits<std::int64_t>::max(), 1).period_ns, 0);
  EXPECT_THROW(watchdog_feeder_params(0, 100 * kMs), std::invalid_argument);
  EXPECT_THROW(watchdog_feeder_params(-1, 100 * kMs), std::invalid_argument);
}

TEST(WatchdogFeeder, BadParametersThrowNamingTheParameter) {
  auto message = [](WatchdogFeederParams p) -> std::string {
    try {
      WatchdogFeeder f(p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message({0, 50 * kMs}).find("period_ns"), std::string::npos);
  EXPECT_NE(message({-1, 50 * kMs}).find("period_ns"), std::string::npos);
  EXPECT_NE(message({100 * kMs, 0}).find("loop_timeout_ns"), std::string::npos);
  EXPECT_NE(message({100 * kMs, -5}).find("loop_timeout_ns"), std::string::npos);
  EXPECT_EQ(message({1, 1}), "");
}

TEST(WatchdogFeeder, ShouldFeedAllocatesNothing) {
  Rig r(params());
  ASSERT_EQ(probe_news(), 2);  // the counter itself works
  std::uint64_t fed = 0;
  const Allocations a = count_allocations([&] {
    std::int64_t now = 0;
    for (std::uint64_t i = 0; i < 1000; ++i) {
      now += kPoll;
      fed += r.feeder.should_feed(now, i < 500 ? now : 0, i < 500 ? i : 500);
    }
  });
  EXPECT_GT(fed, 0u);
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
  EXPECT_GT(r.feeder.withheld(), 0u);
}
