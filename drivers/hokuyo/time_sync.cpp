// DeviceClock: TM anchor, 24-bit unwrapping with reset detection, lower-envelope drift fit.
#include "drivers/hokuyo/time_sync.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar::drivers::urg {
namespace {

constexpr std::int64_t kModulus = kDeviceClockModulus;

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("DeviceClockConfig." + what);
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  const std::int64_t q = a / b;
  return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

double ppm_of(double rate) {
  return (1e6 / rate - 1.0) * 1e6;
}

// |a| * |b| as a 128-bit magnitude, from 32-bit halves.
struct Magnitude {
  std::uint64_t hi = 0, lo = 0;
};
Magnitude multiply(std::uint64_t a, std::uint64_t b) {
  const std::uint64_t a0 = a & 0xffffffffu, a1 = a >> 32, b0 = b & 0xffffffffu, b1 = b >> 32;
  const std::uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
  const std::uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
  return {p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32), (mid << 32) | (p00 & 0xffffffffu)};
}
std::uint64_t magnitude_of(std::int64_t v) {
  return v < 0 ? 0 - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
}
int compare(const Magnitude& p, const Magnitude& q) {
  if (p.hi != q.hi) return p.hi < q.hi ? -1 : 1;
  if (p.lo != q.lo) return p.lo < q.lo ? -1 : 1;
  return 0;
}

}  // namespace

int sign_of_product_difference(std::int64_t a, std::int64_t b, std::int64_t c,
                               std::int64_t d) noexcept {
  const bool p_neg = (a < 0) != (b < 0) && a != 0 && b != 0;
  const bool q_neg = (c < 0) != (d < 0) && c != 0 && d != 0;
  const Magnitude p = multiply(magnitude_of(a), magnitude_of(b));
  const Magnitude q = multiply(magnitude_of(c), magnitude_of(d));
  if (p_neg != q_neg) return p_neg ? -1 : 1;  // opposite signs (a zero counts as positive)
  const int m = compare(p, q);
  return p_neg ? -m : m;
}

void validate(const DeviceClockConfig& c) {
  if (c.max_sync_samples < 1 || c.max_sync_samples > 1000)
    bad("max_sync_samples must be in [1, 1000], got " + std::to_string(c.max_sync_samples));
  if (c.segment_ms < 1) bad("segment_ms must be >= 1, got " + std::to_string(c.segment_ms));
  if (c.window_segments < 2 || c.window_segments > 100'000)
    bad("window_segments must be in [2, 100000], got " + std::to_string(c.window_segments));
  if (c.min_fit_span_ms < c.segment_ms)
    bad("min_fit_span_ms must be >= segment_ms, got " + std::to_string(c.min_fit_span_ms));
  if (!(c.max_drift_ppm > 0.0 && c.max_drift_ppm < 1e5))
    bad("max_drift_ppm must be in (0, 1e5), got " + std::to_string(c.max_drift_ppm));
  if (c.reset_tolerance_ms < 1 || c.reset_tolerance_ms >= kModulus / 2)
    bad("reset_tolerance_ms must be in [1, 2^23), got " + std::to_string(c.reset_tolerance_ms));
  if (c.latency_scans < 1)
    bad("latency_scans must be >= 1, got " + std::to_string(c.latency_scans));
}

std::int64_t DeviceClock::Line::at(std::int64_t x) const noexcept {
  return h0 + std::llround(slope * static_cast<double>(x - x0));
}

DeviceClock::DeviceClock(const DeviceClockConfig& config) : cfg_(config) {
  validate(cfg_);
  sync_.resize(static_cast<std::size_t>(cfg_.max_sync_samples));
  ring_.resize(static_cast<std::size_t>(cfg_.window_segments));
  hull_.resize(static_cast<std::size_t>(cfg_.window_segments) + 1);
}

void DeviceClock::begin_sync() noexcept {
  sync_count_ = 0;
}

bool DeviceClock::add_sync_sample(std::int64_t host_send_ns, std::int64_t host_recv_ns,
                                  std::uint32_t device_ms) noexcept {
  if (host_recv_ns < host_send_ns || sync_count_ == sync_.size()) return false;
  sync_[sync_count_++] = {host_send_ns, host_recv_ns, device_ms % kDeviceClockModulus};
  return true;
}

bool DeviceClock::finish_sync() noexcept {
  if (sync_count_ == 0) return false;
  const auto best = std::min_element(
      sync_.begin(), sync_.begin() + static_cast<std::ptrdiff_t>(sync_count_),
      [](const Sync& a, const Sync& b) { return a.recv - a.send < b.recv - b.send; });
  const std::int64_t mid = best->send + (best->recv - best->send) / 2;
  // A new epoch: the unwrapped device time restarts at the reading, and the window with it; the
  // rate stays, it is the crystal's.
  anchor_ = {best->device_ms, mid, rate_};
  envelope_ = anchor_;
  last_x_ = best->device_ms;
  last_wrapped_ = best->device_ms;
  last_h_ = mid;
  ring_head_ = ring_count_ = 0;
  open_valid_ = false;
  latency_ns_ = 0;
  latency_count_ = 0;
  synced_ = true;
  resync_requested_ = false;
  ++stats_.syncs;
  stats_.sync_rtt_ns = best->recv - best->send;
  sync_count_ = 0;
  return true;
}

bool DeviceClock::unwrap(std::uint32_t device_ms, std::int64_t host_recv_ns,
                         std::int64_t& x) noexcept {
  const std::int64_t delta =
      (static_cast<std::int64_t>(device_ms % kDeviceClockModulus) - last_wrapped_ + kModulus) %
      kModulus;
  // The most device time the host's elapsed time allows (at the largest drift, plus the delay
  // jitter), so that a long gap unwraps with all its wraps.
  const double elapsed_ms = static_cast<double>(std::max<std::int64_t>(0, host_recv_ns - last_h_)) /
                            rate_ * (1.0 + cfg_.max_drift_ppm * 1e-6);
  const double allowed = elapsed_ms + static_cast<double>(cfg_.reset_tolerance_ms);
  std::int64_t step = 0;
  if (static_cast<double>(delta) <= allowed) {
    const auto wraps = static_cast<std::int64_t>((allowed - static_cast<double>(delta)) /
                                                 static_cast<double>(kModulus));
    step = delta + wraps * kModulus;
  } else if (delta - kModulus >= -cfg_.reset_tolerance_ms) {
    step = delta - kModulus;  // a little back: a stamp out of order, not a reset
  } else {
    return false;  // far ahead of the host, or far back: the clock restarted
  }
  x = last_x_ + step;
  if (step >= 0) {
    stats_.wraps +=
        static_cast<std::uint64_t>(floor_div(x, kModulus) - floor_div(last_x_, kModulus));
    last_x_ = x;
    last_wrapped_ = device_ms % kDeviceClockModulus;
    last_h_ = host_recv_ns;
  }
  return true;
}

const DeviceClock::Point& DeviceClock::window(int i) const noexcept {
  if (i == ring_count_) return open_;
  const int n = cfg_.window_segments;
  return ring_[static_cast<std::size_t>((ring_head_ + i) % n)];
}

std::int64_t DeviceClock::window_span_ms() const noexcept {
  const int n = ring_count_ + (open_valid_ ? 1 : 0);
  return n < 2 ? 0 : window(n - 1).x - window(0).x;
}

void DeviceClock::add_point(Point p) noexcept {
  const std::int64_t seg = floor_div(p.x - anchor_.x0, cfg_.segment_ms);
  if (!open_valid_) {
    open_ = p;
    open_segment_ = seg;
    open_valid_ = true;
    return;
  }
  if (seg == open_segment_) {
    // Lowest above the current rate's line; within one segment the rate hardly matters.
    if (static_cast<double>(p.h - open_.h) < rate_ * static_cast<double>(p.x - open_.x)) open_ = p;
    return;
  }
  if (seg < open_segment_) return;  // out of order: its segment is closed
  const int n = cfg_.window_segments;
  if (ring_count_ == n) {
    ring_head_ = (ring_head_ + 1) % n;
    --ring_count_;
  }
  ring_[static_cast<std::size_t>((ring_head_ + ring_count_) % n)] = open_;
  ++ring_count_;
  open_ = p;
  open_segment_ = seg;
}

void DeviceClock::fit() noexcept {
  const int n = ring_count_ + (open_valid_ ? 1 : 0);
  if (n == 0) return;
  if (n >= 3 && window_span_ms() >= cfg_.min_fit_span_ms) {
    // Lower hull (Andrew's monotone chain; x increases along the window).
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const Point& c = window(i);
      while (m >= 2) {
        const Point& a = window(hull_[static_cast<std::size_t>(m - 2)]);
        const Point& b = window(hull_[static_cast<std::size_t>(m - 1)]);
        if (sign_of_product_difference(b.x - a.x, c.h - a.h, b.h - a.h, c.x - a.x) > 0) break;
        --m;
      }
      hull_[static_cast<std::size_t>(m++)] = i;
    }
    // The LP optimum: the hull edge over the points' mean x.
    const std::int64_t x0 = window(0).x;
    std::int64_t sum = 0;
    for (int i = 0; i < n; ++i) sum += window(i).x - x0;
    const double mean = static_cast<double>(x0) + static_cast<double>(sum) / n;
    int k = 0;
    while (k + 2 < m &&
           static_cast<double>(window(hull_[static_cast<std::size_t>(k + 1)]).x) < mean)
      ++k;
    const Point& a = window(hull_[static_cast<std::size_t>(k)]);
    const Point& b = window(hull_[static_cast<std::size_t>(k + 1)]);
    const double slope = static_cast<double>(b.h - a.h) / static_cast<double>(b.x - a.x);
    if (slope > 0.0 && std::abs(ppm_of(slope)) <= cfg_.max_drift_ppm) {
      rate_ = slope;
      rate_fitted_ = true;
      envelope_ = {a.x, a.h, slope};
      return;
    }
    ++stats_.rejected_fits;
  }
  // Too short a window for a rate: the envelope at the known rate, through its lowest point.
  int low = 0;
  for (int i = 1; i < n; ++i) {
    const Point& p = window(i);
    const Point& q = window(low);
    if (static_cast<double>(p.h - q.h) < rate_ * static_cast<double>(p.x - q.x)) low = i;
  }
  envelope_ = {window(low).x, window(low).h, rate_};
}

bool DeviceClock::observe(std::uint32_t device_ms, std::int64_t host_recv_ns,
                          std::int64_t offset_ns, std::int64_t& host_ns) noexcept {
  if (!synced_) return false;
  std::int64_t x = 0;
  if (!unwrap(device_ms, host_recv_ns, x)) {
    synced_ = false;
    resync_requested_ = true;
    ++stats_.resets;
    return false;
  }
  add_point({x, host_recv_ns});
  fit();
  std::int64_t mapped = 0;
  if (latency_count_ < cfg_.latency_scans) {
    // Until the envelope's height over the TM line is known, the TM line is the mapping.
    mapped = anchor_.at(x);
    const std::int64_t lat = host_recv_ns - mapped;
    latency_ns_ = latency_count_ == 0 ? lat : std::min(latency_ns_, lat);
    ++latency_count_;
  } else {
    mapped = envelope_.at(x) - latency_ns_;
  }
  mapped += offset_ns;
  if (mapped < last_stamp_) {
    mapped = last_stamp_;
    ++stats_.clamped_back;
  }
  if (mapped > host_recv_ns) {
    mapped = host_recv_ns;
    ++stats_.clamped_late;
  }
  last_stamp_ = mapped;
  host_ns = mapped;
  ++stats_.scans;
  return true;
}

double DeviceClock::drift_ppm() const noexcept {
  return ppm_of(rate_);
}

}  // namespace nearfar::drivers::urg
