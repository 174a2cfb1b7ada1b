#pragma once
// The stall watchdog (ArduPilot's failsafe_check): on a higher-priority thread than the loop,
// it stops the drives when the loop has not ticked for `timeout`, and raises a fault. It only
// reads an atomic heartbeat and calls DriveBase::quick_stop(), which every backend must allow
// from any thread. In lockstep simulation its check() runs as a periodic task of simulated
// time, so a loop that "computes" for too long is caught exactly as in real time.
#include <atomic>
#include <cstdint>
#include <thread>

#include "hal/clock.hpp"
#include "hal/drive_base.hpp"

namespace nearfar::firmware {

namespace service {
class ServiceNotifier;
class WatchdogFeeder;
}  // namespace service

class Supervisor {
 public:
  Supervisor(hal::DriveBase& drive, std::int64_t timeout_ns, std::int64_t clear_after_ns);

  // The loop, once per tick.
  void heartbeat(std::int64_t now_ns) {
    last_beat_.store(now_ns, std::memory_order_release);
    ticks_.fetch_add(1, std::memory_order_release);
  }
  // Periodically, from the supervisor thread (or the lockstep clock). True when it trips.
  // Armed at the loop's first tick, not before: until then nothing has commanded the drives
  // (they hold still), and the loop's start-up may legitimately take longer than the timeout
  // (FAR-OD's worker warms its heap first: every --realtime far run used to trip once at
  // start, 15 stop commands). A start-up that never reaches its first tick is systemd's to
  // catch: READY=1 waits for that tick (TimeoutStartSec in systemd/nearfar.service).
  bool check(std::int64_t now_ns);
  // True from a trip until the loop has ticked normally for clear_after_ns; the loop commands
  // nothing but stop meanwhile.
  bool tripped() const { return tripped_.load(std::memory_order_acquire); }
  std::uint64_t trips() const { return trips_.load(std::memory_order_relaxed); }
  std::int64_t last_trip_ns() const { return last_trip_.load(std::memory_order_relaxed); }
  std::int64_t last_heartbeat_ns() const { return last_beat_.load(std::memory_order_acquire); }
  std::uint64_t ticks() const { return ticks_.load(std::memory_order_acquire); }

  // Under systemd (Type=notify): check() also sends READY=1 at the loop's first tick, and
  // WATCHDOG=1 whenever `feeder` says the loop is provably ticking. So a frozen loop stops the
  // petting, and systemd restarts the service after this supervisor has stopped the drives.
  // Before the threads start; both outlive the supervisor's thread.
  void attach_service(service::ServiceNotifier* notifier, service::WatchdogFeeder* feeder) {
    notifier_ = notifier;
    feeder_ = feeder;
  }
  bool ready_sent() const { return ready_sent_.load(std::memory_order_acquire); }

 private:
  hal::DriveBase& drive_;
  std::int64_t timeout_ns_, clear_after_ns_;
  std::atomic<std::int64_t> last_beat_{0};
  std::atomic<std::int64_t> last_trip_{0};
  std::atomic<std::int64_t> healthy_since_{0};
  std::atomic<bool> tripped_{false};
  std::atomic<std::uint64_t> trips_{0};
  std::atomic<std::uint64_t> ticks_{0};
  service::ServiceNotifier* notifier_ = nullptr;
  service::WatchdogFeeder* feeder_ = nullptr;
  std::atomic<bool> ready_sent_{false};

  void notify_service(std::int64_t now_ns);
};

// The supervisor's own thread for a real-time clock (its row of the thread table): checks every
// 5 ms until `done`.
std::thread start_supervisor_thread(Supervisor& sup, hal::Clock& clock,
                                    const std::atomic<bool>& done);

}  // namespace nearfar::firmware
