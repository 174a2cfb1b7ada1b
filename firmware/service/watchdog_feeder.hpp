#pragma once
// When to pet systemd's watchdog (WatchdogSec=, sd_watchdog_enabled(3)): only while the control
// loop is provably alive. Petting from a timer alone would keep a service with a frozen loop
// "healthy" forever; gating on the loop makes systemd restart it instead, on top of the
// in-process Supervisor that already stopped the drives.
//
// "Alive" needs two proofs at each feed: the loop's heartbeat stamp is younger than
// loop_timeout_ns, and its tick counter changed since the previous feed. The stamp alone is not
// enough (after a clock step, or with a loop stuck in a path that still stamps), the counter
// alone says nothing about when the work happened.
//
// Period: WATCHDOG_USEC / 2, as sd_watchdog_enabled(3) recommends, so that one late supervisor
// wake-up or one lost datagram (a full socket) does not make systemd kill a healthy service;
// watchdog_feeder_params() derives it.
//
// Pure logic (PX4 style: the thread and the socket live elsewhere): no heap allocation, no I/O,
// no clock of its own, so it runs the same under the lockstep simulated clock. Not thread-safe:
// the supervisor thread owns it.
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

namespace nearfar::firmware::service {

struct WatchdogFeederParams {
  std::int64_t period_ns;        // how often to send WATCHDOG=1: WATCHDOG_USEC / 2
  std::int64_t loop_timeout_ns;  // a heartbeat older than this proves nothing
};

// Feeding every watchdog_usec/2. Throws std::invalid_argument if watchdog_usec <= 0 (systemd
// asked for no watchdog: there is nothing to feed); the constructor checks loop_timeout_ns.
inline WatchdogFeederParams watchdog_feeder_params(std::int64_t watchdog_usec,
                                                   std::int64_t loop_timeout_ns) {
  if (watchdog_usec <= 0)
    throw std::invalid_argument("watchdog_feeder_params: watchdog_usec must be > 0, got " +
                                std::to_string(watchdog_usec));
  constexpr std::int64_t kMaxUsec = std::numeric_limits<std::int64_t>::max() / 1000;
  return {(watchdog_usec < kMaxUsec ? watchdog_usec : kMaxUsec) * 1000 / 2, loop_timeout_ns};
}

class WatchdogFeeder {
 public:
  explicit WatchdogFeeder(WatchdogFeederParams p) : p_(p) {
    if (p.period_ns <= 0)
      throw std::invalid_argument("WatchdogFeeder: period_ns must be > 0, got " +
                                  std::to_string(p.period_ns));
    if (p.loop_timeout_ns <= 0)
      throw std::invalid_argument("WatchdogFeeder: loop_timeout_ns must be > 0, got " +
                                  std::to_string(p.loop_timeout_ns));
  }

  // Called every few ms by the supervisor thread. True = send WATCHDOG=1 now. The first call
  // only takes the baseline (time and tick count): no feed is proven before the loop has
  // ticked at least once after it, so the first feed comes one period after the first call.
  // Once feeding is due and withheld, it stays due: the first call that sees the loop alive
  // again feeds at once. A `now_ns` behind the last feed (a clock stepped back) makes feeding
  // due rather than postponing it by the size of the step. No heap allocation.
  bool should_feed(std::int64_t now_ns, std::int64_t last_beat_ns, std::uint64_t loop_ticks) {
    if (!started_) {
      started_ = true;
      since_ns_ = now_ns;
      withheld_at_ns_ = now_ns;
      fed_ticks_ = loop_ticks;
      return false;
    }
    const bool stepped_back = now_ns < since_ns_;
    if (!stepped_back && now_ns - since_ns_ < p_.period_ns) return false;
    // A stamp ahead of now (the same clock step) is "young"; the tick counter still has to move.
    const bool fresh = now_ns - last_beat_ns < p_.loop_timeout_ns;
    const bool ticked = loop_ticks != fed_ticks_;
    if (fresh && ticked) {
      since_ns_ = now_ns;
      withheld_at_ns_ = now_ns;
      fed_ticks_ = loop_ticks;
      ++fed_;
      return true;
    }
    // Count one withheld feed per period that passes without proof, not one per call.
    if (now_ns < withheld_at_ns_ || now_ns - withheld_at_ns_ >= p_.period_ns) {
      withheld_at_ns_ = now_ns;
      ++withheld_;
    }
    return false;
  }

  std::uint64_t fed() const { return fed_; }            // feeds decided (true returned)
  std::uint64_t withheld() const { return withheld_; }  // periods due with the loop not alive
  const WatchdogFeederParams& params() const { return p_; }

 private:
  WatchdogFeederParams p_;
  bool started_ = false;
  std::int64_t since_ns_ = 0;        // the last feed (or the baseline)
  std::int64_t withheld_at_ns_ = 0;  // the last feed, baseline, or counted withholding
  std::uint64_t fed_ticks_ = 0;      // the loop's tick count at since_ns_
  std::uint64_t fed_ = 0, withheld_ = 0;
};

}  // namespace nearfar::firmware::service
