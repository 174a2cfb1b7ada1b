// UrgDriver against the UrgEmulator on a pty, both on one simulated clock advanced in 1 ms ticks
// (emulator poll, then driver step), the lockstep way: simulated time decides every timeout and
// stamp; the only real waits are the driver's poll() for the pty to carry bytes across.
#include "drivers/hokuyo/urg_driver.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "drivers/hokuyo/urg_emulator.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers;
using namespace nearfar::drivers::urg;
namespace fs = std::filesystem;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint32_t k24 = 1u << 24;

// Changes every scan, so that a stale or shifted scan shows.
std::uint16_t ramp(std::int64_t t_ns, int i) {
  return static_cast<std::uint16_t>(100 + 3 * i + (t_ns / kScanPeriodNs) % 7);
}
UrgEmulatorParams ramp_params() {
  UrgEmulatorParams p;
  p.range_source = [](std::int64_t t, std::span<std::uint16_t> r) {
    for (std::size_t i = 0; i < r.size(); ++i) r[i] = ramp(t, static_cast<int>(i));
  };
  return p;
}

struct Got {
  std::int64_t stamp = 0, recv = 0, taken = 0;  // taken: the emulator's scan time
  std::uint32_t device_ms = 0;
  std::uint64_t seq = 0;
  int count = 0, first_step = 0, wrong_ranges = 0;
};

struct Rig {
  std::int64_t now = 0;
  UrgEmulatorParams emu_params;
  std::unique_ptr<UrgEmulator> emu;
  std::unique_ptr<UrgDriver> drv;
  std::unique_ptr<UrgScan> scan = std::make_unique<UrgScan>();
  std::vector<Got> got;
  int read_phase_ms = 0;  // the driver steps only this far into each revolution (see below)

  explicit Rig(UrgEmulatorParams p, UrgDriverConfig c = {}) : emu_params(std::move(p)) {
    emu = std::make_unique<UrgEmulator>(emu_params);
    c.serial.path = emu_params.link_path.empty() ? emu->slave_path() : emu_params.link_path;
    drv = std::make_unique<UrgDriver>(c, [this] { return now; });
    got.reserve(1000);
  }
  void tick() {
    now += kMs;
    emu->poll(now);
    if (now / kMs % 100 >= read_phase_ms) drv->step(1);
    if (drv->take_scan(*scan)) record();
  }
  void record() {
    Got g;
    g.stamp = scan->stamp_ns;
    g.recv = scan->receive_ns;
    g.device_ms = scan->device_ms;
    g.taken =
        static_cast<std::int64_t>((scan->device_ms + k24 - emu_params.clock_offset_ms) % k24) * kMs;
    g.seq = scan->seq;
    g.count = scan->count;
    g.first_step = scan->first_step;
    for (int i = 0; i < scan->count; ++i)
      g.wrong_ranges += scan->ranges_mm[static_cast<std::size_t>(i)] !=
                        ramp(g.taken, scan->first_step - kAmin + i);
    got.push_back(g);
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
  bool streaming_within(std::int64_t ns) {
    return run_until([this] { return drv->streaming(); }, ns) >= 0;
  }
};

fs::path temp_dir(const char* name) {
  const fs::path d = fs::temp_directory_path() /
                     (std::string("nearfar_urgdrv_") + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// The driver's time from a scan's stamp to its first step, from PP's speed and resolution.
std::int64_t first_step_offset(const UrgDriver& d) {
  return std::llround(d.config().first_step * 60e9 / (d.params().scan_rpm * d.params().ares));
}

}  // namespace

TEST(UrgDriver, BringsUpASCIP11UnitThatIsSlowToAnswerAndStampsItsScans) {
  UrgEmulatorParams p = ramp_params();
  p.boot_scip11 = true;
  Rig rig(p);
  rig.emu->stall_until(700 * kMs);  // still booting: the first SCIP2.0s go unanswered
  EXPECT_EQ(rig.drv->state(), UrgState::disconnected);
  ASSERT_TRUE(rig.streaming_within(2000 * kMs)) << to_string(rig.drv->state());
  EXPECT_GE(rig.drv->stats().reply_timeouts, 1u);
  EXPECT_TRUE(rig.emu->scip2());
  EXPECT_TRUE(rig.drv->connected());
  EXPECT_EQ(rig.drv->params().amin, kAmin);
  EXPECT_EQ(rig.drv->params().amax, kAmax);
  EXPECT_EQ(rig.drv->version().serial.view(), p.serial);
  EXPECT_FALSE(rig.drv->version().quirk_seen);
  EXPECT_TRUE(rig.drv->device_clock().synced());
  EXPECT_EQ(rig.drv->device_clock().stats().syncs, 1u);

  // A real unit's scan arrives after it was taken; here the driver reads 8 ms into each
  // revolution, so that a stamp mapped late would show rather than be clamped to its arrival.
  rig.read_phase_ms = 8;
  rig.run(2000 * kMs);
  ASSERT_GE(rig.got.size(), 18u);
  const std::int64_t offset = first_step_offset(*rig.drv);
  EXPECT_GT(offset, 4 * kMs) << "step 44 at 600 rpm, 1024 steps per revolution";
  for (std::size_t k = 0; k < rig.got.size(); ++k) {
    const Got& g = rig.got[k];
    EXPECT_EQ(g.count, kSteps);
    EXPECT_EQ(g.first_step, 44);
    EXPECT_EQ(g.wrong_ranges, 0) << k;
    EXPECT_LE(g.stamp, g.recv) << k;
    EXPECT_NEAR(static_cast<double>(g.stamp - g.taken), static_cast<double>(offset), 2e6) << k;
    if (k == 0) continue;
    EXPECT_EQ(g.seq, rig.got[k - 1].seq + 1) << "every revolution, none lost";
    EXPECT_EQ(g.taken - rig.got[k - 1].taken, kScanPeriodNs);
  }
  EXPECT_EQ(rig.drv->stats().losses, 0u);
  EXPECT_EQ(rig.drv->stats().framing_errors, 0u);
  EXPECT_EQ(rig.drv->stats().bring_ups, 1u);
  EXPECT_TRUE(rig.drv->last_error().empty()) << rig.drv->last_error();
}

TEST(UrgDriver, ToleratesTheVersionQuirk) {
  UrgEmulatorParams p;
  p.vv_quirk = true;
  Rig rig(p);
  ASSERT_TRUE(rig.streaming_within(1000 * kMs));
  EXPECT_TRUE(rig.drv->version().quirk_seen);
  EXPECT_TRUE(rig.drv->version().serial_checksum_bad);
  EXPECT_EQ(rig.drv->version().serial.view(), p.serial);
  EXPECT_EQ(rig.drv->version().protocol.view(), "SCIP 2.0");
  EXPECT_EQ(rig.drv->stats().decode_errors, 0u);
  EXPECT_EQ(rig.emu->stats().requests, 17u)
      << "SCIP2.0 QT VV PP II TM0 TM1 x 8 TM2 BM MD, once each";
}

TEST(UrgDriver, StampsStayMonotonicAcrossTheDeviceClockWrap) {
  UrgEmulatorParams p = ramp_params();
  p.clock_offset_ms = k24 - 1500;  // the 24-bit clock wraps 1.5 s in
  Rig rig(p);
  rig.read_phase_ms = 8;
  rig.run(3500 * kMs);
  ASSERT_GE(rig.got.size(), 25u);
  const std::int64_t offset = first_step_offset(*rig.drv);
  bool wrapped = false;
  for (std::size_t k = 1; k < rig.got.size(); ++k) {
    const Got &a = rig.got[k - 1], &b = rig.got[k];
    wrapped = wrapped || b.device_ms < a.device_ms;
    EXPECT_GT(b.stamp, a.stamp) << k;
    EXPECT_NEAR(static_cast<double>(b.stamp - a.stamp), 100e6, 2e6) << k;
    EXPECT_NEAR(static_cast<double>(b.stamp - b.taken), static_cast<double>(offset), 2e6) << k;
  }
  EXPECT_TRUE(wrapped);
  EXPECT_EQ(rig.drv->device_clock().stats().wraps, 1u);
  EXPECT_EQ(rig.drv->stats().clock_resyncs, 0u);
  EXPECT_EQ(rig.drv->stats().losses, 0u);
}

TEST(UrgDriver, GarbageAndACorruptBlockAreCountedAndStreamingGoesOn) {
  Rig rig(ramp_params());
  ASSERT_TRUE(rig.streaming_within(1000 * kMs));
  rig.run(300 * kMs);
  const std::uint64_t before = rig.drv->stats().scans;
  rig.emu->inject_garbage("\x01\x7fjunk\nmore junk\n\n");
  rig.run(200 * kMs);
  rig.emu->corrupt_next_scan_block();
  rig.run(500 * kMs);
  // A well-formed scan, but not the one asked for (another tag and steps): a stale reply.
  std::string stale = "MD0100010400000;x7\n99b\n";
  std::array<char, 4> ts{};
  scip::encode_chars(12345, ts);
  stale += std::string(ts.data(), 4) + scip::checksum({ts.data(), 4}) + "\n";
  std::array<char, 15> values{};
  for (int i = 0; i < 5; ++i) scip::encode_chars(777, std::span(values.data() + 3 * i, 3));
  stale += std::string(values.data(), values.size()) + scip::checksum({values.data(), 15}) + "\n\n";
  const std::uint64_t ignored = rig.drv->stats().ignored_replies;
  rig.emu->inject_garbage(stale);
  rig.run(500 * kMs);
  EXPECT_EQ(rig.drv->stats().ignored_replies, ignored + 1);
  for (const Got& g : rig.got) EXPECT_EQ(g.count, kSteps);
  const UrgStats& s = rig.drv->stats();
  EXPECT_EQ(s.checksum_errors, 1u);
  EXPECT_GE(s.framing_errors, 2u) << "the garbage and the bad block";
  EXPECT_EQ(rig.drv->parse_errors()[scip::Error::kBadLineChecksum], 1u);
  EXPECT_GE(rig.drv->parse_errors()[scip::Error::kBadEcho], 1u);
  EXPECT_EQ(s.scans - before, 11u) << "12 revolutions, one scan lost to its bad sum";
  EXPECT_TRUE(rig.drv->streaming());
  EXPECT_EQ(s.losses, 0u);
  for (const Got& g : rig.got) EXPECT_EQ(g.wrong_ranges, 0);
  EXPECT_NE(rig.drv->last_error().find("checksum"), std::string_view::npos)
      << rig.drv->last_error();
}

TEST(UrgDriver, HardwareTroubleIsCountedAndDescribedAndResumedGoesOn) {
  Rig rig(ramp_params());
  ASSERT_TRUE(rig.streaming_within(1000 * kMs));
  // What a unit sends in place of a scan when its laser or motor fails, then on recovery.
  auto status_reply = [&](const std::string& code) {
    return "MD0044072501000;" + std::string(rig.drv->request_tag()) + "\n" + code +
           scip::checksum(code) + "\n\n";
  };
  rig.emu->inject_garbage(status_reply("52"));
  rig.run(150 * kMs);
  EXPECT_EQ(rig.drv->stats().status_errors, 1u);
  EXPECT_EQ(rig.drv->stats().hardware_errors, 1u);
  EXPECT_NE(rig.drv->last_error().find("MD status 52 (hardware trouble)"), std::string_view::npos)
      << rig.drv->last_error();
  rig.emu->inject_garbage(status_reply("98"));
  const std::uint64_t scans = rig.drv->stats().scans;
  rig.run(500 * kMs);
  EXPECT_EQ(rig.drv->stats().resumed, 1u);
  EXPECT_GE(rig.drv->stats().scans - scans, 4u);
  EXPECT_TRUE(rig.drv->streaming());
  EXPECT_EQ(rig.drv->stats().losses, 0u);
}

TEST(UrgDriver, AStallLongerThanTheScanTimeoutReconnects) {
  UrgDriverConfig c;
  c.scan_timeout_ns = 500 * kMs;
  c.reply_timeout_ns = 200 * kMs;
  Rig rig(ramp_params(), c);
  ASSERT_TRUE(rig.streaming_within(1000 * kMs));
  rig.run(300 * kMs);
  const std::int64_t stall_end = rig.now + 1500 * kMs;
  rig.emu->stall_until(stall_end);
  ASSERT_GE(rig.run_until([&] { return !rig.drv->connected(); }, 1000 * kMs), 0);
  const std::int64_t silent = rig.now - rig.got.back().recv;
  EXPECT_GT(silent, 500 * kMs) << "not before the scan timeout";
  EXPECT_LE(silent, 510 * kMs);
  EXPECT_EQ(rig.drv->stats().scan_timeouts, 1u);
  EXPECT_EQ(rig.drv->stats().losses, 1u);
  EXPECT_NE(rig.drv->last_error().find("no scan"), std::string_view::npos);
  ASSERT_TRUE(rig.streaming_within(3000 * kMs)) << to_string(rig.drv->state());
  EXPECT_GE(rig.now, stall_end);
  EXPECT_EQ(rig.drv->stats().bring_ups, 2u);
  EXPECT_EQ(rig.drv->device_clock().stats().syncs, 2u);
  const std::size_t n = rig.got.size();
  rig.run(500 * kMs);
  EXPECT_GE(rig.got.size() - n, 4u) << "scanning again";
  EXPECT_EQ(rig.drv->stats().losses, 1u) << "SCIP2.0 is resent, never given up on";
}

TEST(UrgDriver, UnplugIsReportedAndReplugStreamsAgainWithinTwoSeconds) {
  const fs::path dir = temp_dir("replug");
  UrgEmulatorParams p = ramp_params();
  p.link_path = (dir / "ttyACM-urg").string();
  {
    Rig rig(p);
    ASSERT_TRUE(rig.streaming_within(1000 * kMs));
    rig.run(300 * kMs);
    const std::uint64_t seq_before = rig.got.back().seq;
    rig.emu->unplug();
    EXPECT_GE(rig.run_until([&] { return !rig.drv->connected(); }, 100 * kMs), 0);
    EXPECT_EQ(rig.drv->state(), UrgState::disconnected);
    EXPECT_EQ(rig.drv->stats().port_losses, 1u);
    EXPECT_EQ(rig.drv->stats().losses, 1u);
    EXPECT_NE(rig.drv->last_error().find("port lost"), std::string_view::npos);
    rig.run(1000 * kMs);
    EXPECT_FALSE(rig.drv->connected());
    EXPECT_GE(rig.drv->port().stats().open_failures, 2u) << "it kept trying";

    rig.emu->replug();
    const std::int64_t took = rig.run_until([&] { return rig.drv->streaming(); }, 2000 * kMs);
    ASSERT_GE(took, 0) << to_string(rig.drv->state()) << ": " << rig.drv->last_error();
    EXPECT_LE(took, 2000 * kMs);
    rig.run(300 * kMs);
    ASSERT_GT(rig.got.back().seq, seq_before);
    EXPECT_EQ(rig.got.back().wrong_ranges, 0);
    EXPECT_EQ(rig.drv->stats().bring_ups, 2u);
    EXPECT_EQ(rig.drv->stats().losses, 1u);
  }
  fs::remove_all(dir);
}

TEST(UrgDriver, StepsTheUnitCannotScanAreRejectedAtPP) {
  for (const auto& [first, last, name, value] :
       {std::tuple{10, 725, "first_step", "10"}, std::tuple{44, 800, "last_step", "800"}}) {
    UrgDriverConfig c;
    c.first_step = first;
    c.last_step = last;
    Rig rig(UrgEmulatorParams{}, c);
    EXPECT_GE(rig.run_until([&] { return rig.drv->state() == UrgState::config_error; }, 1000 * kMs),
              0);
    const std::string e(rig.drv->last_error());
    EXPECT_NE(e.find(name), std::string::npos) << e;
    EXPECT_NE(e.find(value), std::string::npos) << e;
    EXPECT_NE(e.find("44..725"), std::string::npos) << e;
    EXPECT_FALSE(rig.drv->connected());
    rig.run(200 * kMs);
    EXPECT_EQ(rig.drv->state(), UrgState::config_error) << "stays";
    EXPECT_FALSE(rig.emu->laser_on());
  }
  UrgDriverConfig c;
  c.serial.path = "/dev/null";
  c.first_step = 500;
  c.last_step = 400;
  EXPECT_THROW(UrgDriver(c, {}), std::invalid_argument);
  c = {};
  c.serial.path = "/dev/null";
  c.tm_samples = 0;
  try {
    UrgDriver d(c, {});
    ADD_FAILURE() << "accepted tm_samples 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tm_samples"), std::string::npos) << e.what();
  }
}

TEST(UrgDriver, StepDoesNotAllocateWhileStreamingNorWhileReconnecting) {
  ASSERT_EQ(probe_news(), 2) << "the allocation probe counts";
  UrgDriverConfig c;
  c.scan_timeout_ns = 400 * kMs;
  c.reply_timeout_ns = 200 * kMs;
  Rig rig(ramp_params(), c);
  ASSERT_TRUE(rig.streaming_within(1000 * kMs));
  Allocations total;
  auto probed_ticks = [&](std::int64_t ns) {
    for (const std::int64_t end = rig.now + ns; rig.now < end;) {
      rig.now += kMs;
      rig.emu->poll(rig.now);
      const Allocations a = count_allocations([&] {
        rig.drv->step(1);
        rig.drv->take_scan(*rig.scan);
      });
      total.news += a.news;
      total.mallocs += a.mallocs;
    }
  };
  probed_ticks(500 * kMs);
  rig.emu->inject_garbage("garbage\n\n");
  rig.emu->corrupt_next_scan_block();
  probed_ticks(500 * kMs);
  rig.emu->stall_until(rig.now + 800 * kMs);  // a scan timeout, a reconnect, a bring-up
  probed_ticks(2000 * kMs);
  EXPECT_TRUE(rig.drv->streaming());
  EXPECT_EQ(rig.drv->stats().scan_timeouts, 1u);
  EXPECT_EQ(rig.drv->stats().bring_ups, 2u);
  EXPECT_GE(rig.drv->stats().checksum_errors, 1u);
  EXPECT_EQ(total.news, 0);
  EXPECT_LE(total.mallocs, 0);
}

// The emulator as a program (tools/urg_emulator), in real time on CLOCK_MONOTONIC: the driver
// on its real clock, as on the robot. The loop bounds are guards against a hang, not timings.
TEST(UrgDriver, StreamsFromTheEmulatorProgramInRealTime) {
  const std::string bin = NEARFAR_BINARY_DIR "/tools/nearfar-urg-emulator";
  if (!fs::exists(bin)) GTEST_SKIP() << bin << " is not built (target nearfar-urg-emulator)";
  const fs::path dir = temp_dir("program");
  const std::string link = (dir / "ttyACM-urg").string();
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  std::vector<std::string> args = {bin, "--link", link, "--scip11", "--range-mm", "2345"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  for (int i = 0; i < 500 && !fs::exists(link); ++i) usleep(10'000);
  ASSERT_TRUE(fs::exists(link)) << "the program made no link";

  UrgDriverConfig c;
  c.serial.path = link;
  UrgDriver drv(c, {});
  UrgScan scan;
  std::vector<std::int64_t> stamps;
  for (int i = 0; i < 1000 && stamps.size() < 3; ++i) {
    drv.step(10);
    if (!drv.take_scan(scan)) continue;
    EXPECT_LE(scan.stamp_ns, scan.receive_ns);
    EXPECT_EQ(scan.count, kSteps);
    EXPECT_EQ(std::count(scan.ranges_mm.begin(), scan.ranges_mm.begin() + scan.count, 2345u),
              kSteps);
    stamps.push_back(scan.stamp_ns);
  }
  EXPECT_EQ(stamps.size(), 3u) << to_string(drv.state()) << ": " << drv.last_error();
  for (std::size_t k = 1; k < stamps.size(); ++k) EXPECT_GT(stamps[k], stamps[k - 1]);
  EXPECT_EQ(drv.stats().losses, 0u);

  ASSERT_EQ(kill(pid, SIGTERM), 0);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_FALSE(fs::exists(fs::symlink_status(link))) << "it removes its link";
  fs::remove_all(dir);
}
