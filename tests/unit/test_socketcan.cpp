// SocketCan and CanLink. The Frame <-> struct can_frame conversion and the failure messages run
// anywhere; the socket tests need AF_CAN and a vcan interface ($NEARFAR_VCAN, default vcan0),
// which this machine's kernel lacks and the tests/kernel QEMU guest has: there they run, here
// they SKIP visibly. The socket tests assume the bus is theirs while they run (run them serially);
// the one that takes a link down makes its own vcan interface.
#include "drivers/can/socketcan.hpp"

#include <gtest/gtest.h>

#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

#include "drivers/can/can_link.hpp"

#include "alloc_probe.hpp"
#include "vcan_env.hpp"

namespace {

using namespace nearfar::drivers::can;

using nearfar_test::no_vcan_reason;
using nearfar_test::vcan_name;

Frame make(std::uint32_t id, bool extended, std::initializer_list<std::uint8_t> bytes) {
  Frame f;
  f.id = id;
  f.extended = extended;
  for (std::uint8_t b : bytes) f.data[f.len++] = b;
  return f;
}

// A clock the test owns: every reading is the next microsecond.
struct FakeClock {
  std::int64_t t = 0;
  SocketCan::ClockFn fn() {
    return [this] { return t += 1000; };
  }
};

// The next frame within a generous wait (the guest is emulated, so slow, but never this slow).
bool next_frame(SocketCan& s, Frame& out) {
  for (int tries = 0; tries < 50; ++tries) {
    if (s.receive(out)) return true;
    s.wait(100);
  }
  return false;
}

TEST(CanFrameConversion, MapsFlagsIdsAndLengthBothWays) {
  const Frame cases[] = {make(0x123, false, {0xDE, 0xAD, 0xBE, 0xEF}), make(0x7FF, false, {}),
                         make(0x1ABCDEF5, true, {1, 2, 3, 4, 5, 6, 7, 8}), make(0x5, true, {9})};
  for (const Frame& f : cases) {
    ::can_frame cf{};
    ASSERT_TRUE(to_can_frame(f, cf)) << f.id;
    EXPECT_EQ((cf.can_id & CAN_EFF_FLAG) != 0, f.extended);
    EXPECT_EQ(cf.can_id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK), f.id);
    EXPECT_EQ(cf.can_id & (CAN_RTR_FLAG | CAN_ERR_FLAG), 0u);
    EXPECT_EQ(cf.len, f.len);
    const Frame back = from_can_frame(cf, 42);
    EXPECT_EQ(back, f);
    EXPECT_EQ(back.stamp_ns, 42);
  }
  Frame rtr = make(0x321, false, {});
  rtr.rtr = true;
  rtr.len = 5;  // the requested length; an RTR frame carries no data
  ::can_frame cf{};
  ASSERT_TRUE(to_can_frame(rtr, cf));
  EXPECT_NE(cf.can_id & CAN_RTR_FLAG, 0u);
  EXPECT_EQ(cf.len, 5);
  EXPECT_EQ(from_can_frame(cf, 0), rtr);
}

TEST(CanFrameConversion, ErrorFramesKeepTheirClassBits) {
  ::can_frame cf{};
  cf.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL;
  cf.len = CAN_ERR_DLC;
  cf.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  const Frame f = from_can_frame(cf, 7);
  EXPECT_TRUE(f.error);
  EXPECT_FALSE(f.extended);
  EXPECT_FALSE(f.rtr);
  EXPECT_EQ(f.id, kErrBusOff | kErrCrtl);
  EXPECT_EQ(f.data[1], kCrtlTxPassive);
  ::can_frame again{};
  ASSERT_TRUE(to_can_frame(f, again));
  EXPECT_EQ(again.can_id, cf.can_id);
}

TEST(CanFrameConversion, RefusesWhatIsNotAClassicFrameAndClampsLength) {
  ::can_frame cf{};
  cf.can_id = 0x55;
  Frame f = make(0x800, false, {});  // 12 bits in a standard id
  EXPECT_FALSE(to_can_frame(f, cf));
  f = make(0x20000000, true, {});
  EXPECT_FALSE(to_can_frame(f, cf));
  f = make(0x1, false, {});
  f.len = 9;
  EXPECT_FALSE(to_can_frame(f, cf));
  f = make(0x1, false, {});
  f.rtr = f.error = true;
  EXPECT_FALSE(to_can_frame(f, cf));
  EXPECT_EQ(cf.can_id, 0x55u) << "out must be untouched on failure";
  cf.len = 15;  // a kernel len above 8 (not a classic frame)
  EXPECT_EQ(from_can_frame(cf, 0).len, 8);
}

TEST(SocketCan, ClosedSocketFailsWithoutBlockingAndCounts) {
  EXPECT_THROW(SocketCan({}, 0), std::invalid_argument);
  SocketCan s;
  EXPECT_FALSE(s.is_open());
  EXPECT_EQ(s.send(make(0x10, false, {1})), SendResult::bus_down);
  Frame bad = make(0x10, false, {});
  bad.error = true;  // only a controller makes error frames
  EXPECT_EQ(s.send(bad), SendResult::queue_full);
  Frame out;
  EXPECT_FALSE(s.receive(out));
  EXPECT_FALSE(s.wait(1000));
  EXPECT_EQ(s.stats().dropped_tx, 2u);
  EXPECT_EQ(s.stats().sent, 0u);
  EXPECT_EQ(s.counters().rejected_tx, 1u);
}

TEST(SocketCan, OpenFailureNamesTheInterface) {
  SocketCan s;
  std::string why;
  EXPECT_FALSE(s.open("nearfar_nope0", &why));
  EXPECT_NE(why.find("nearfar_nope0"), std::string::npos) << why;
  EXPECT_FALSE(s.is_open());
  EXPECT_FALSE(s.open("a_name_far_too_long_for_linux", &why));
  EXPECT_NE(why.find("a_name_far_too_long_for_linux"), std::string::npos) << why;
  if (!no_vcan_reason().empty()) {
    // Here the socket itself fails; the message must say so, not blame the name.
    EXPECT_FALSE(s.open("vcan0", &why));
    EXPECT_NE(why.find("socket"), std::string::npos) << why;
  }
}

TEST(SocketCan, RoundTripsStandardExtendedAndRtrFramesWithStamps) {
  REQUIRE_VCAN();
  FakeClock clock;
  SocketCan a, b(clock.fn());
  std::string why;
  ASSERT_TRUE(a.open(vcan_name(), &why)) << why;
  ASSERT_TRUE(b.open(vcan_name(), &why)) << why;
  EXPECT_GT(b.rcvbuf_bytes(), 0);
  Frame rtr = make(0x0AB, false, {});
  rtr.rtr = true;
  rtr.len = 3;
  const Frame sent[] = {make(0x123, false, {0xDE, 0xAD, 0xBE, 0xEF}),
                        make(0x1FFFFFFF, true, {1, 2, 3, 4, 5, 6, 7, 8}), rtr,
                        make(0x000, false, {})};
  for (const Frame& f : sent) ASSERT_EQ(a.send(f), SendResult::sent);
  std::int64_t last_stamp = 0;
  for (const Frame& f : sent) {
    Frame got;
    ASSERT_TRUE(next_frame(b, got)) << "frame " << f.id << " did not arrive";
    EXPECT_EQ(got, f);
    EXPECT_GT(got.stamp_ns, last_stamp) << "stamped by the injected clock, in order";
    last_stamp = got.stamp_ns;
  }
  Frame own;
  EXPECT_FALSE(a.receive(own)) << "a socket must not receive its own frames";
  EXPECT_EQ(a.stats().sent, 4u);
  EXPECT_EQ(b.stats().received, 4u);
  EXPECT_EQ(b.stats().error_frames, 0u);
}

TEST(SocketCan, EmptyReceiveAndWaitTimeoutReturnFalse) {
  REQUIRE_VCAN();
  SocketCan s;
  std::string why;
  ASSERT_TRUE(s.open(vcan_name(), &why)) << why;
  Frame out;
  while (s.receive(out)) {
  }  // whatever other tests on the bus left
  EXPECT_FALSE(s.receive(out));
  EXPECT_FALSE(s.wait(20));
  EXPECT_FALSE(s.receive(out));
}

TEST(SocketCan, SendReceiveAndWaitDoNotAllocate) {
  REQUIRE_VCAN();
  EXPECT_EQ(probe_news(), 2);
  FakeClock clock;
  SocketCan a, b(clock.fn());
  std::string why;
  ASSERT_TRUE(a.open(vcan_name(), &why)) << why;
  ASSERT_TRUE(b.open(vcan_name(), &why)) << why;
  int got = 0;
  const Allocations n = count_allocations([&] {
    for (int i = 0; i < 50; ++i) {
      a.send(make(0x100 + static_cast<std::uint32_t>(i), false, {1, 2}));
      Frame f;
      if (b.wait(100)) {
        while (b.receive(f)) ++got;
      }
    }
  });
  EXPECT_EQ(n.news, 0);
  if (n.mallocs >= 0) {
    EXPECT_EQ(n.mallocs, 0);
  }
  EXPECT_GT(got, 0);
}

TEST(SocketCan, SubscribedErrorFramesArriveAndAreCounted) {
  REQUIRE_VCAN();
  // vcan makes no error frames, but forwards one written by a raw socket, as a controller would.
  const int raw = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(raw, 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(::if_nametoindex(vcan_name().c_str()));
  ASSERT_EQ(::bind(raw, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  SocketCan s;
  std::string why;
  ASSERT_TRUE(s.open(vcan_name(), &why)) << why;
  ::can_frame lostarb{}, busoff{};
  lostarb.can_id = CAN_ERR_FLAG | CAN_ERR_LOSTARB;  // not subscribed
  busoff.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  lostarb.len = busoff.len = CAN_ERR_DLC;
  if (::write(raw, &lostarb, sizeof lostarb) != sizeof lostarb ||
      ::write(raw, &busoff, sizeof busoff) != sizeof busoff) {
    ::close(raw);
    GTEST_SKIP() << "this kernel refuses error frames from user space: " << std::strerror(errno);
  }
  ::close(raw);
  Frame f;
  ASSERT_TRUE(next_frame(s, f));
  EXPECT_TRUE(f.error);
  EXPECT_EQ(f.id, kErrBusOff) << "the lost-arbitration frame is not subscribed";
  EXPECT_EQ(s.stats().error_frames, 1u);
}

TEST(SocketCan, ReceiveOverflowIsCountedFromTheKernel) {
  REQUIRE_VCAN();
  SocketCan tx, rx({}, 1);  // the smallest receive buffer the kernel allows: a few frames
  std::string why;
  ASSERT_TRUE(tx.open(vcan_name(), &why)) << why;
  ASSERT_TRUE(rx.open(vcan_name(), &why)) << why;
  constexpr int kBurst = 200;
  int sent = 0;
  for (int i = 0; i < kBurst; ++i) sent += tx.send(make(0x200, false, {1})) == SendResult::sent;
  Frame f;
  while (rx.receive(f)) {
  }
  // The kernel reports drops with the next frame it queues.
  ASSERT_EQ(tx.send(make(0x201, false, {})), SendResult::sent);
  ++sent;
  ASSERT_TRUE(next_frame(rx, f));
  EXPECT_GT(rx.stats().dropped_rx, 0u) << "rcvbuf " << rx.rcvbuf_bytes();
  EXPECT_EQ(rx.stats().received + rx.stats().dropped_rx, static_cast<std::uint64_t>(sent));
}

TEST(SocketCan, FullTransmitQueueIsCountedNotFatal) {
  REQUIRE_VCAN();
  SocketCan s;
  std::string why;
  ASSERT_TRUE(s.open(vcan_name(), &why)) << why;
  const int tiny = 1;
  ::setsockopt(s.fd(), SOL_SOCKET, SO_SNDBUF, &tiny, sizeof tiny);
  int full = 0, sent = 0;
  for (int i = 0; i < 20000 && full == 0; ++i) {
    const SendResult r = s.send(make(0x300, false, {1, 2, 3}));
    ASSERT_NE(r, SendResult::bus_down);
    full += r == SendResult::queue_full;
    sent += r == SendResult::sent;
  }
  if (full == 0)
    GTEST_SKIP() << vcan_name() << " accepted " << sent
                 << " frames without pushing back (vcan has no queue); queue_full untested";
  EXPECT_EQ(s.stats().dropped_tx, static_cast<std::uint64_t>(full));
  EXPECT_FALSE(s.link_down());
}

// A vcan interface of the test's own, so that taking it down disturbs nobody else on vcan0.
struct PrivateVcan {
  std::string name = "nfvcan" + std::to_string(::getpid() % 100000);
  bool made = false;
  PrivateVcan() {
    made = std::system(("ip link add " + name + " type vcan 2>/dev/null").c_str()) == 0;
  }
  ~PrivateVcan() {
    if (made && std::system(("ip link delete " + name + " 2>/dev/null").c_str()) != 0)
      ADD_FAILURE() << "could not delete " << name;
  }
};

TEST(SocketCan, LinkDownIsBusDownAndOpenRefusesADownLink) {
  REQUIRE_VCAN();
  PrivateVcan vcan;
  if (!vcan.made) GTEST_SKIP() << "cannot create a vcan interface (needs root and iproute2)";
  CanLink link(vcan.name);
  const LinkResult up = link.start();
  ASSERT_TRUE(up) << up.message;
  SocketCan s;
  std::string why;
  ASSERT_TRUE(s.open(vcan.name, &why)) << why;
  ASSERT_EQ(s.send(make(0x1, false, {1})), SendResult::sent);
  const LinkResult down = link.stop();
  ASSERT_TRUE(down) << down.message;
  EXPECT_EQ(s.send(make(0x1, false, {1})), SendResult::bus_down);
  EXPECT_TRUE(s.link_down());
  EXPECT_EQ(s.stats().dropped_tx, 1u);
  EXPECT_FALSE(s.open(vcan.name, &why));
  EXPECT_NE(why.find("down"), std::string::npos) << why;
  EXPECT_NE(why.find(vcan.name), std::string::npos) << why;
  ASSERT_TRUE(link.start());
  ASSERT_TRUE(s.open(vcan.name, &why)) << why;
  EXPECT_FALSE(s.link_down());
  EXPECT_EQ(s.send(make(0x1, false, {1})), SendResult::sent);
}

TEST(CanLink, FailuresNameTheInterfaceAndTheCause) {
  EXPECT_THROW(CanLink(""), std::invalid_argument);
  EXPECT_THROW(CanLink("a_name_far_too_long_for_linux"), std::invalid_argument);
  CanLink missing("nearfar_nope0");
  const LinkResult r = missing.set_bitrate(500000);
  EXPECT_FALSE(r);
  EXPECT_EQ(r.error, LinkError::no_interface);
  EXPECT_NE(r.message.find("nearfar_nope0"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("bitrate"), std::string::npos) << r.message;
  EXPECT_EQ(missing.state().error, LinkError::no_interface);
  EXPECT_THROW(missing.set_bitrate(0), std::invalid_argument);
  EXPECT_THROW(missing.set_bitrate(2'000'000), std::invalid_argument);

  CanLink lo("lo");  // read-only probes only: never stop the loopback
  const StateResult st = lo.state();
  EXPECT_FALSE(st);
  EXPECT_EQ(st.error, LinkError::not_can) << st.message;
  EXPECT_EQ(st.state, CanState::unknown);
  EXPECT_NE(st.message.find("lo: "), std::string::npos) << st.message;
}

TEST(CanLink, VcanHasNoBitrateAndSaysSo) {
  REQUIRE_VCAN();
  CanLink link(vcan_name());
  const LinkResult r = link.set_bitrate(500000);
  EXPECT_FALSE(r);
  EXPECT_EQ(r.error, LinkError::no_controller) << r.message;
  EXPECT_NE(r.message.find(vcan_name()), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("vcan"), std::string::npos) << r.message;
  EXPECT_EQ(link.set_restart_ms(100).error, LinkError::no_controller);
  EXPECT_EQ(link.state().error, LinkError::no_controller);
  EXPECT_EQ(link.restart().error, LinkError::no_controller);
}

TEST(CanLink, StateNamesAreTheKernels) {
  EXPECT_STREQ(to_string(CanState::error_active), "error-active");
  EXPECT_STREQ(to_string(CanState::error_passive), "error-passive");
  EXPECT_STREQ(to_string(CanState::bus_off), "bus-off");
  EXPECT_STREQ(to_string(CanState::stopped), "stopped");
  EXPECT_STREQ(to_string(static_cast<CanState>(200)), "unknown");
}

}  // namespace
