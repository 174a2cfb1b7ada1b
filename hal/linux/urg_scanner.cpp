#include "hal/linux/urg_scanner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

namespace nearfar::linux_hal {

UrgScanner::UrgScanner(const UrgScannerParams& params, std::function<std::int64_t()> now)
    : params_(params), driver_(params.driver, std::move(now)) {
  if (!(params.range_max_m > 0.f))
    throw std::invalid_argument("laser.range_max_m: must be > 0, got " +
                                std::to_string(params.range_max_m));
  publish_status();
}

void UrgScanner::pump(int wait_ms) {
  driver_.step(wait_ms);
  if (driver_.streaming()) ever_streamed_ = true;
  if (driver_.take_scan(scan_)) {
    convert(scan_, scans_.write_buffer());
    scans_.publish();
  }
  publish_status();
}

void UrgScanner::convert(const drivers::urg::UrgScan& in, hal::RangeScan& out) const {
  const drivers::scip::SensorParams& pp = driver_.params();
  const double step_rad = 2.0 * M_PI / (pp.ares > 0 ? pp.ares : 1024);
  const int cluster = in.cluster > 1 ? in.cluster : 1;
  out.stamp_ns = in.stamp_ns;
  out.time_increment_ns = in.step_ns;
  // A cluster's value stands for the middle of its steps.
  out.angle_min = static_cast<float>((in.first_step + (cluster - 1) * 0.5 - pp.afrt) * step_rad);
  out.angle_increment = static_cast<float>(cluster * step_rad);
  out.range_min = static_cast<float>(pp.dmin_mm) * 1e-3f;
  out.range_max = std::min(params_.range_max_m, static_cast<float>(pp.dmax_mm) * 1e-3f);
  out.count = std::min(in.count, hal::RangeScan::kMaxBeams);
  out.seq = in.seq;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  for (int i = 0; i < out.count; ++i) {
    const std::uint32_t v = in.ranges_mm[static_cast<std::size_t>(i)];
    float r;
    if (v < drivers::scip::kMinRangeMm)
      r = v == 0 ? kInf : std::numeric_limits<float>::quiet_NaN();
    else
      r = static_cast<float>(v) * 1e-3f;
    if (r > out.range_max) r = kInf;
    out.ranges[static_cast<std::size_t>(i)] = r;
  }
}

void UrgScanner::publish_status() {
  hal::DeviceStatus s;
  const auto& st = driver_.stats();
  s.errors =
      st.framing_errors + st.status_errors + st.reply_timeouts + st.decode_errors + st.losses;
  if (!configured_.load(std::memory_order_relaxed)) {
    s.health = hal::Health::unconfigured;
  } else if (driver_.state() == drivers::urg::UrgState::config_error) {
    s.health = hal::Health::fault;
    s.set_detail(driver_.last_error());
  } else if (driver_.streaming()) {
    s.health =
        active_.load(std::memory_order_relaxed) ? hal::Health::active : hal::Health::inactive;
  } else if (ever_streamed_) {
    // Lost after it worked: a fault until the driver has it streaming again (it retries alone).
    s.health = hal::Health::fault;
    char text[96];
    const std::string_view why = driver_.last_error(), state = to_string(driver_.state());
    std::snprintf(text, sizeof text, "%.*s (%.*s)", static_cast<int>(state.size()), state.data(),
                  static_cast<int>(why.size()), why.data());
    s.set_detail(text);
  } else {
    s.health = hal::Health::inactive;
    s.set_detail(to_string(driver_.state()));
  }
  status_.store(s);
}

bool UrgScanner::configure() {
  configured_ = true;
  return true;
}

bool UrgScanner::activate() {
  configured_ = true;
  active_ = true;
  return true;
}

void UrgScanner::deactivate() {
  active_ = false;
}

bool UrgScanner::recover() {
  hal::DeviceStatus s;
  return status_.try_load(s) && s.health != hal::Health::fault;
}

hal::DeviceStatus UrgScanner::status() const {
  hal::DeviceStatus s;
  if (!status_.try_load(s)) {
    s.health = hal::Health::fault;
    s.set_detail("status unreadable (writer busy)");
  }
  return s;
}

bool UrgScanner::read_latest(hal::RangeScan& out) {
  if (!active_.load(std::memory_order_relaxed) || !scans_.fetch()) return false;
  out = scans_.read_buffer();
  return true;
}

}  // namespace nearfar::linux_hal
