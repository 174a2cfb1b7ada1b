// DeviceClock against a synthetic unit whose clock is known: an offset, a drift in ppm, 1 ms
// floor quantisation, 24-bit wrap, and random positive transport delays. The truth is the host
// time each scan was taken; the clock only ever sees stamps and receive times.
#include "drivers/hokuyo/time_sync.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "alloc_probe.hpp"

namespace {

using nearfar::drivers::urg::DeviceClock;
using nearfar::drivers::urg::DeviceClockConfig;
using nearfar::drivers::urg::kDeviceClockModulus;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kSec = 1000 * kMs;

// The unit: its clock reads dev0_ms at host t = 0 and gains `ppm`.
struct Unit {
  double dev0_ms = 1000.25;
  double ppm = 0.0;
  std::int64_t device_unwrapped(std::int64_t host_ns) const {
    return static_cast<std::int64_t>(
        std::floor(dev0_ms + static_cast<double>(host_ns) / 1e6 * (1.0 + ppm * 1e-6)));
  }
  std::uint32_t device_ms(std::int64_t host_ns) const {
    return static_cast<std::uint32_t>(device_unwrapped(host_ns) % kDeviceClockModulus);
  }
};

// Scans every ~100 ms (not an integer number of ms, so that the quantisation phase sweeps),
// each delayed 1.5 ms + an exponential tail of mean `jitter_ms`.
struct Stream {
  const Unit& unit;
  std::mt19937 rng{42};
  double jitter_ms = 1.0;
  std::int64_t t = 0;  // host time the next scan is taken
  std::int64_t taken = 0, recv = 0;
  std::uint32_t stamp = 0;
  void next() {
    taken = t;
    stamp = unit.device_ms(t);
    std::exponential_distribution<double> tail(1.0 / jitter_ms);
    recv = t + static_cast<std::int64_t>((1.5 + tail(rng)) * 1e6);
    t += 100'013'700;
  }
};

// n TM1 round trips from host time `at`, delays up to 2 ms either way, one of them quick.
void sync(DeviceClock& clock, const Unit& unit, std::int64_t at, int n = 8, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::int64_t> delay(200'000, 2 * kMs);
  clock.begin_sync();
  for (int i = 0; i < n; ++i) {
    const std::int64_t send = at + i * 5 * kMs;
    const std::int64_t up = i == n / 2 ? 100'000 : delay(rng);
    const std::int64_t down = i == n / 2 ? 100'000 : delay(rng);
    ASSERT_TRUE(clock.add_sync_sample(send, send + up + down, unit.device_ms(send + up)));
  }
  ASSERT_TRUE(clock.finish_sync());
}

}  // namespace

TEST(UrgTimeSync, TheAnchorIsTheMidpointOfTheQuickestRoundTrip) {
  DeviceClock clock;
  std::int64_t stamp = -1;
  EXPECT_FALSE(clock.observe(100, 5 * kMs, 0, stamp)) << "not synced";
  EXPECT_FALSE(clock.finish_sync()) << "no samples";
  EXPECT_FALSE(clock.add_sync_sample(10 * kMs, 9 * kMs, 5)) << "received before it was sent";

  clock.begin_sync();
  // (send, recv, device): round trips of 10, 1 and 8 ms; only the 1 ms one pins the offset.
  ASSERT_TRUE(clock.add_sync_sample(0, 10 * kMs, 1007));
  ASSERT_TRUE(clock.add_sync_sample(20 * kMs, 21 * kMs, 1020));
  ASSERT_TRUE(clock.add_sync_sample(40 * kMs, 48 * kMs, 1041));
  ASSERT_TRUE(clock.finish_sync());
  EXPECT_EQ(clock.stats().sync_rtt_ns, 1 * kMs);
  const std::int64_t mid = 20 * kMs + kMs / 2;

  ASSERT_TRUE(clock.observe(1120, 130 * kMs, 0, stamp));
  EXPECT_EQ(stamp, mid + 100 * kMs) << "100 device ms after the anchor's reading";
  ASSERT_TRUE(clock.observe(1220, 235 * kMs, 4 * kMs, stamp));
  EXPECT_EQ(stamp, mid + 200 * kMs + 4 * kMs) << "plus the event's offset after the stamp";
  EXPECT_DOUBLE_EQ(clock.drift_ppm(), 0.0);
  EXPECT_FALSE(clock.rate_fitted());
}

TEST(UrgTimeSync, AStampIsNeverAfterItsReceiveTimeNorBeforeThePreviousOne) {
  // A TM exchange whose reply dawdled 20 ms maps every reading 10 ms late, later than many scans
  // arrive; and a first-step offset pushes further.
  Unit unit;
  DeviceClock clock;
  clock.begin_sync();
  ASSERT_TRUE(clock.add_sync_sample(0, 20 * kMs, unit.device_ms(0)));
  ASSERT_TRUE(clock.finish_sync());
  Stream s{unit};
  s.t = 50 * kMs;
  std::int64_t prev = 0, stamp = 0;
  for (int k = 0; k < 600; ++k) {
    s.next();
    ASSERT_TRUE(clock.observe(s.stamp, s.recv, k % 2 ? 60 * kMs : 0, stamp));
    ASSERT_LE(stamp, s.recv) << k;
    ASSERT_GE(stamp, prev) << k;
    prev = stamp;
  }
  EXPECT_GT(clock.stats().clamped_late, 0u) << "the clamp was needed";
  EXPECT_LT(clock.scan_latency_ns(), 0) << "the anchor is later than the scans' arrival";
}

TEST(UrgTimeSync, MappingIsContinuousAcrossThe24BitWrap) {
  Unit unit;
  unit.dev0_ms = kDeviceClockModulus - 5000.5;  // wraps 5 s in
  DeviceClock clock;
  sync(clock, unit, 0);
  Stream s{unit};
  s.t = 100 * kMs;
  std::int64_t prev = 0, stamp = 0, worst = 0;
  bool wrapped = false;
  std::uint32_t last_stamp = 0;
  for (int k = 0; k < 200; ++k) {
    s.next();
    wrapped = wrapped || s.stamp < last_stamp;
    last_stamp = s.stamp;
    ASSERT_TRUE(clock.observe(s.stamp, s.recv, 0, stamp)) << k;
    if (k > 0) {
      EXPECT_GT(stamp, prev) << k;
      EXPECT_NEAR(static_cast<double>(stamp - prev), 100.0137e6, 3e6) << k;
    }
    worst = std::max(worst, std::abs(stamp - s.taken));
    prev = stamp;
  }
  EXPECT_TRUE(wrapped) << "the stream crossed 2^24";
  EXPECT_EQ(clock.stats().wraps, 1u);
  EXPECT_GT(clock.last_device_ms_unwrapped(), static_cast<std::int64_t>(kDeviceClockModulus));
  EXPECT_LT(worst, 3 * kMs);
  EXPECT_EQ(clock.stats().resets, 0u);
}

class UrgTimeSyncDrift : public ::testing::TestWithParam<double> {};

TEST_P(UrgTimeSyncDrift, IsEstimatedWithinAFewPpmAfterFiveMinutes) {
  Unit unit;
  unit.ppm = GetParam();
  DeviceClock clock;
  sync(clock, unit, 0);
  Stream s{unit};
  s.t = 200 * kMs;
  std::int64_t stamp = 0, worst_late = 0;
  while (s.t < 300 * kSec) {
    s.next();
    ASSERT_TRUE(clock.observe(s.stamp, s.recv, 0, stamp));
    ASSERT_LE(stamp, s.recv);
    if (s.t > 240 * kSec) worst_late = std::max(worst_late, std::abs(stamp - s.taken));
  }
  ASSERT_TRUE(clock.rate_fitted());
  EXPECT_NEAR(clock.drift_ppm(), unit.ppm, 3.0);
  // Untracked, 100 ppm over 5 min would be 30 ms off by now.
  EXPECT_LT(worst_late, 3 * kMs) << "stamps over the last minute";
  EXPECT_EQ(clock.stats().rejected_fits, 0u);

  // A re-sync (a reconnect) starts a new window but keeps the crystal's rate.
  sync(clock, unit, s.t + 50 * kMs, 8, 7);
  EXPECT_TRUE(clock.rate_fitted());
  EXPECT_NEAR(clock.drift_ppm(), unit.ppm, 3.0);
  EXPECT_EQ(clock.window_span_ms(), 0);
}

INSTANTIATE_TEST_SUITE_P(Ppm, UrgTimeSyncDrift, ::testing::Values(-100.0, -37.0, 0.0, 61.0, 100.0));

TEST(UrgTimeSync, AClockThatJumpsBackIsAResetAndAsksForAResync) {
  Unit unit;
  unit.dev0_ms = 3'600'000.0;  // an hour after power-on
  DeviceClock clock;
  sync(clock, unit, 0);
  Stream s{unit};
  s.t = 100 * kMs;
  std::int64_t stamp = 0;
  for (int k = 0; k < 50; ++k) {
    s.next();
    ASSERT_TRUE(clock.observe(s.stamp, s.recv, 0, stamp));
  }
  // Power cycle: two seconds later the clock reads 300 ms.
  Unit rebooted;
  rebooted.dev0_ms = 300.0 - static_cast<double>(s.t + 2 * kSec) / 1e6;
  Stream r{rebooted};
  r.t = s.t + 2 * kSec;
  r.next();
  std::int64_t untouched = 12345;
  EXPECT_FALSE(clock.observe(r.stamp, r.recv, 0, untouched));
  EXPECT_EQ(untouched, 12345);
  EXPECT_TRUE(clock.resync_requested());
  EXPECT_FALSE(clock.synced());
  EXPECT_EQ(clock.stats().resets, 1u);
  r.next();
  EXPECT_FALSE(clock.observe(r.stamp, r.recv, 0, stamp)) << "no mapping until re-synced";

  sync(clock, rebooted, r.t);
  EXPECT_FALSE(clock.resync_requested());
  r.t += 100 * kMs;
  r.next();
  ASSERT_TRUE(clock.observe(r.stamp, r.recv, 0, stamp));
  EXPECT_NEAR(static_cast<double>(stamp - r.taken), 0.0, 3e6);
  EXPECT_GT(stamp, 0);
}

TEST(UrgTimeSync, AheadOfTheHostIsAResetButGapsAndLateScansAreNot) {
  Unit unit;
  DeviceClock clock;
  sync(clock, unit, 0);
  Stream s{unit};
  s.t = 100 * kMs;
  std::int64_t stamp = 0;
  for (int k = 0; k < 30; ++k) {
    s.next();
    ASSERT_TRUE(clock.observe(s.stamp, s.recv, 0, stamp));
  }
  // 30 s of scans never observed (the host was busy), then a late one: not a reset.
  s.t += 30 * kSec;
  s.next();
  ASSERT_TRUE(clock.observe(s.stamp, s.recv + 400 * kMs, 0, stamp));
  EXPECT_NEAR(static_cast<double>(stamp - s.taken), 0.0, 3e6);
  // A gap longer than the 24-bit period: the host's elapsed time counts the wrap.
  s.t += 5 * 3600 * kSec;
  s.next();
  ASSERT_TRUE(clock.observe(s.stamp, s.recv, 0, stamp));
  EXPECT_EQ(clock.stats().wraps, 1u);
  EXPECT_NEAR(static_cast<double>(stamp - s.taken), 0.0, 3e6);
  // A stamp a little before the last one (out of order): mapped, not a reset, and not before
  // the stamp before it.
  const std::int64_t before = stamp;
  ASSERT_TRUE(clock.observe(s.stamp - 50, s.recv + kMs, 0, stamp));
  EXPECT_EQ(clock.stats().resets, 0u);
  EXPECT_EQ(stamp, before);
  EXPECT_EQ(clock.stats().clamped_back, 1u);
  // Ten seconds of device time in 100 ms of host time: not this clock any more.
  s.next();
  EXPECT_FALSE(clock.observe((s.stamp + 10'000) % kDeviceClockModulus, s.recv, 0, stamp));
  EXPECT_TRUE(clock.resync_requested());
}

TEST(UrgTimeSync, RejectsABadConfigNamingTheParameter) {
  auto message = [](DeviceClockConfig c) -> std::string {
    try {
      DeviceClock clock(c);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  DeviceClockConfig c;
  c.segment_ms = 0;
  EXPECT_NE(message(c).find("segment_ms"), std::string::npos) << message(c);
  c = {};
  c.window_segments = 1;
  EXPECT_NE(message(c).find("window_segments"), std::string::npos);
  c = {};
  c.min_fit_span_ms = 10;
  EXPECT_NE(message(c).find("min_fit_span_ms"), std::string::npos);
  c = {};
  c.max_drift_ppm = 0.0;
  EXPECT_NE(message(c).find("max_drift_ppm"), std::string::npos);
  c = {};
  c.reset_tolerance_ms = 0;
  EXPECT_NE(message(c).find("reset_tolerance_ms"), std::string::npos);
  c = {};
  c.max_sync_samples = 0;
  EXPECT_NE(message(c).find("max_sync_samples"), std::string::npos);
  EXPECT_EQ(message(DeviceClockConfig{}), "");
}

TEST(UrgTimeSync, SyncAndObserveDoNotAllocate) {
  ASSERT_EQ(probe_news(), 2) << "the allocation probe counts";
  Unit unit;
  unit.ppm = 80.0;
  DeviceClockConfig cfg;
  cfg.window_segments = 50;  // so that the ring fills and slides within the run
  cfg.min_fit_span_ms = 20'000;
  DeviceClock clock(cfg);
  Stream s{unit};
  std::int64_t stamp = 0;
  const Allocations a = count_allocations([&] {
    clock.begin_sync();
    for (int i = 0; i < 40; ++i)
      clock.add_sync_sample(i * kMs, i * kMs + 500'000, unit.device_ms(i * kMs));
    clock.finish_sync();
    s.t = 100 * kMs;
    for (int k = 0; k < 1000; ++k) {
      s.next();
      clock.observe(s.stamp, s.recv, 0, stamp);
    }
  });
  EXPECT_EQ(a.news, 0);
  EXPECT_LE(a.mallocs, 0);
  EXPECT_TRUE(clock.rate_fitted());
  EXPECT_NEAR(clock.drift_ppm(), 80.0, 10.0);
}

TEST(UrgTimeSync, ProductDifferenceSignIsExactBeyond64Bits) {
  using nearfar::drivers::urg::sign_of_product_difference;
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  // 3037000500^2 overflows int64 and exceeds 3037000499 * 3037000501 by exactly one.
  EXPECT_EQ(sign_of_product_difference(3037000500, 3037000500, 3037000499, 3037000501), 1);
  EXPECT_EQ(sign_of_product_difference(3037000499, 3037000501, 3037000500, 3037000500), -1);
  EXPECT_EQ(sign_of_product_difference(-3037000500, 3037000500, -3037000499, 3037000501), -1);
  EXPECT_EQ(sign_of_product_difference(kMin, kMin, kMax, kMax), 1);  // 2^126 > (2^63 - 1)^2
  EXPECT_EQ(sign_of_product_difference(kMin, kMax, kMax, kMin), 0);
  EXPECT_EQ(sign_of_product_difference(0, kMin, -1, 1), 1);
  EXPECT_EQ(sign_of_product_difference(0, 5, 0, -7), 0);
  EXPECT_EQ(sign_of_product_difference(-2, 3, -3, 2), 0);
#if defined(__SIZEOF_INT128__)
  std::mt19937_64 rng(7);
  for (int i = 0; i < 20000; ++i) {
    std::int64_t v[4];
    for (auto& x : v) x = static_cast<std::int64_t>(rng()) >> (1 + rng() % 40);
    const __int128 d = static_cast<__int128>(v[0]) * v[1] - static_cast<__int128>(v[2]) * v[3];
    ASSERT_EQ(sign_of_product_difference(v[0], v[1], v[2], v[3]), (d > 0) - (d < 0))
        << v[0] << " " << v[1] << " " << v[2] << " " << v[3];
  }
#endif
}
