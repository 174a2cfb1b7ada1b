// The URG-04LX emulator, seen the way the driver will see it: a SerialPort on its pty slave,
// requests from the codec's encoders, replies through the codec's ReplyParser and decoders.
// Time is the injected now_ns; the only waits are for the pty to carry bytes across.
#include "drivers/hokuyo/urg_emulator.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "drivers/hokuyo/scip_codec.hpp"
#include "drivers/serial/serial_port.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers;
using namespace nearfar::drivers::scip;
using urg::UrgEmulator;
using urg::UrgEmulatorParams;
namespace fs = std::filesystem;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint32_t k24 = 1u << 24;

using OnReply = std::function<void(const Reply&)>;

struct Rig {
  UrgEmulator emu;
  SerialPort port;
  ReplyParser parser;
  std::vector<Error> errors;
  std::int64_t now = 0;

  explicit Rig(const UrgEmulatorParams& p, std::string path = {})
      : emu(p), port(SerialConfig{path.empty() ? emu.slave_path() : path, 115200}) {
    std::string why;
    if (!port.open(0, &why)) throw std::runtime_error(why);
  }
  void send(const Request& r) {
    const auto* b = reinterpret_cast<const std::uint8_t*>(r.bytes.data());
    ASSERT_EQ(port.write({b, r.size}, 100).bytes, r.size);
  }
  void send_raw(std::string_view s) {
    port.write({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}, 100);
  }
  // Polls the emulator at `now` and feeds what the port reads to the parser, until `want`
  // replies came or `tries` rounds passed (the pty hands bytes over asynchronously).
  int pump(int want, const OnReply& on, int tries = 200) {
    int got = 0;
    std::array<std::uint8_t, 4096> buf{};
    for (int i = 0; i < tries && got < want; ++i) {
      emu.poll(now);
      const IoResult r = port.read(buf, 10);
      std::string_view bytes(reinterpret_cast<const char*>(buf.data()), r.bytes);
      while (!bytes.empty()) {
        const ReplyParser::Result res = parser.feed(bytes);
        bytes.remove_prefix(res.consumed);
        if (res.event == ReplyParser::Event::kReply) {
          ++got;
          on(parser.reply());
        } else if (res.event == ReplyParser::Event::kError) {
          errors.push_back(res.error);
        }
      }
    }
    return got;
  }
  // One request, one reply expected.
  int ask(const Request& r, const OnReply& on) {
    send(r);
    return pump(1, on);
  }
  StatusKind status_of(const Request& r) {
    StatusKind k = StatusKind::kOther;
    EXPECT_EQ(ask(r, [&](const Reply& rep) { k = rep.status.kind; }), 1) << r.view();
    return k;
  }
};

std::string code(const Reply& r) {
  return {r.status.code[0], r.status.code[1]};
}

// A ramp that changes every scan, so a wrong step, a value cut at a block edge or a stale scan
// all show.
std::uint16_t ramp(std::int64_t t_ns, int i) {
  return static_cast<std::uint16_t>(20 + 7 * i + (t_ns / urg::kScanPeriodNs) % 5);
}
UrgEmulatorParams ramp_params() {
  UrgEmulatorParams p;
  p.range_source = [](std::int64_t t, std::span<std::uint16_t> r) {
    for (std::size_t i = 0; i < r.size(); ++i) r[i] = ramp(t, static_cast<int>(i));
  };
  return p;
}

}  // namespace

TEST(UrgEmulator, ASCIP11UnitIsSilentUntilSwitchedTo20) {
  UrgEmulatorParams p;
  p.boot_scip11 = true;
  Rig rig(p);
  EXPECT_FALSE(rig.emu.scip2());
  rig.send(encode_vv());
  EXPECT_EQ(rig.pump(
                1, [](const Reply&) {}, 5),
            0)
      << "a 1.1 unit gives no 2.0 reply";
  EXPECT_EQ(rig.emu.stats().ignored_lines, 1u);

  int n = rig.ask(encode_scip20(), [&](const Reply& r) {
    EXPECT_EQ(r.command, "SCIP2.0");
    EXPECT_EQ(r.status_line, "0");
    EXPECT_EQ(r.status.kind, StatusKind::kOk);
  });
  EXPECT_EQ(n, 1);
  EXPECT_TRUE(rig.emu.scip2());
  EXPECT_EQ(rig.status_of(encode_scip20()), StatusKind::kInvalidCommand) << "already 2.0: 0E";
  VersionInfo v;
  n = rig.ask(encode_vv(), [&](const Reply& r) { EXPECT_EQ(decode_vv(r, v), Error::kNone); });
  EXPECT_EQ(n, 1);
  EXPECT_TRUE(rig.errors.empty());
}

TEST(UrgEmulator, VersionWithAndWithoutTheSerialNumberQuirk) {
  for (const bool quirk : {false, true}) {
    UrgEmulatorParams p;
    p.vv_quirk = quirk;
    p.serial = "H1234567";
    Rig rig(p);
    VersionInfo v;
    int unverified = -1;
    const int n = rig.ask(encode_vv("v1"), [&](const Reply& r) {
      EXPECT_EQ(r.tag, "v1");
      unverified = r.unverified_lines;
      EXPECT_EQ(decode_vv(r, v), Error::kNone);
    });
    ASSERT_EQ(n, 1) << quirk;
    EXPECT_EQ(v.serial.view(), "H1234567");
    EXPECT_EQ(v.protocol.view(), "SCIP 2.0");
    EXPECT_EQ(v.product.view(), "SOKUIKI Sensor URG-04LX");
    EXPECT_EQ(v.quirk_seen, quirk);
    EXPECT_EQ(v.serial_checksum_bad, quirk);
    EXPECT_EQ(v.extra_lines, quirk ? 1 : 0);
    EXPECT_EQ(unverified, quirk ? 2 : 0);
    EXPECT_TRUE(rig.errors.empty());
  }
}

TEST(UrgEmulator, ParametersStatusAndLaserSwitching) {
  Rig rig(UrgEmulatorParams{});
  SensorParams pp;
  ASSERT_EQ(
      rig.ask(encode_pp(), [&](const Reply& r) { EXPECT_EQ(decode_pp(r, pp), Error::kNone); }), 1);
  EXPECT_EQ(pp.dmin_mm, 20);
  EXPECT_EQ(pp.dmax_mm, 5600);
  EXPECT_EQ(pp.ares, 1024);
  EXPECT_EQ(pp.amin, 44);
  EXPECT_EQ(pp.amax, 725);
  EXPECT_EQ(pp.afrt, 384);
  EXPECT_EQ(pp.scan_rpm, 600);

  SensorState ii;
  auto read_ii = [&] {
    EXPECT_EQ(
        rig.ask(encode_ii(), [&](const Reply& r) { EXPECT_EQ(decode_ii(r, ii), Error::kNone); }),
        1);
  };
  rig.now = 1234 * kMs;
  read_ii();
  EXPECT_FALSE(ii.laser_on);
  ASSERT_TRUE(ii.time_ms.has_value());
  EXPECT_EQ(*ii.time_ms, rig.emu.device_clock_ms(rig.now));

  EXPECT_EQ(rig.status_of(encode_bm()), StatusKind::kOk);
  EXPECT_EQ(rig.status_of(encode_bm()), StatusKind::kAlreadyInState) << "BM 02";
  read_ii();
  EXPECT_TRUE(ii.laser_on);
  EXPECT_EQ(rig.status_of(encode_qt()), StatusKind::kOk);
  read_ii();
  EXPECT_FALSE(ii.laser_on);
  EXPECT_EQ(rig.status_of(encode_bm()), StatusKind::kOk) << "QT switched it off";
  EXPECT_EQ(rig.status_of(encode_rs()), StatusKind::kOk);
  EXPECT_FALSE(rig.emu.laser_on());
  EXPECT_TRUE(rig.errors.empty());
}

TEST(UrgEmulator, TimeFollowsNowAndWrapsAt24Bits) {
  UrgEmulatorParams p;
  p.clock_offset_ms = k24 - 150;
  Rig rig(p);
  std::string c;
  rig.ask(encode_tm(TimeMode::kRead), [&](const Reply& r) { c = code(r); });
  EXPECT_EQ(c, "04") << "TM1 outside time-adjust mode";
  EXPECT_EQ(rig.status_of(encode_tm(TimeMode::kEnter)), StatusKind::kOk);
  std::vector<std::uint32_t> seen;
  for (std::int64_t ms : {0, 40, 100, 149, 150, 220}) {
    rig.now = ms * kMs;
    std::uint32_t t = 0;
    ASSERT_EQ(rig.ask(encode_tm(TimeMode::kRead),
                      [&](const Reply& r) { EXPECT_EQ(decode_tm1(r, t), Error::kNone); }),
              1);
    EXPECT_EQ(t, (p.clock_offset_ms + static_cast<std::uint32_t>(ms)) % k24) << ms;
    seen.push_back(t);
  }
  EXPECT_GT(seen[3], seen[2]);
  EXPECT_EQ(seen[4], 0u) << "wrapped";
  EXPECT_EQ(seen[5], 70u);
  EXPECT_EQ(rig.status_of(encode_tm(TimeMode::kLeave)), StatusKind::kOk);
  EXPECT_EQ(rig.status_of(encode_tm(TimeMode::kLeave)), StatusKind::kAlreadyInState);
}

TEST(UrgEmulator, MdStreamsTheSourcesRangesEvery100ms) {
  Rig rig(ramp_params());
  rig.now = 30 * kMs;
  Error ack = Error::kNone;
  ASSERT_EQ(rig.ask(encode_md(44, 725, 0, 0, 5, "s"),
                    [&](const Reply& r) {
                      Scan s;
                      ack = decode_scan(r, s);
                    }),
            1);
  EXPECT_EQ(ack, Error::kNotScanData) << "the 00 acknowledgement";
  EXPECT_TRUE(rig.emu.laser_on());

  auto scan = std::make_unique<Scan>();
  // Revolution k starts at k * 100 ms and goes out when it is complete, 100 ms later.
  for (int k = 1; k <= 5; ++k) {
    rig.now = (k + 1) * 100 * kMs + 3 * kMs;
    const std::int64_t t = k * 100 * kMs;
    Error e = Error::kCount;
    std::string tag;
    ASSERT_EQ(rig.pump(1, [&](const Reply& r) { e = decode_scan(r, *scan), tag = r.tag; }), 1) << k;
    ASSERT_EQ(e, Error::kNone);
    EXPECT_EQ(tag, "s");
    EXPECT_EQ(scan->remaining_scans, 5 - k);
    EXPECT_EQ(scan->timestamp_ms, rig.emu.device_clock_ms(t));
    ASSERT_EQ(scan->count, urg::kSteps);
    int wrong = 0;
    for (int i = 0; i < urg::kSteps; ++i) wrong += scan->range_mm[i] != ramp(t, i);
    EXPECT_EQ(wrong, 0) << "scan " << k;
    EXPECT_EQ(rig.pump(
                  1, [](const Reply&) {}, 3),
              0)
        << "one scan per revolution";
  }
  rig.now += 100 * kMs;
  EXPECT_EQ(rig.pump(
                1, [](const Reply&) {}, 5),
            0)
      << "count 5 reached";
  EXPECT_TRUE(rig.errors.empty());
}

TEST(UrgEmulator, MsHonoursStartEndClusterAndInterval) {
  UrgEmulatorParams p;  // a zigzag, so that the cluster minimum is not just its first step
  p.range_source = [](std::int64_t, std::span<std::uint16_t> r) {
    for (std::size_t i = 0; i < r.size(); ++i)
      r[i] = static_cast<std::uint16_t>(100 + (i * 37) % 50);
  };
  Rig rig(p);
  rig.ask(encode_ms(100, 200, 3, 1, 2), [](const Reply&) {});
  auto scan = std::make_unique<Scan>();
  std::vector<int> remaining;
  for (int k = 1; k <= 4; ++k) {
    rig.now = k * 100 * kMs;
    rig.pump(
        1,
        [&](const Reply& r) {
          ASSERT_EQ(decode_scan(r, *scan), Error::kNone);
          remaining.push_back(scan->remaining_scans * 10 + k);
        },
        k % 2 ? 5 : 40);
  }
  EXPECT_EQ(remaining, (std::vector<int>{12, 4}))
      << "revolutions 1 and 3, each sent when complete (at 200 and 400 ms)";
  ASSERT_EQ(scan->count, 34);  // ceil(101 / 3): the partial last cluster is sent
  for (int j = 0; j < 34; ++j) {
    std::uint32_t m = 0xFFFF;
    for (int s = 100 + 3 * j; s <= std::min(200, 100 + 3 * j + 2); ++s)
      m = std::min<std::uint32_t>(m, 100 + ((s - 44) * 37) % 50);
    EXPECT_EQ(scan->range_mm[j], m) << j;
  }
}

TEST(UrgEmulator, GdNeedsTheLaserAndBadRequestsGetTheirStatus) {
  Rig rig(ramp_params());
  EXPECT_EQ(rig.status_of(encode_gd(44, 725, 1)), StatusKind::kLaserOff);
  std::string c;
  rig.ask(encode_gd(44, 725, 1), [&](const Reply& r) { c = code(r); });
  EXPECT_EQ(c, "10");
  ASSERT_EQ(rig.status_of(encode_bm()), StatusKind::kOk);
  auto scan = std::make_unique<Scan>();
  rig.now = 250 * kMs;
  rig.ask(encode_gs(44, 60, 0),
          [&](const Reply& r) { EXPECT_EQ(decode_scan(r, *scan), Error::kNone); });
  ASSERT_EQ(scan->count, 17);
  EXPECT_EQ(scan->remaining_scans, -1);
  EXPECT_EQ(scan->range_mm[16], ramp(rig.now, 16));

  rig.send_raw("XY\n");
  rig.pump(1, [&](const Reply& r) {
    EXPECT_EQ(r.command, "XY");
    c = code(r);
  });
  EXPECT_EQ(c, "0E");
  rig.send_raw("MD0200010001000\n");  // end before start
  rig.pump(1, [&](const Reply& r) { c = code(r); });
  EXPECT_EQ(c, "05");
  rig.send_raw("GD0044099901\n");  // past AMAX
  rig.pump(1, [&](const Reply& r) { c = code(r); });
  EXPECT_EQ(c, "04");
  EXPECT_TRUE(rig.errors.empty());
}

TEST(UrgEmulator, ABadBlockSumAndGarbageCostOneScanEach) {
  Rig rig(ramp_params());
  rig.ask(encode_md(44, 725, 0, 0, 0), [](const Reply&) {});
  auto scan = std::make_unique<Scan>();
  int good = 0;
  const OnReply decode = [&](const Reply& r) { good += decode_scan(r, *scan) == Error::kNone; };
  // The first revolution (100..200 ms) goes out at 200 ms.
  rig.now = 200 * kMs;
  rig.pump(1, decode);
  EXPECT_EQ(scan->remaining_scans, 0) << "count 00: forever";
  rig.emu.corrupt_next_scan_block();
  rig.now = 300 * kMs;
  EXPECT_EQ(rig.pump(1, decode, 5), 0);
  EXPECT_EQ(rig.errors, std::vector<Error>{Error::kBadLineChecksum});
  rig.now = 400 * kMs;
  EXPECT_EQ(rig.pump(1, decode), 1);
  EXPECT_EQ(scan->range_mm[100], ramp(300 * kMs, 100)) << "measured at its revolution's start";

  rig.emu.inject_garbage("\x01\x7fjunk\n\n");
  rig.now = 500 * kMs;
  EXPECT_EQ(rig.pump(1, decode), 1);
  ASSERT_EQ(rig.errors.size(), 2u);
  EXPECT_EQ(rig.errors[1], Error::kBadEcho);
  EXPECT_EQ(good, 3);
}

TEST(UrgEmulator, AStalledUnitAnswersAfterTheStall) {
  Rig rig(UrgEmulatorParams{});
  rig.emu.stall_until(500 * kMs);
  rig.now = 100 * kMs;
  rig.send(encode_pp());
  EXPECT_EQ(rig.pump(
                1, [](const Reply&) {}, 5),
            0);
  rig.now = 500 * kMs;
  SensorParams pp;
  EXPECT_EQ(rig.pump(1, [&](const Reply& r) { EXPECT_EQ(decode_pp(r, pp), Error::kNone); }), 1);
  EXPECT_EQ(pp.amax, 725);
}

TEST(UrgEmulator, UnplugIsSeenAndReplugOnTheLinkScansAgain) {
  const fs::path dir = fs::temp_directory_path() / ("nearfar_urg_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  UrgEmulatorParams p = ramp_params();
  p.link_path = (dir / "ttyACM-urg").string();
  {
    Rig rig(p, p.link_path);
    const std::string first = rig.emu.slave_path();
    EXPECT_EQ(fs::read_symlink(p.link_path).string(), first);
    rig.ask(encode_md(44, 725, 0, 0, 0), [](const Reply&) {});

    rig.emu.unplug();
    EXPECT_FALSE(fs::exists(fs::symlink_status(p.link_path)));
    std::array<std::uint8_t, 64> buf{};
    bool lost = false;
    for (int i = 0; i < 20 && !lost; ++i) lost = rig.port.read(buf, 20).lost;
    EXPECT_TRUE(lost);
    EXPECT_EQ(rig.port.state(), PortState::lost);
    rig.now = 100 * kMs;
    EXPECT_FALSE(rig.port.maintain(rig.now)) << "nothing to open while unplugged";

    rig.emu.replug();
    EXPECT_EQ(fs::read_symlink(p.link_path).string(), rig.emu.slave_path());
    EXPECT_FALSE(rig.emu.laser_on()) << "a power cycle";
    rig.now = 1000 * kMs;
    ASSERT_TRUE(rig.port.maintain(rig.now));
    rig.parser.reset();
    rig.ask(encode_md(44, 725, 0, 0, 2), [](const Reply&) {});
    auto scan = std::make_unique<Scan>();
    rig.now = 1200 * kMs;  // the revolution from 1100 ms is complete
    ASSERT_EQ(rig.pump(1, [&](const Reply& r) { EXPECT_EQ(decode_scan(r, *scan), Error::kNone); }),
              1);
    EXPECT_EQ(scan->remaining_scans, 1);
    EXPECT_EQ(scan->range_mm[681], ramp(1100 * kMs, 681));
  }
  EXPECT_FALSE(fs::exists(fs::symlink_status(p.link_path))) << "the emulator removes its link";
  fs::remove_all(dir);
}

TEST(UrgEmulator, RejectsABadClockOffset) {
  UrgEmulatorParams p;
  p.clock_offset_ms = k24;
  EXPECT_THROW(UrgEmulator{p}, std::invalid_argument);
}

TEST(UrgEmulator, PollDoesNotAllocate) {
  UrgEmulatorParams p = ramp_params();
  p.vv_quirk = true;
  Rig rig(p);
  for (const Request& r :
       {encode_vv(), encode_pp(), encode_ii(), encode_bm(), encode_tm(TimeMode::kEnter),
        encode_tm(TimeMode::kRead), encode_gd(44, 725, 0), encode_md(44, 725, 2, 0, 0)})
    rig.send(r);
  usleep(50'000);  // the pty hands the requests over asynchronously; not a timing assertion
  rig.emu.corrupt_next_scan_block();
  const Allocations a = count_allocations([&] {
    for (int k = 0; k < 6; ++k) rig.emu.poll(k * 100 * kMs);
  });
  EXPECT_EQ(a.news, 0);
  EXPECT_LE(a.mallocs, 0);
  EXPECT_EQ(rig.emu.stats().requests, 8u);
  EXPECT_EQ(rig.emu.stats().scans, 1u + 4u);
  EXPECT_EQ(rig.emu.stats().bytes_dropped, 0u);
  const int replies = rig.pump(12, [](const Reply&) {});
  EXPECT_EQ(replies, 7 + 4) << "7 answers (the corrupted GD is dropped by the parser) + 4 MD scans"
                               " (revolutions 1..4, complete at 2..5)";
  EXPECT_EQ(rig.errors, std::vector<Error>{Error::kBadLineChecksum});
}
