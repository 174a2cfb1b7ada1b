#pragma once
// The Hokuyo URG-04LX as the HAL's RangeScanner: drivers/hokuyo's UrgDriver, stepped by a device
// I/O thread (pump), publishing each scan to the control loop through a latest-value slot.
//
// Scan geometry comes from the unit's own PP parameters (ARES, AFRT, DMIN, DMAX), so a UTM or a
// unit with other steps needs no code change. Ranges follow REP-117 as RangeScan promises: SCIP
// code 0 (URG-04LX: "no echo / object possibly beyond range") is +inf, nothing there; codes
// 1..19 (weak or saturated echo, interference, ...) are NaN, a measurement error, which the
// maps treat as unknown rather than free: a dark object that returns a weak echo must not
// clear the cells in front of it. Returns beyond range_max_m (the distance the map trusts) are
// +inf as well: nothing within range_max.
//
// Threads: pump() belongs to one I/O thread; the HAL calls to the control loop. They share a
// LatestSlot (scans), a Seqlock (status) and an atomic flag (active): nothing waits.
#include <atomic>
#include <cstdint>
#include <functional>

#include "drivers/hokuyo/urg_driver.hpp"
#include "hal/latest_slot.hpp"
#include "hal/range_scanner.hpp"

namespace nearfar::linux_hal {

struct UrgScannerParams {
  drivers::urg::UrgDriverConfig driver;
  hal::ScannerMount mount;
  float range_max_m = 4.0f;
};

class UrgScanner final : public hal::RangeScanner {
 public:
  // `now`: the host clock the stamps are on (the simulator passes its simulated time). Throws
  // std::invalid_argument for a bad driver config or range_max_m <= 0.
  UrgScanner(const UrgScannerParams& params, std::function<std::int64_t()> now);

  // The I/O thread's iteration: one driver step (waiting at most wait_ms for bytes), then the
  // newest scan and the status are published. No heap allocation after the first connect.
  void pump(int wait_ms);

  std::string_view name() const override { return "laser"; }
  bool configure() override;
  bool activate() override;
  void deactivate() override;
  bool recover() override;
  hal::DeviceStatus status() const override;
  hal::ScannerMount mount() const override { return params_.mount; }
  bool read_latest(hal::RangeScan& out) override;

  // For the I/O thread's owner (reports, the diagnostics shell); not for the loop.
  const drivers::urg::UrgDriver& driver() const { return driver_; }

 private:
  void convert(const drivers::urg::UrgScan& in, hal::RangeScan& out) const;
  void publish_status();

  UrgScannerParams params_;
  drivers::urg::UrgDriver driver_;
  drivers::urg::UrgScan scan_;
  hal::LatestSlot<hal::RangeScan> scans_;
  hal::Seqlock<hal::DeviceStatus> status_;
  std::atomic<bool> configured_{false}, active_{false};
  bool ever_streamed_ = false;
};

}  // namespace nearfar::linux_hal
