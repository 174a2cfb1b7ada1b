#pragma once
// Lock-free handoffs between one producer thread and one consumer thread. Neither side ever
// waits or allocates after construction.
#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace nearfar::hal {

// "The newest X" for large values (frames, maps): a triple buffer. The producer fills
// write_buffer() and publish()es it; the consumer fetch()es and reads read_buffer(), which
// stays valid and unchanged until its next fetch(). Values the consumer never fetched are
// overwritten, never queued.
template <class T>
class LatestSlot {
 public:
  LatestSlot() = default;
  // Lets the owner pre-size every buffer (e.g. allocate images) before the threads start.
  template <class F>
  void prepare(F&& f) {
    for (T& b : buffers_) f(b);
  }
  T& write_buffer() { return buffers_[back_]; }
  void publish() {
    back_ = middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel) &
            kIndex;
  }
  // True when a value newer than the last fetched one was published.
  bool fetch() {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndex;
    return true;
  }
  const T& read_buffer() const { return buffers_[front_]; }

 private:
  static constexpr std::uint8_t kFresh = 4, kIndex = 3;
  std::array<T, 3> buffers_{};
  std::uint8_t back_ = 0, front_ = 1;
  std::atomic<std::uint8_t> middle_{2};
};

// "The current X" for small trivially copyable values (status, counters) that any number of
// readers may look at: a sequence lock over atomic words, so it is race-free as C++ defines it.
template <class T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>);
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;

 public:
  Seqlock() { store(T{}); }
  void store(const T& value) {
    std::array<std::uint64_t, kWords> w{};
    std::memcpy(w.data(), &value, sizeof(T));
    const std::uint64_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(w[i], std::memory_order_relaxed);
    seq_.store(s + 2, std::memory_order_release);
  }
  // Bounded: a real-time reader that preempted the writer mid-store on the same core would
  // otherwise spin forever. False (out untouched) if no consistent copy was seen in time.
  bool try_load(T& out) const {
    std::array<std::uint64_t, kWords> w{};
    for (int attempt = 0; attempt < 64; ++attempt) {
      const std::uint64_t s0 = seq_.load(std::memory_order_acquire);
      if (s0 & 1) continue;
      for (std::size_t i = 0; i < kWords; ++i) w[i] = words_[i].load(std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (seq_.load(std::memory_order_relaxed) != s0) continue;
      std::memcpy(static_cast<void*>(&out), w.data(), sizeof(T));  // trivially copyable
      return true;
    }
    return false;
  }

 private:
  std::atomic<std::uint64_t> seq_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_{};
};

}  // namespace nearfar::hal
