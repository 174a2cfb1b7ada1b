// nearfar-urg-emulator: the URG-04LX emulator (drivers/hokuyo/urg_emulator.hpp) as a program, in
// real time on CLOCK_MONOTONIC, so that the driver, nearfar-tool or any SCIP 2.0 client can be
// pointed at a "unit" on a bench without one. Serves until SIGINT or SIGTERM, then removes its
// link. Exit codes: 0 ok, 2 bad arguments, 1 the pty could not be made.
#include <signal.h>
#include <time.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <span>
#include <stdexcept>
#include <string>

#include "drivers/hokuyo/urg_emulator.hpp"

namespace {

using nearfar::drivers::urg::UrgEmulator;
using nearfar::drivers::urg::UrgEmulatorParams;

constexpr const char* kUsage =
    "usage: nearfar-urg-emulator --link PATH [--scip11] [--vv-quirk] [--range-mm N] [--serial S]\n"
    "                            [--clock-offset-ms N]\n"
    "  Serves a pty speaking SCIP 2.0 as a Hokuyo URG-04LX would, in real time; PATH becomes a\n"
    "  symlink to its slave (open PATH as the serial port). Stops on SIGINT or SIGTERM.\n"
    "  --scip11           boot speaking SCIP 1.1 (silent until sent SCIP2.0)\n"
    "  --vv-quirk         the VV reply with a bad serial-number sum and an extra line\n"
    "  --range-mm N       every step reads N mm (default 1500; < 20 are SCIP error codes)\n"
    "  --serial S         the serial number VV reports\n"
    "  --clock-offset-ms N  the 24-bit device clock at start (e.g. 16776000 to see it wrap)\n";

volatile sig_atomic_t g_stop = 0;
void on_signal(int) {
  g_stop = 1;
}

long parse_number(const std::string& key, const std::string& text, long lo, long hi) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || v < lo || v > hi)
    throw std::invalid_argument(key + " must be an integer in [" + std::to_string(lo) + ", " +
                                std::to_string(hi) + "], got '" + text + "'");
  return v;
}

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

UrgEmulatorParams parse(int argc, char** argv) {
  UrgEmulatorParams p;
  long range_mm = 1500;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(k + ": needs a value");
      return argv[++i];
    };
    if (k == "--link") {
      p.link_path = value();
    } else if (k == "--scip11") {
      p.boot_scip11 = true;
    } else if (k == "--vv-quirk") {
      p.vv_quirk = true;
    } else if (k == "--range-mm") {
      range_mm = parse_number(k, value(), 0, 65535);
    } else if (k == "--serial") {
      p.serial = value();
    } else if (k == "--clock-offset-ms") {
      p.clock_offset_ms = static_cast<std::uint32_t>(parse_number(k, value(), 0, (1L << 24) - 1));
    } else {
      throw std::invalid_argument("unexpected argument '" + k + "'");
    }
  }
  if (p.link_path.empty()) throw std::invalid_argument("--link PATH is required");
  const auto mm = static_cast<std::uint16_t>(range_mm);
  p.range_source = [mm](std::int64_t, std::span<std::uint16_t> r) {
    for (std::uint16_t& v : r) v = mm;
  };
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
  }
  UrgEmulatorParams params;
  try {
    params = parse(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfar-urg-emulator: %s\n%s", e.what(), kUsage);
    return 2;
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    UrgEmulator emu(params);
    std::printf("nearfar-urg-emulator: serving %s as %s\n", emu.slave_path().c_str(),
                emu.link_path().c_str());
    std::fflush(stdout);
    // Time starts at 0 so that scans fall on the emulator's 100 ms revolution boundaries.
    const std::int64_t start = monotonic_ns();
    const timespec tick{0, 1'000'000};
    while (!g_stop) {
      emu.poll(monotonic_ns() - start);
      nanosleep(&tick, nullptr);  // EINTR: the loop checks g_stop
    }
    const auto& s = emu.stats();
    std::printf("nearfar-urg-emulator: stopped after %llu requests, %llu scans\n",
                static_cast<unsigned long long>(s.requests),
                static_cast<unsigned long long>(s.scans));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfar-urg-emulator: %s\n", e.what());
    return 1;
  }
  return 0;
}
