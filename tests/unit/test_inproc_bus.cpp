// InprocBus, the in-process CAN bus the host tests and the simulator use in place of SocketCAN:
// it must behave like a bus seen through raw sockets (everyone else hears a frame, in order; the
// sender does not; a full receive queue drops and counts), and inject bus-off faults.
#include "drivers/can/inproc_bus.hpp"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace {

using namespace nearfar::drivers::can;

Frame frame(std::uint32_t id, std::uint8_t first_byte = 0, std::uint8_t len = 1) {
  Frame f;
  f.id = id;
  f.len = len;
  f.data[0] = first_byte;
  return f;
}

std::vector<Frame> take_all(Transport& t) {
  std::vector<Frame> v;
  for (Frame f; t.receive(f);) v.push_back(f);
  return v;
}

TEST(InprocBus, DeliversToEveryOtherEndpointInSendOrder) {
  InprocBus bus;
  auto& a = bus.attach();
  auto& b = bus.attach();
  auto& c = bus.attach();
  std::vector<Frame> sent;
  for (std::uint8_t i = 0; i < 5; ++i) {
    sent.push_back(frame(0x100 + i, i));
    sent.back().extended = i % 2 == 1;
    ASSERT_EQ(a.send(sent.back()), SendResult::sent);
  }
  EXPECT_EQ(take_all(b), sent);
  EXPECT_EQ(take_all(c), sent);
  EXPECT_TRUE(take_all(a).empty()) << "no self-delivery";

  ASSERT_EQ(b.send(frame(0x7FF, 9)), SendResult::sent);
  EXPECT_EQ(take_all(a), std::vector<Frame>{frame(0x7FF, 9)});
  EXPECT_EQ(take_all(c), std::vector<Frame>{frame(0x7FF, 9)});
  EXPECT_TRUE(take_all(b).empty());

  EXPECT_EQ(bus.frames_on_bus(), 6u);
  EXPECT_EQ(a.stats().sent, 5u);
  EXPECT_EQ(a.stats().received, 1u);
  EXPECT_EQ(b.stats().received, 5u);
  EXPECT_EQ(c.stats().received, 6u);
  Frame none;
  EXPECT_FALSE(c.receive(none));
}

TEST(InprocBus, FullReceiveQueueDropsTheNewestAndCounts) {
  InprocBus bus;
  auto& tx = bus.attach();
  auto& small = bus.attach(4);
  auto& big = bus.attach(64);
  for (std::uint8_t i = 0; i < 10; ++i) ASSERT_EQ(tx.send(frame(0x10, i)), SendResult::sent);
  const std::vector<Frame> got = take_all(small);
  ASSERT_EQ(got.size(), 4u);
  for (std::uint8_t i = 0; i < 4; ++i) EXPECT_EQ(got[i].data[0], i) << "the oldest are kept";
  EXPECT_EQ(small.stats().dropped_rx, 6u);
  EXPECT_EQ(small.stats().received, 4u);
  EXPECT_EQ(take_all(big).size(), 10u) << "one slow endpoint does not cost the others";
  EXPECT_EQ(big.stats().dropped_rx, 0u);
  EXPECT_EQ(tx.stats().sent, 10u) << "a receiver's overflow is not the sender's failure";
  // Room again after draining: the ring wraps around.
  for (std::uint8_t i = 0; i < 3; ++i) ASSERT_EQ(tx.send(frame(0x11, i)), SendResult::sent);
  EXPECT_EQ(take_all(small).size(), 3u);
  EXPECT_EQ(small.stats().dropped_rx, 6u);
}

TEST(InprocBus, RejectsAZeroCapacityQueue) {
  InprocBus bus;
  EXPECT_THROW(bus.attach(0), std::invalid_argument);
}

TEST(InprocBus, BusOffFailsSendsAndRestartRecovers) {
  InprocBus bus;
  auto& a = bus.attach();
  auto& b = bus.attach();
  bus.bus_off();
  EXPECT_TRUE(bus.is_bus_off());
  EXPECT_EQ(a.send(frame(0x20)), SendResult::bus_down);
  EXPECT_EQ(a.stats().dropped_tx, 1u);
  EXPECT_EQ(a.stats().sent, 0u);
  bus.bus_off();  // already off: no second error frame
  for (Transport* t : {static_cast<Transport*>(&a), static_cast<Transport*>(&b)}) {
    const std::vector<Frame> got = take_all(*t);
    ASSERT_EQ(got.size(), 1u) << "every endpoint hears the controller's bus-off, once";
    EXPECT_TRUE(got[0].error);
    EXPECT_EQ(got[0].id, kErrBusOff);
    EXPECT_EQ(t->stats().error_frames, 1u);
  }
  EXPECT_EQ(bus.frames_on_bus(), 0u) << "the failed send never reached the bus";

  bus.restart();
  EXPECT_FALSE(bus.is_bus_off());
  bus.restart();  // already on: no second frame
  const std::vector<Frame> restarted = take_all(b);
  ASSERT_EQ(restarted.size(), 1u);
  EXPECT_TRUE(restarted[0].error);
  EXPECT_EQ(restarted[0].id, kErrRestarted);
  EXPECT_EQ(take_all(a).size(), 1u);
  ASSERT_EQ(a.send(frame(0x21, 7)), SendResult::sent);
  EXPECT_EQ(take_all(b), std::vector<Frame>{frame(0x21, 7)});
  EXPECT_EQ(b.stats().error_frames, 2u);
}

TEST(InprocBus, OnlyTheControllerMakesErrorFrames) {
  InprocBus bus;
  auto& a = bus.attach();
  auto& b = bus.attach();
  Frame fake = frame(kErrBusOff, 0, 8);
  fake.error = true;
  ASSERT_EQ(a.send(fake), SendResult::sent);
  Frame got;
  ASSERT_TRUE(b.receive(got));
  EXPECT_FALSE(got.error) << "a node cannot send an error frame as data";
  EXPECT_EQ(b.stats().error_frames, 0u);
  EXPECT_FALSE(bus.is_bus_off());
}

TEST(InprocBus, StampsEachDeliveryWithTheClock) {
  std::int64_t now = 1000;
  InprocBus bus([&now] { return now; });
  auto& a = bus.attach();
  auto& b = bus.attach();
  auto& c = bus.attach();
  Frame f = frame(0x30);
  f.stamp_ns = 5;  // the sender's value must not survive: the receive time is the bus's
  ASSERT_EQ(a.send(f), SendResult::sent);
  now = 2500;
  ASSERT_EQ(a.send(frame(0x31)), SendResult::sent);
  now = 4000;
  bus.bus_off();
  const std::vector<Frame> at_b = take_all(b), at_c = take_all(c);
  ASSERT_EQ(at_b.size(), 3u);
  ASSERT_EQ(at_c.size(), 3u);
  EXPECT_EQ(at_b[0].stamp_ns, 1000);
  EXPECT_EQ(at_b[1].stamp_ns, 2500);
  EXPECT_EQ(at_b[2].stamp_ns, 4000) << "error frames are stamped too";
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(at_c[i].stamp_ns, at_b[i].stamp_ns);
}

TEST(InprocBus, ConcurrentSendersKeepTheirOwnOrder) {
  InprocBus bus;
  constexpr int kPerSender = 2000;
  auto& rx = bus.attach(2 * kPerSender);
  auto& s1 = bus.attach(1);
  auto& s2 = bus.attach(1);
  auto run = [](Transport& t, std::uint32_t id) {
    for (int i = 0; i < kPerSender; ++i) {
      Frame f = frame(id, 0, 2);
      f.data[0] = static_cast<std::uint8_t>(i & 0xFF);
      f.data[1] = static_cast<std::uint8_t>(i >> 8);
      t.send(f);
    }
  };
  std::thread t1(run, std::ref(s1), 0x1u), t2(run, std::ref(s2), 0x2u);
  t1.join();
  t2.join();
  int next[3] = {0, 0, 0};
  for (const Frame& f : take_all(rx)) {
    ASSERT_TRUE(f.id == 1 || f.id == 2);
    EXPECT_EQ(f.data[0] | f.data[1] << 8, next[f.id]++) << "sender " << f.id;
  }
  EXPECT_EQ(next[1], kPerSender);
  EXPECT_EQ(next[2], kPerSender);
  EXPECT_EQ(rx.stats().dropped_rx, 0u);
  EXPECT_EQ(bus.frames_on_bus(), 2u * kPerSender);
}

}  // namespace
