#pragma once
// FAR-OD's training memory (Hadsell et al. sec. 5.2): "Since the training is discriminative,
// the classifier's performance can be distorted if it is swamped with training samples from one
// class. Therefore a ring buffer is used to balance the samples of each class and provide a
// simple short-term memory. The ring buffer holds a set number of samples from each class, and
// is refreshed on every frame."
//
// One ring per class, each holding the newest capacity_per_class samples of that class. A
// frame's labelled windows are mostly ground, so the ground ring is replaced every frame or two
// while the rare obstacle and blocked samples stay for many frames: the short-term memory is
// longest exactly for the classes a single frame under-represents.
//
// Balancing rule (batch()): the same number n of samples from every non-empty class, n being the
// size of the smallest non-empty class (optionally capped), the newest n of each, interleaved
// class by class (ground, obstacle, blocked, ground, ...) from the newest down. Interleaving
// matters for SGD: a run of one class would drag the weights towards it before the next class
// is seen. Taking the newest rather than a random subset keeps the batch to the current
// terrain; a class the robot has not seen yet (often blocked, at first) is left out rather than
// padded.
//
// Storage is allocated at construction; push(), batch() and iteration never allocate.
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "nav/farod/label_quadtree.hpp"

namespace nearfar {

inline constexpr int kFarOdFeatures = 240;  // the offline CNN's output per window
using FarOdFeatures = std::span<const float, kFarOdFeatures>;

struct SampleView {
  FarOdFeatures features;
  FarOdLabel label;
  float weight;  // scales the sample's loss (e.g. the label cell's confidence)
  std::int64_t stamp_ns;
};

class SampleRing {
 public:
  // Default 300 per class: two to three frames of ground windows, so ground is refreshed on
  // every frame as the paper has it, and 3 x 300 training steps per epoch keep training well
  // inside the 100 ms per frame. Throws std::invalid_argument if capacity_per_class < 1.
  explicit SampleRing(int capacity_per_class = 300);

  int capacity_per_class() const { return cap_; }

  // Stores a copy of the features, overwriting the oldest sample of that class when its ring
  // is full. Throws std::invalid_argument if weight is not finite and >= 0. No heap allocation.
  void push(FarOdLabel label, FarOdFeatures features, float weight = 1.f,
            std::int64_t stamp_ns = 0);

  int size(FarOdLabel label) const { return count_[index_of(label)]; }
  int size() const { return count_[0] + count_[1] + count_[2]; }
  // Every sample ever pushed into that class's ring (size + overwritten + expired).
  std::int64_t pushed(FarOdLabel label) const { return pushed_[index_of(label)]; }

  // The k-th newest sample of a class, k in [0, size(label)); k = 0 is the newest.
  SampleView newest(FarOdLabel label, int k) const;

  // Drops, class by class from the oldest, samples stamped before older_than_ns: a class the
  // robot has not seen for a long time would otherwise keep training on another terrain's
  // samples. Stops at the first newer sample of each class (stamps are taken as increasing
  // within a class). Returns the number dropped.
  int expire(std::int64_t older_than_ns);
  void clear();

  // The balanced set of samples (see the top of this file); a view that stays valid until the
  // next push, expire or clear.
  class Batch {
   public:
    int size() const { return per_class_ * nclasses_; }
    int per_class() const { return per_class_; }
    SampleView operator[](int i) const {
      return ring_->newest(classes_[i % nclasses_], i / nclasses_);
    }
    struct iterator {
      const Batch* batch;
      int i;
      SampleView operator*() const { return (*batch)[i]; }
      iterator& operator++() {
        ++i;
        return *this;
      }
      bool operator==(const iterator& o) const { return i == o.i; }
    };
    iterator begin() const { return {this, 0}; }
    iterator end() const { return {this, size()}; }

   private:
    friend class SampleRing;
    const SampleRing* ring_ = nullptr;
    FarOdLabel classes_[kFarOdClasses] = {};
    int nclasses_ = 1;  // 1 with per_class_ 0 when empty, so operator[] never divides by 0
    int per_class_ = 0;
  };
  Batch batch(int max_per_class = std::numeric_limits<int>::max()) const;

  // The feature storage, for tests that check it never moves.
  const float* storage() const { return features_.data(); }

 private:
  std::size_t slot(int cls, int k) const;  // storage slot of the k-th newest of a class
  int cap_;
  int head_[kFarOdClasses] = {};   // next slot to write, per class
  int count_[kFarOdClasses] = {};  // samples held, per class
  std::int64_t pushed_[kFarOdClasses] = {};
  std::vector<float> features_;  // [class][slot][feature]
  std::vector<float> weight_;    // [class][slot]
  std::vector<std::int64_t> stamp_;
};

}  // namespace nearfar
