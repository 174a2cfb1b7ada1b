#include "firmware/supervisor.hpp"

#include "firmware/rt/threads.hpp"
#include "firmware/service/sd_notify.hpp"
#include "firmware/service/watchdog_feeder.hpp"

namespace nearfar::firmware {

Supervisor::Supervisor(hal::DriveBase& drive, std::int64_t timeout_ns, std::int64_t clear_after_ns)
    : drive_(drive), timeout_ns_(timeout_ns), clear_after_ns_(clear_after_ns) {}

void Supervisor::notify_service(std::int64_t now_ns) {
  if (!notifier_) return;
  const std::uint64_t ticks = ticks_.load(std::memory_order_acquire);
  if (!ready_sent_.load(std::memory_order_relaxed) && ticks > 0) {
    notifier_->ready();
    ready_sent_.store(true, std::memory_order_release);
  }
  if (feeder_ && feeder_->should_feed(now_ns, last_beat_.load(std::memory_order_acquire), ticks))
    notifier_->watchdog();
}

bool Supervisor::check(std::int64_t now_ns) {
  notify_service(now_ns);
  if (ticks_.load(std::memory_order_acquire) == 0) return false;  // not armed yet
  const std::int64_t beat = last_beat_.load(std::memory_order_acquire);
  if (now_ns - beat > timeout_ns_) {
    healthy_since_.store(0, std::memory_order_relaxed);
    if (tripped_.load(std::memory_order_relaxed)) return false;
    drive_.quick_stop();
    last_trip_.store(now_ns, std::memory_order_relaxed);
    trips_.fetch_add(1, std::memory_order_relaxed);
    tripped_.store(true, std::memory_order_release);
    return true;
  }
  if (tripped_.load(std::memory_order_relaxed)) {
    std::int64_t since = healthy_since_.load(std::memory_order_relaxed);
    if (since == 0) healthy_since_.store(since = now_ns, std::memory_order_relaxed);
    if (now_ns - since >= clear_after_ns_) tripped_.store(false, std::memory_order_release);
  }
  return false;
}

std::thread start_supervisor_thread(Supervisor& sup, hal::Clock& clock,
                                    const std::atomic<bool>& done) {
  return std::thread([&sup, &clock, &done] {
    rt::apply_thread_spec("supervisor");
    std::int64_t next = clock.now_ns();
    while (!done.load()) {
      next += 5'000'000;
      clock.sleep_until(next);
      sup.check(clock.now_ns());
    }
  });
}

}  // namespace nearfar::firmware
