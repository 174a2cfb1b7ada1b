#include "nav/farod/sample_ring.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {

SampleRing::SampleRing(int capacity_per_class) : cap_(capacity_per_class) {
  if (cap_ < 1)
    throw std::invalid_argument("sample ring: capacity_per_class must be >= 1, got " +
                                std::to_string(cap_));
  const std::size_t slots = static_cast<std::size_t>(kFarOdClasses) * cap_;
  features_.assign(slots * kFarOdFeatures, 0.f);
  weight_.assign(slots, 0.f);
  stamp_.assign(slots, 0);
}

std::size_t SampleRing::slot(int cls, int k) const {
  const int s = ((head_[cls] - 1 - k) % cap_ + cap_) % cap_;
  return static_cast<std::size_t>(cls) * cap_ + s;
}

void SampleRing::push(FarOdLabel label, FarOdFeatures features, float weight,
                      std::int64_t stamp_ns) {
  if (!std::isfinite(weight) || weight < 0)
    throw std::invalid_argument("sample ring push: weight must be finite and >= 0, got " +
                                std::to_string(weight));
  const int c = index_of(label);
  const std::size_t s = static_cast<std::size_t>(c) * cap_ + head_[c];
  std::copy(features.begin(), features.end(), features_.begin() + s * kFarOdFeatures);
  weight_[s] = weight;
  stamp_[s] = stamp_ns;
  head_[c] = (head_[c] + 1) % cap_;
  count_[c] = std::min(count_[c] + 1, cap_);
  ++pushed_[c];
}

SampleView SampleRing::newest(FarOdLabel label, int k) const {
  const int c = index_of(label);
  if (k < 0 || k >= count_[c])
    throw std::out_of_range("sample ring: sample " + std::to_string(k) + " of class " +
                            std::to_string(c) + " is not held (size " + std::to_string(count_[c]) +
                            ")");
  const std::size_t s = slot(c, k);
  return {FarOdFeatures(features_.data() + s * kFarOdFeatures, kFarOdFeatures), label, weight_[s],
          stamp_[s]};
}

int SampleRing::expire(std::int64_t older_than_ns) {
  int dropped = 0;
  for (int c = 0; c < kFarOdClasses; ++c) {
    // The oldest is the (count - 1)-th newest; dropping it only shrinks the count.
    while (count_[c] > 0 && stamp_[slot(c, count_[c] - 1)] < older_than_ns) {
      --count_[c];
      ++dropped;
    }
  }
  return dropped;
}

void SampleRing::clear() {
  for (int c = 0; c < kFarOdClasses; ++c) head_[c] = count_[c] = 0;
}

SampleRing::Batch SampleRing::batch(int max_per_class) const {
  Batch b;
  b.ring_ = this;
  int n = 0, smallest = max_per_class;
  for (int c = 0; c < kFarOdClasses; ++c) {
    if (count_[c] == 0) continue;
    b.classes_[n++] = static_cast<FarOdLabel>(c);
    smallest = std::min(smallest, count_[c]);
  }
  if (n > 0) {
    b.nclasses_ = n;
    b.per_class_ = std::max(0, smallest);
  }
  return b;
}

}  // namespace nearfar
