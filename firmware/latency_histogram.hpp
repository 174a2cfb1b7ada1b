#pragma once
// A fixed-size latency histogram (0.5 ms bins to 1 s, then one overflow bin): recording never
// allocates, so the loop can keep one per stage.
#include <array>
#include <cstdint>

namespace nearfar::firmware {

class LatencyHistogram {
 public:
  static constexpr int kBins = 2000;
  static constexpr double kBinMs = 0.5;

  void add(std::int64_t ns) {
    const double ms = static_cast<double>(ns) * 1e-6;
    const int b = ms <= 0 ? 0 : ms >= kBins * kBinMs ? kBins : static_cast<int>(ms / kBinMs);
    ++bins_[static_cast<std::size_t>(b)];
    ++count_;
    if (ns > max_ns_) max_ns_ = ns;
  }
  std::uint64_t count() const { return count_; }
  double max_ms() const { return static_cast<double>(max_ns_) * 1e-6; }
  // Upper edge of the bin holding the q-quantile (conservative), in ms; 0 when empty.
  double quantile_ms(double q) const {
    if (count_ == 0) return 0.0;
    const auto target = static_cast<std::uint64_t>(q * static_cast<double>(count_ - 1)) + 1;
    std::uint64_t seen = 0;
    for (int b = 0; b <= kBins; ++b) {
      seen += bins_[static_cast<std::size_t>(b)];
      if (seen >= target) return b == kBins ? max_ms() : (b + 1) * kBinMs;
    }
    return max_ms();
  }

 private:
  std::array<std::uint64_t, kBins + 1> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t max_ns_ = 0;
};

}  // namespace nearfar::firmware
