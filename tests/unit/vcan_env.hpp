#pragma once
// Whether the SocketCAN tests can run here: they need AF_CAN and a vcan interface
// ($NEARFAR_VCAN, default vcan0), which this machine's kernel lacks and the tests/kernel QEMU
// guest has. Without them the tests SKIP visibly, saying what is missing.
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <linux/can.h>

#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

namespace nearfar_test {

inline std::string vcan_name() {
  const char* env = std::getenv("NEARFAR_VCAN");
  return env && *env ? env : "vcan0";
}

// Empty when the socket tests can run, else why not.
inline std::string no_vcan_reason() {
  const int s = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (s < 0) return "no AF_CAN in this kernel (runs in tests/kernel QEMU guest)";
  ::close(s);
  const std::string name = vcan_name();
  if (::if_nametoindex(name.c_str()) == 0)
    return "interface " + name + " does not exist (ip link add " + name +
           " type vcan; ip link set " + name + " up), set NEARFAR_VCAN to use another";
  return {};
}

}  // namespace nearfar_test

#define REQUIRE_VCAN()                                                                             \
  do {                                                                                             \
    if (const std::string why = nearfar_test::no_vcan_reason(); !why.empty()) GTEST_SKIP() << why; \
  } while (0)
