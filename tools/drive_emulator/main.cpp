// nearfar-drive-emulator: CiA 402 wheel drives (drivers/can/cia402_drive_emulator.hpp) on a real
// SocketCAN interface, in real time, so that nearfard --hal linux, can-utils or any CANopen
// master can be pointed at "drives" on a bench or in the tests/kernel guest (vcan0). Serves
// until SIGINT or SIGTERM. Exit codes: 0 ok, 2 bad arguments, 1 the interface cannot be opened.
#include <signal.h>
#include <time.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivers/can/cia402_drive_emulator.hpp"
#include "drivers/can/socketcan.hpp"

namespace {

using namespace nearfar::drivers::can;

constexpr const char* kUsage =
    "usage: nearfar-drive-emulator --can IFACE --node N [--node N ...]\n"
    "  One CiA 402 drive per --node (1..127) on the SocketCAN interface IFACE, each on its own\n"
    "  socket (so each hears the others, as separate nodes do), stepped every millisecond on\n"
    "  CLOCK_MONOTONIC. Stops on SIGINT or SIGTERM.\n";

volatile sig_atomic_t g_stop = 0;
void on_signal(int) {
  g_stop = 1;
}

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  std::string iface;
  std::vector<int> nodes;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string k = argv[i];
      if (k == "--help") {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (i + 1 >= argc) throw std::invalid_argument(k + ": needs a value");
      const std::string v = argv[++i];
      if (k == "--can") {
        iface = v;
      } else if (k == "--node") {
        char* end = nullptr;
        errno = 0;
        const long n = std::strtol(v.c_str(), &end, 10);
        if (v.empty() || *end || errno || n < 1 || n > 127)
          throw std::invalid_argument("--node must be 1..127, got '" + v + "'");
        nodes.push_back(static_cast<int>(n));
      } else {
        throw std::invalid_argument("unknown option '" + k + "'");
      }
    }
    if (iface.empty() || nodes.empty()) throw std::invalid_argument("--can and --node are needed");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfar-drive-emulator: %s\n%s", e.what(), kUsage);
    return 2;
  }
  std::vector<std::unique_ptr<SocketCan>> sockets;
  std::vector<std::unique_ptr<DriveEmulator>> drives;
  const std::int64_t t0 = monotonic_ns();
  for (int n : nodes) {
    sockets.push_back(std::make_unique<SocketCan>(monotonic_ns));
    std::string why;
    if (!sockets.back()->open(iface, &why)) {
      std::fprintf(stderr, "nearfar-drive-emulator: %s\n", why.c_str());
      return 1;
    }
    DriveEmulatorConfig c;
    c.node_id = static_cast<std::uint8_t>(n);
    drives.push_back(std::make_unique<DriveEmulator>(*sockets.back(), c, t0));
    std::printf("nearfar-drive-emulator: node %d on %s\n", n, iface.c_str());
  }
  std::fflush(stdout);
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  while (!g_stop) {
    const std::int64_t now = monotonic_ns();
    for (auto& d : drives) d->step(now);
    next.tv_nsec += 1'000'000;
    if (next.tv_nsec >= 1'000'000'000) {
      next.tv_nsec -= 1'000'000'000;
      ++next.tv_sec;
    }
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) == EINTR && !g_stop) {
    }
  }
  return 0;
}
