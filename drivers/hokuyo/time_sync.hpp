#pragma once
// The URG's 24-bit millisecond clock mapped onto the host's monotonic nanoseconds. Pure: no I/O;
// the caller passes host times in (its injected clock).
//
// Anchor (TM sync): TM1 round trips give (host send, device ms, host receive); the one with the
// smallest round trip bounds the device reading tightest, and its midpoint is taken as the host
// time of that reading (symmetric delay, as NTP assumes).
//
// Tracking (every scan): a scan's stamp is the device time it was taken, and it reaches the host
// some transport delay d >= 0 later, so the points (device ms x, host receive h) lie on or above
// the line host(x) + d_min: the lower envelope of the points is the clock line, shifted by the
// smallest delay. The envelope is fitted the way Moon, Skelly and Towsley estimate clock skew
// from one-way delays (1999): the line under all points that minimises the sum of their
// distances above it, which is the lower-convex-hull edge spanning the points' mean x. Only the
// lowest point of each segment_ms of device time is kept, window_segments of them, so the
// window is a fixed ring (10 min by default) and drift that wanders with temperature is
// followed. While the window spans less than min_fit_span_ms, a slope fitted over so short a
// time would be quantisation noise (1 ms over 10 s is 100 ppm): the rate is then the last
// fitted one (the same crystal after a re-sync) or nominal, and only the envelope's height is
// fitted. The envelope's height above the clock line (the scans' smallest transport delay,
// `scan_latency`) is measured against the TM anchor over the first latency_scans scans and then
// held, so stamps keep TM's absolute offset while the envelope follows the drift.
//
// Guarantees: a mapped stamp is never after its receive time, and never before the previous
// mapped stamp (clamped, and counted when it had to be). The device clock is unwrapped against
// the last device time and the host time elapsed since (so even a gap longer than the 2^24 ms
// period, ~4.66 h, counts its wraps); a device time that runs ahead of the host's elapsed time
// by more than reset_tolerance_ms, or back by more, is a clock reset (a power cycle restarts the
// clock at 0): the scan is not mapped and resync_requested() stays true until the next sync.
// No heap allocation after construction.
#include <cstdint>
#include <limits>
#include <vector>

namespace nearfar::drivers::urg {

constexpr std::uint32_t kDeviceClockModulus = 1u << 24;  // ms

struct DeviceClockConfig {
  int max_sync_samples = 32;               // TM1 samples kept per sync (more are ignored)
  std::int64_t segment_ms = 1000;          // device time per envelope point
  int window_segments = 600;               // envelope points kept
  std::int64_t min_fit_span_ms = 60'000;   // the rate is fitted once the window spans this
  double max_drift_ppm = 1000.0;           // a fitted rate beyond this is rejected (crystals:
                                           // +-100 ppm)
  std::int64_t reset_tolerance_ms = 1000;  // delay jitter allowed before a jump is a reset
  int latency_scans = 20;                  // scans the envelope's height is measured over
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const DeviceClockConfig& config);

struct DeviceClockStats {
  std::uint64_t syncs = 0;          // successful finish_sync() calls
  std::uint64_t scans = 0;          // observed and mapped
  std::uint64_t wraps = 0;          // 2^24 ms wraps unwrapped
  std::uint64_t resets = 0;         // device clock resets detected
  std::uint64_t clamped_late = 0;   // mapped stamps moved back to their receive time
  std::uint64_t clamped_back = 0;   // mapped stamps moved up to the previous stamp
  std::uint64_t rejected_fits = 0;  // fitted rates beyond max_drift_ppm
  std::int64_t sync_rtt_ns = 0;     // round trip of the TM1 sample the anchor came from
};

class DeviceClock {
 public:
  // Throws std::invalid_argument for a bad config.
  explicit DeviceClock(const DeviceClockConfig& config = {});

  // ---- Anchor, from TM1 ----
  // Drops the samples of an earlier sync; mapping goes on with the old anchor until finish_sync.
  void begin_sync() noexcept;
  // One TM1 round trip. False (ignored) if recv < send or the sample store is full.
  bool add_sync_sample(std::int64_t host_send_ns, std::int64_t host_recv_ns,
                       std::uint32_t device_ms) noexcept;
  // Anchors on the sample with the smallest round trip and starts a new envelope window (the
  // fitted rate is kept). False, and nothing changes, without samples.
  bool finish_sync() noexcept;

  // ---- Tracking, from every scan ----
  // Learns from a scan stamped device_ms that arrived at host_recv_ns and maps it: host_ns is
  // the host time of the event offset_ns after the stamp (e.g. a scan's first step), clamped to
  // [previous stamp, host_recv_ns]. False, host_ns untouched, before the first sync or when
  // the stamp reveals a clock reset (then resync_requested()).
  bool observe(std::uint32_t device_ms, std::int64_t host_recv_ns, std::int64_t offset_ns,
               std::int64_t& host_ns) noexcept;

  bool synced() const noexcept { return synced_; }
  bool resync_requested() const noexcept { return resync_requested_; }
  // Device clock rate error: > 0 when the device clock gains on the host's.
  double drift_ppm() const noexcept;
  bool rate_fitted() const noexcept { return rate_fitted_; }  // drift_ppm() is measured
  // The scans' smallest transport delay, as measured after the last sync.
  std::int64_t scan_latency_ns() const noexcept { return latency_ns_; }
  // Device time of the window's points, unwrapped (continuous across 2^24).
  std::int64_t last_device_ms_unwrapped() const noexcept { return last_x_; }
  std::int64_t window_span_ms() const noexcept;
  const DeviceClockStats& stats() const noexcept { return stats_; }
  const DeviceClockConfig& config() const noexcept { return cfg_; }

 private:
  struct Point {
    std::int64_t x = 0;  // device ms, unwrapped
    std::int64_t h = 0;  // host ns
  };
  struct Line {  // host(x) = h0 + slope * (x - x0)
    std::int64_t x0 = 0, h0 = 0;
    double slope = 1e6;  // host ns per device ms
    std::int64_t at(std::int64_t x) const noexcept;
  };
  struct Sync {
    std::int64_t send = 0, recv = 0;
    std::uint32_t device_ms = 0;
  };

  bool unwrap(std::uint32_t device_ms, std::int64_t host_recv_ns, std::int64_t& x) noexcept;
  void add_point(Point p) noexcept;
  void fit() noexcept;
  const Point& window(int i) const noexcept;  // 0 = oldest; the open segment last

  DeviceClockConfig cfg_;
  std::vector<Sync> sync_;
  std::size_t sync_count_ = 0;
  std::vector<Point> ring_;  // closed segments' lowest points
  int ring_head_ = 0, ring_count_ = 0;
  Point open_;  // lowest point of the segment being filled
  std::int64_t open_segment_ = 0;
  bool open_valid_ = false;
  std::vector<int> hull_;  // lower hull, indices into window()

  bool synced_ = false, resync_requested_ = false, rate_fitted_ = false;
  double rate_ = 1e6;  // host ns per device ms: fitted, or nominal
  Line anchor_;        // from TM
  Line envelope_;      // the fitted lower envelope
  std::int64_t latency_ns_ = 0;
  int latency_count_ = 0;  // scans measured since sync
  std::int64_t last_x_ = 0, last_h_ = 0;
  std::uint32_t last_wrapped_ = 0;
  std::int64_t last_stamp_ = std::numeric_limits<std::int64_t>::min();
  DeviceClockStats stats_;
};

// The sign of a * b - c * d, exact for every int64 (the hull test of the drift fit: device ms
// times host ns overflows 64 bits for long windows). Portable: 32-bit ARM has no __int128.
int sign_of_product_difference(std::int64_t a, std::int64_t b, std::int64_t c,
                               std::int64_t d) noexcept;

}  // namespace nearfar::drivers::urg
