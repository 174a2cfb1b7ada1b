#pragma once
// The loop's current recorder, which the shell may start and stop while the loop runs. The
// loop reads the pointer once per poll and counts its polls; whoever removes a recorder waits
// until the loop has begun a poll after the removal (then the loop can no longer be inside
// record()) before stopping it, because Recorder::stop() must come after the last record().
#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>

namespace nearfar::firmware {

class Recorder;

class RecorderSlot {
 public:
  // Loop side: at the start of each poll, and when the poll is over.
  Recorder* begin_poll() {
    in_poll_.store(true, std::memory_order_seq_cst);
    return current_.load(std::memory_order_seq_cst);
  }
  void end_poll() {
    polls_.fetch_add(1, std::memory_order_seq_cst);
    in_poll_.store(false, std::memory_order_seq_cst);
  }

  // Any other thread. install() a started recorder; remove() returns the one taken out once
  // the loop has let go of it (or after `wait` if the loop is not running, when it cannot be
  // using it either).
  void install(Recorder* r) { current_.store(r, std::memory_order_seq_cst); }
  Recorder* current() const { return current_.load(std::memory_order_seq_cst); }
  Recorder* remove(std::chrono::milliseconds wait = std::chrono::milliseconds(2000)) {
    Recorder* r = current_.exchange(nullptr, std::memory_order_seq_cst);
    // A poll that had already read the pointer is the only user left: wait for it to end.
    const std::uint64_t seen = polls_.load(std::memory_order_seq_cst);
    const auto give_up = std::chrono::steady_clock::now() + wait;
    while (in_poll_.load(std::memory_order_seq_cst) &&
           polls_.load(std::memory_order_seq_cst) == seen &&
           std::chrono::steady_clock::now() < give_up)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    return r;
  }

 private:
  std::atomic<Recorder*> current_{nullptr};
  std::atomic<std::uint64_t> polls_{0};
  std::atomic<bool> in_poll_{false};
};

}  // namespace nearfar::firmware
