// The single-producer/single-consumer ring: FIFO order, no loss or duplication while it has
// room, and a counted drop (never a wait) when it is full.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "hal/spsc_ring.hpp"

using nearfar::hal::SpscRing;

namespace {

// A slot wider than one atomic word, so that a torn read (a slot consumed before the producer
// finished filling it) shows up as a mismatch between its fields.
struct Item {
  std::uint64_t seq = 0;
  std::array<std::uint64_t, 7> check{};
};

std::uint64_t check_word(std::uint64_t seq, std::size_t i) {
  return (seq + 1) * 0x9e3779b97f4a7c15ull ^ (i * 0xbf58476d1ce4e5b9ull);
}

void fill_item(Item& it, std::uint64_t seq) {
  it.seq = seq;
  for (std::size_t i = 0; i < it.check.size(); ++i) it.check[i] = check_word(seq, i);
}

bool intact(const Item& it) {
  for (std::size_t i = 0; i < it.check.size(); ++i)
    if (it.check[i] != check_word(it.seq, i)) return false;
  return true;
}

}  // namespace

TEST(SpscRing, ZeroCapacityIsAnError) {
  EXPECT_THROW(SpscRing<int>(0), std::invalid_argument);
}

TEST(SpscRing, FifoThenDropsCountedWhenFull) {
  SpscRing<int> ring(3);
  EXPECT_EQ(ring.capacity(), 3u);
  int out = -1;
  EXPECT_FALSE(ring.try_pop([&](int& v) { out = v; }));
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(ring.try_push([&](int& v) { v = i; }));
  EXPECT_EQ(ring.size(), 3u);
  // Full: the producer is refused at once and the refusal is counted; the fill never runs.
  bool filled = false;
  EXPECT_FALSE(ring.try_push([&](int&) { filled = true; }));
  EXPECT_FALSE(ring.try_push([&](int&) { filled = true; }));
  EXPECT_FALSE(filled);
  EXPECT_EQ(ring.dropped(), 2u);
  EXPECT_TRUE(ring.try_pop([&](int& v) { out = v; }));
  EXPECT_EQ(out, 0);
  // One slot freed: one push fits, in the wrapped-around slot, and order is kept.
  EXPECT_TRUE(ring.try_push([&](int& v) { v = 3; }));
  EXPECT_FALSE(ring.try_push([&](int& v) { v = 4; }));
  EXPECT_EQ(ring.dropped(), 3u);
  std::vector<int> rest;
  while (ring.try_pop([&](int& v) { rest.push_back(v); })) {
  }
  EXPECT_EQ(rest, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(ring.pushed(), 4u);
}

TEST(SpscRing, PrepareReachesEverySlot) {
  SpscRing<std::vector<int>> ring(4);
  ring.prepare([](std::vector<int>& v) { v.reserve(16); });
  for (int i = 0; i < 4; ++i) {
    const int* before = nullptr;
    ASSERT_TRUE(ring.try_push([&](std::vector<int>& v) {
      before = v.data();
      v.assign(16, i);  // within the reserved capacity: the buffer stays where it was
      EXPECT_EQ(v.data(), before);
    }));
  }
}

// Two threads; the producer retries a refused push, so every item must arrive exactly once, in
// order, intact, and every refusal must have been counted.
TEST(SpscRing, TwoThreadsNoLossNoDuplicationInOrder) {
  constexpr std::uint64_t kItems = 400'000;
  SpscRing<Item> ring(64);
  std::uint64_t refused = 0;
  std::thread producer([&] {
    for (std::uint64_t s = 0; s < kItems; ++s) {
      while (!ring.try_push([&](Item& it) { fill_item(it, s); })) {
        ++refused;
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0, torn = 0, out_of_order = 0;
  while (expected < kItems) {
    ring.try_pop([&](Item& it) {
      if (!intact(it)) ++torn;
      if (it.seq != expected) ++out_of_order;
      expected = it.seq + 1;
    });
  }
  producer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_FALSE(ring.try_pop([](Item&) {}));  // nothing duplicated after the last item
  EXPECT_EQ(ring.dropped(), refused);
  EXPECT_EQ(ring.pushed(), kItems);
}

// A producer that never retries (the real-time case) against a consumer that keeps falling
// behind: what arrives is an increasing subsequence, and arrived + dropped accounts for all.
TEST(SpscRing, TwoThreadsDropsWhenFullAreCountedExactly) {
  constexpr std::uint64_t kItems = 200'000;
  SpscRing<Item> ring(8);
  std::atomic<bool> done{false};
  std::uint64_t accepted = 0;
  std::thread producer([&] {
    for (std::uint64_t s = 0; s < kItems; ++s)
      if (ring.try_push([&](Item& it) { fill_item(it, s); })) ++accepted;
    done = true;
  });
  std::uint64_t received = 0, torn = 0, not_increasing = 0;
  std::int64_t last = -1;
  auto take = [&](Item& it) {
    if (!intact(it)) ++torn;
    if (static_cast<std::int64_t>(it.seq) <= last) ++not_increasing;
    last = static_cast<std::int64_t>(it.seq);
    ++received;
    // A slow consumer: the ring fills up between pops.
    for (int spin = 0; spin < 200; ++spin) std::atomic_signal_fence(std::memory_order_seq_cst);
  };
  while (!done.load()) ring.try_pop(take);
  producer.join();
  while (ring.try_pop(take)) {
  }
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(not_increasing, 0u);
  EXPECT_EQ(received, accepted);
  EXPECT_EQ(received + ring.dropped(), kItems);
  EXPECT_GT(ring.dropped(), 0u);  // the consumer was slow enough for the ring to fill
}
