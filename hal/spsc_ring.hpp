#pragma once
// A bounded FIFO between exactly one producer thread and one consumer thread, for streams that
// must not be lost silently (log records, telemetry). Unlike LatestSlot it queues; when it is
// full the producer's push fails and is counted, because the producer is the real-time loop and
// must never wait for the consumer (a disk, a network). Lock-free: each side owns one index and
// publishes it with release; the other side reads it with acquire.
//
// Slots are filled and consumed in place, so T may hold preallocated buffers (cv::Mat pairs):
// prepare() sizes them before the threads start, and a fill that copies into a same-size
// buffer never allocates.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace nearfar::hal {

template <class T>
class SpscRing {
 public:
  // All storage is allocated here, once.
  explicit SpscRing(std::size_t capacity) : slots_(check(capacity)), capacity_(capacity) {}
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  // Before the threads start: lets the owner pre-size every slot.
  template <class F>
  void prepare(F&& f) {
    for (T& s : slots_) f(s);
  }

  // Producer side. Calls fill(T&) on a free slot and publishes it; false (and one more drop
  // counted) when the ring is full. Never waits, never allocates.
  template <class F>
  bool try_push(F&& fill) {
    const std::uint64_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_cache_ >= capacity_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (h - tail_cache_ >= capacity_) {
        // Only the producer writes this counter; others just read it.
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    fill(slots_[static_cast<std::size_t>(h % capacity_)]);
    head_.store(h + 1, std::memory_order_release);
    return true;
  }

  // Consumer side. Calls consume(T&) on the oldest slot, then frees it; false when empty.
  template <class F>
  bool try_pop(F&& consume) {
    const std::uint64_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (t == head_cache_) return false;
    }
    consume(slots_[static_cast<std::size_t>(t % capacity_)]);
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }

  std::uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }
  std::uint64_t pushed() const { return head_.load(std::memory_order_relaxed); }
  std::size_t capacity() const { return capacity_; }
  // Exact only from a quiescent ring; a snapshot otherwise.
  std::size_t size() const {
    return static_cast<std::size_t>(head_.load(std::memory_order_acquire) -
                                    tail_.load(std::memory_order_acquire));
  }

 private:
  static std::size_t check(std::size_t capacity) {
    if (capacity == 0) throw std::invalid_argument("SpscRing: capacity must be > 0");
    return capacity;
  }

  // 64 rather than hardware_destructive_interference_size: GCC warns that the latter varies
  // with -mtune, and 64 is right for the x86 and Cortex-A targets.
  static constexpr std::size_t kLine = 64;

  std::vector<T> slots_;
  const std::size_t capacity_;
  // Monotonic counters (2^64 pushes never wrap in practice); slot = counter % capacity.
  alignas(kLine) std::atomic<std::uint64_t> head_{0};  // written by the producer
  std::uint64_t tail_cache_ = 0;                       // producer's last view of tail_
  std::atomic<std::uint64_t> dropped_{0};              // written by the producer
  alignas(kLine) std::atomic<std::uint64_t> tail_{0};  // written by the consumer
  std::uint64_t head_cache_ = 0;                       // consumer's last view of head_
};

}  // namespace nearfar::hal
