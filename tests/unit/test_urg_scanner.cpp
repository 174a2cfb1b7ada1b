// UrgScanner (hal/linux) against the UrgEmulator on a pty: the HAL lifecycle, the conversion of
// SCIP values to REP-117 ranges, stamps, and an unplug/replug. One simulated clock, advanced in
// 1 ms ticks (emulator poll, then scanner pump), decides every timeout and stamp; the only real
// waits are the driver's poll() for the pty to carry bytes across.
#include "hal/linux/urg_scanner.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/hokuyo/urg_emulator.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar;
using drivers::urg::kAmax;
using drivers::urg::kAmin;
using drivers::urg::kScanPeriodNs;
using drivers::urg::kSteps;
using drivers::urg::UrgEmulator;
using drivers::urg::UrgEmulatorParams;
using hal::Health;
namespace fs = std::filesystem;

constexpr std::int64_t kMs = 1'000'000;
constexpr double kPi = 3.14159265358979323846;
constexpr int kAfrt = 384, kAres = 1024;  // URG-04LX: the step straight ahead, steps per turn

// The value the emulator sends for step kAmin + i of the revolution starting at t_ns. The first
// steps carry the special cases; the rest change every revolution, so a stale or mixed-up
// buffer shows.
std::uint16_t value_mm(std::int64_t t_ns, int i) {
  static constexpr std::uint16_t kSpecial[] = {0, 5, 4500, 1234, 19, 20, 4000, 4001};
  if (i < 8) return kSpecial[i];
  return static_cast<std::uint16_t>(500 + 2 * i + (t_ns / kScanPeriodNs) % 7);
}

struct Rig {
  std::int64_t now = 0;
  UrgEmulatorParams emu_params;
  std::unique_ptr<UrgEmulator> emu;
  std::unique_ptr<linux_hal::UrgScanner> scanner;
  std::unique_ptr<hal::RangeScan> scan = std::make_unique<hal::RangeScan>();

  explicit Rig(const std::string& link_path = {}, drivers::urg::UrgDriverConfig c = {}) {
    emu_params.boot_scip11 = true;
    emu_params.link_path = link_path;
    emu_params.range_source = [](std::int64_t t, std::span<std::uint16_t> r) {
      for (std::size_t i = 0; i < r.size(); ++i) r[i] = value_mm(t, static_cast<int>(i));
    };
    emu = std::make_unique<UrgEmulator>(emu_params);
    linux_hal::UrgScannerParams p;
    p.driver = c;
    p.driver.serial.path = link_path.empty() ? emu->slave_path() : link_path;
    p.range_max_m = 4.0f;
    scanner = std::make_unique<linux_hal::UrgScanner>(p, [this] { return now; });
  }
  void tick() {
    now += kMs;
    emu->poll(now);
    scanner->pump(1);
  }
  void run(std::int64_t ns) {
    for (const std::int64_t end = now + ns; now < end;) tick();
  }
  // Ticks until pred() or `ns` passed; the simulated time it took, or -1.
  std::int64_t run_until(const std::function<bool()>& pred, std::int64_t ns) {
    const std::int64_t start = now;
    while (now - start < ns) {
      if (pred()) return now - start;
      tick();
    }
    return pred() ? now - start : -1;
  }
  Health health() const { return scanner->status().health; }
  std::string detail() const { return std::string(scanner->status().detail_view()); }
};

// The whole scan against what the emulator sent for it, following REP-117.
::testing::AssertionResult converted(const hal::RangeScan& s) {
  const std::int64_t t = s.stamp_ns / kScanPeriodNs * kScanPeriodNs;  // the revolution's start
  if (s.count != kSteps) return ::testing::AssertionFailure() << "count " << s.count;
  for (int i = 0; i < s.count; ++i) {
    const float r = s.ranges[static_cast<std::size_t>(i)];
    const std::uint16_t v = value_mm(t, i);
    bool ok;
    if (v == 0 || v > 4000)
      ok = std::isinf(r) && r > 0;  // no echo, or beyond range_max: nothing there
    else if (v < 20)
      ok = std::isnan(r);  // an error code: unknown, not free
    else
      ok = std::abs(r - v * 1e-3) < 1e-6;
    if (!ok) return ::testing::AssertionFailure() << "beam " << i << ": " << v << " mm -> " << r;
  }
  return ::testing::AssertionSuccess();
}

fs::path temp_dir(const char* name) {
  const fs::path d = fs::temp_directory_path() /
                     (std::string("nearfar_urgscan_") + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(UrgScanner, LifecycleAndScansInRep117Ranges) {
  Rig rig;
  EXPECT_EQ(rig.health(), Health::unconfigured);
  rig.run(3 * kMs);
  EXPECT_EQ(rig.health(), Health::unconfigured) << "pumping alone configures nothing";
  ASSERT_TRUE(rig.scanner->configure());
  rig.tick();
  ASSERT_FALSE(rig.scanner->driver().streaming()) << "the scenario needs a bring-up in progress";
  EXPECT_EQ(rig.health(), Health::inactive);
  EXPECT_FALSE(rig.detail().empty()) << "names the bring-up step";
  EXPECT_FALSE(rig.scanner->read_latest(*rig.scan));

  ASSERT_GE(rig.run_until([&] { return rig.scanner->driver().streaming(); }, 2000 * kMs), 0)
      << rig.detail();
  rig.run(300 * kMs);
  EXPECT_EQ(rig.health(), Health::inactive) << "streaming, but not activated";
  EXPECT_FALSE(rig.scanner->read_latest(*rig.scan)) << "nothing before activate";

  ASSERT_TRUE(rig.scanner->activate());
  rig.tick();
  EXPECT_EQ(rig.health(), Health::active);
  EXPECT_TRUE(rig.scanner->recover()) << "nothing to recover from";

  std::vector<std::int64_t> stamps;
  std::uint64_t last_seq = 0;
  for (int k = 0; k < 2000 && stamps.size() < 12; ++k) {
    rig.tick();
    if (!rig.scanner->read_latest(*rig.scan)) continue;
    const hal::RangeScan& s = *rig.scan;
    EXPECT_LE(s.stamp_ns, rig.now) << "stamped in the future";
    EXPECT_GT(s.seq, last_seq);
    last_seq = s.seq;
    if (stamps.empty()) {
      EXPECT_NEAR(s.angle_min, (kAmin - kAfrt) * 2 * kPi / kAres, 1e-6);
      EXPECT_NEAR(s.angle_increment, 2 * kPi / kAres, 1e-9);
      EXPECT_NEAR(s.angle_min + (s.count - 1) * s.angle_increment,
                  (kAmax - kAfrt) * 2 * kPi / kAres, 1e-5);
      EXPECT_FLOAT_EQ(s.range_min, 0.02f);
      EXPECT_FLOAT_EQ(s.range_max, 4.0f) << "the configured limit, under the unit's 5.6 m";
      // 600 rpm, 1024 steps per revolution.
      EXPECT_NEAR(static_cast<double>(s.time_increment_ns), 60e9 / (600 * kAres), 1e3);
      EXPECT_TRUE(std::isinf(s.ranges[0]) && s.ranges[0] > 0) << "0: no echo";
      EXPECT_TRUE(std::isnan(s.ranges[1])) << "5: an error code";
      EXPECT_TRUE(std::isinf(s.ranges[2]) && s.ranges[2] > 0) << "4500 mm: beyond range_max";
      EXPECT_FLOAT_EQ(s.ranges[3], 1.234f);
      EXPECT_TRUE(std::isnan(s.ranges[4])) << "19: the last error code";
      EXPECT_FLOAT_EQ(s.ranges[5], 0.02f) << "20: the first distance";
      EXPECT_FLOAT_EQ(s.ranges[6], 4.0f) << "at range_max: still a return";
      EXPECT_TRUE(std::isinf(s.ranges[7])) << "4001 mm";
    }
    EXPECT_TRUE(converted(s)) << "scan " << stamps.size();
    stamps.push_back(s.stamp_ns);
  }
  ASSERT_EQ(stamps.size(), 12u);
  for (std::size_t k = 1; k < stamps.size(); ++k)
    EXPECT_NEAR(static_cast<double>(stamps[k] - stamps[k - 1]), 100e6, 2e6) << k;
  EXPECT_EQ(rig.scanner->status().errors, 0u);

  rig.scanner->deactivate();
  rig.run(300 * kMs);
  EXPECT_FALSE(rig.scanner->read_latest(*rig.scan));
  EXPECT_EQ(rig.health(), Health::inactive);
}

TEST(UrgScanner, UnplugIsAFaultAndReplugStreamsAgainWithinTwoSeconds) {
  const fs::path dir = temp_dir("replug");
  {
    Rig rig((dir / "ttyACM-urg").string());
    ASSERT_TRUE(rig.scanner->activate());
    ASSERT_GE(rig.run_until([&] { return rig.health() == Health::active; }, 2000 * kMs), 0)
        << rig.detail();
    std::uint64_t seq = 0;
    ASSERT_GE(rig.run_until([&] { return rig.scanner->read_latest(*rig.scan); }, 300 * kMs), 0);
    seq = rig.scan->seq;

    rig.emu->unplug();
    ASSERT_GE(rig.run_until([&] { return rig.health() == Health::fault; }, 100 * kMs), 0);
    const std::string detail = rig.detail();
    EXPECT_NE(detail.find("disconnected"), std::string::npos) << detail;
    EXPECT_NE(detail.find("port lost"), std::string::npos) << detail;
    EXPECT_GE(rig.scanner->status().errors, 1u) << "the loss is counted";
    EXPECT_FALSE(rig.scanner->recover());
    rig.scanner->read_latest(*rig.scan);  // what was published before the loss
    seq = std::max(seq, rig.scan->seq);
    int delivered = 0;
    for (int k = 0; k < 1000; ++k) {
      rig.tick();
      delivered += rig.scanner->read_latest(*rig.scan);
    }
    EXPECT_EQ(delivered, 0) << "nothing while the unit is gone";
    EXPECT_EQ(rig.health(), Health::fault) << "still, while it is gone";
    EXPECT_FALSE(rig.scanner->recover());

    rig.emu->replug();
    const std::int64_t took = rig.run_until(
        [&] { return rig.health() == Health::active && rig.scanner->read_latest(*rig.scan); },
        2000 * kMs);
    ASSERT_GE(took, 0) << rig.detail();
    EXPECT_GT(rig.scan->seq, seq) << "a new scan";
    EXPECT_TRUE(converted(*rig.scan));
    EXPECT_TRUE(rig.scanner->recover());
    ASSERT_GE(rig.run_until([&] { return rig.scanner->read_latest(*rig.scan); }, 300 * kMs), 0)
        << "and they keep coming";
  }
  fs::remove_all(dir);
}

TEST(UrgScanner, StepsTheUnitCannotScanAreAFaultNamingThem) {
  drivers::urg::UrgDriverConfig c;
  c.first_step = 10;
  Rig rig({}, c);
  ASSERT_TRUE(rig.scanner->activate());
  ASSERT_GE(rig.run_until([&] { return rig.health() == Health::fault; }, 2000 * kMs), 0);
  EXPECT_NE(rig.detail().find("first_step"), std::string::npos) << rig.detail();
  EXPECT_FALSE(rig.scanner->recover());
  EXPECT_FALSE(rig.scanner->read_latest(*rig.scan));
}

TEST(UrgScanner, BadParametersThrowNamingThem) {
  linux_hal::UrgScannerParams p;
  p.driver.serial.path = "/dev/null";
  for (const float bad : {0.f, -1.f, std::nanf("")}) {
    p.range_max_m = bad;
    try {
      linux_hal::UrgScanner s(p, {});
      ADD_FAILURE() << "accepted range_max_m " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("range_max_m"), std::string::npos) << e.what();
    }
  }
  p.range_max_m = 4.f;
  p.driver.tm_samples = 0;
  EXPECT_THROW(linux_hal::UrgScanner(p, {}), std::invalid_argument);
}

TEST(UrgScanner, PumpAndReadDoNotAllocateOnceStreaming) {
  ASSERT_EQ(probe_news(), 2) << "the allocation probe counts";
  Rig rig;
  ASSERT_TRUE(rig.scanner->activate());
  ASSERT_GE(rig.run_until([&] { return rig.health() == Health::active; }, 2000 * kMs), 0);
  Allocations total;
  int scans = 0;
  for (const std::int64_t end = rig.now + 1000 * kMs; rig.now < end;) {
    rig.now += kMs;
    rig.emu->poll(rig.now);
    const Allocations a = count_allocations([&] {
      rig.scanner->pump(1);
      scans += rig.scanner->read_latest(*rig.scan);
      rig.scanner->status();
    });
    total.news += a.news;
    total.mallocs += a.mallocs;
  }
  EXPECT_GE(scans, 9);
  EXPECT_EQ(total.news, 0);
  EXPECT_LE(total.mallocs, 0);
}

}  // namespace
