// FAR-OD's per-class ring buffer: capacity per class, oldest overwritten, class-balanced and
// interleaved batches, no allocation after construction.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "nav/farod/sample_ring.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

// A feature vector that names its sample: [0] = id, [1] = class, the rest a pattern of the id.
std::array<float, kFarOdFeatures> tagged(int id, FarOdLabel label) {
  std::array<float, kFarOdFeatures> f;
  for (int j = 0; j < kFarOdFeatures; ++j) f[j] = static_cast<float>(id * 1000 + j);
  f[0] = static_cast<float>(id);
  f[1] = static_cast<float>(index_of(label));
  return f;
}

void push_tagged(SampleRing& r, FarOdLabel label, int id) {
  const auto f = tagged(id, label);
  r.push(label, FarOdFeatures(f), 1.f, id);
}

TEST(FarOdSampleRing, OldestAreOverwrittenAndCapacityHolds) {
  SampleRing r(5);
  for (int i = 0; i < 8; ++i) {
    push_tagged(r, FarOdLabel::kGround, i);
    EXPECT_LE(r.size(FarOdLabel::kGround), 5);
  }
  EXPECT_EQ(r.size(FarOdLabel::kGround), 5);
  EXPECT_EQ(r.size(FarOdLabel::kObstacle), 0);
  EXPECT_EQ(r.pushed(FarOdLabel::kGround), 8);
  for (int k = 0; k < 5; ++k) {
    const SampleView s = r.newest(FarOdLabel::kGround, k);
    EXPECT_EQ(s.features[0], 7 - k);  // 7 newest ... 3 oldest; 0..2 were overwritten
    EXPECT_EQ(s.stamp_ns, 7 - k);
    EXPECT_EQ(s.label, FarOdLabel::kGround);
    // The whole vector was copied, not just its head.
    EXPECT_EQ(s.features[kFarOdFeatures - 1], (7 - k) * 1000 + kFarOdFeatures - 1);
  }
  EXPECT_THROW(r.newest(FarOdLabel::kGround, 5), std::out_of_range);
  EXPECT_THROW(r.newest(FarOdLabel::kObstacle, 0), std::out_of_range);
}

TEST(FarOdSampleRing, ClassesDoNotOverwriteEachOther) {
  SampleRing r(4);
  push_tagged(r, FarOdLabel::kObstacle, 1);
  for (int i = 0; i < 100; ++i) push_tagged(r, FarOdLabel::kGround, 100 + i);
  ASSERT_EQ(r.size(FarOdLabel::kObstacle), 1);
  EXPECT_EQ(r.newest(FarOdLabel::kObstacle, 0).features[0], 1);
  EXPECT_EQ(r.newest(FarOdLabel::kObstacle, 0).features[1], index_of(FarOdLabel::kObstacle));
}

TEST(FarOdSampleRing, SwampedClassIsBalancedInTheBatch) {
  SampleRing r(300);
  for (int i = 0; i < 1000; ++i) {
    push_tagged(r, FarOdLabel::kGround, i);
    if (i % 100 == 0) push_tagged(r, FarOdLabel::kObstacle, 5000 + i / 100);
  }
  ASSERT_EQ(r.size(FarOdLabel::kGround), 300);
  ASSERT_EQ(r.size(FarOdLabel::kObstacle), 10);
  const SampleRing::Batch b = r.batch();
  EXPECT_EQ(b.per_class(), 10);
  ASSERT_EQ(b.size(), 20);  // blocked is empty: left out, not padded
  int per[kFarOdClasses] = {};
  int i = 0;
  for (const SampleView s : b) {
    ++per[index_of(s.label)];
    EXPECT_EQ(s.features[1], index_of(s.label));
    // Interleaved: ground, obstacle, ground, ...; newest first within each class.
    EXPECT_EQ(s.label, i % 2 == 0 ? FarOdLabel::kGround : FarOdLabel::kObstacle) << i;
    if (s.label == FarOdLabel::kGround) {
      EXPECT_EQ(s.features[0], 999 - i / 2);
    }
    if (s.label == FarOdLabel::kObstacle) {
      EXPECT_EQ(s.features[0], 5009 - i / 2);
    }
    ++i;
  }
  EXPECT_EQ(i, 20);
  EXPECT_EQ(per[0], 10);
  EXPECT_EQ(per[1], 10);
  EXPECT_EQ(per[2], 0);
}

TEST(FarOdSampleRing, BatchOfThreeClassesAndTheCap) {
  SampleRing r(50);
  for (int i = 0; i < 40; ++i) push_tagged(r, FarOdLabel::kGround, i);
  for (int i = 0; i < 25; ++i) push_tagged(r, FarOdLabel::kBlocked, 100 + i);
  for (int i = 0; i < 30; ++i) push_tagged(r, FarOdLabel::kObstacle, 200 + i);
  const SampleRing::Batch all = r.batch();
  EXPECT_EQ(all.per_class(), 25);
  EXPECT_EQ(all.size(), 75);
  EXPECT_EQ(all[0].label, FarOdLabel::kGround);
  EXPECT_EQ(all[1].label, FarOdLabel::kObstacle);
  EXPECT_EQ(all[2].label, FarOdLabel::kBlocked);
  const SampleRing::Batch capped = r.batch(7);
  EXPECT_EQ(capped.size(), 21);
  EXPECT_EQ(capped[20].label, FarOdLabel::kBlocked);
  EXPECT_EQ(capped[20].features[0], 124 - 6);  // the 7th newest blocked
}

TEST(FarOdSampleRing, EmptyAndSingleClassBatches) {
  SampleRing r(10);
  const SampleRing::Batch none = r.batch();
  EXPECT_EQ(none.size(), 0);
  EXPECT_TRUE(none.begin() == none.end());
  for (int i = 0; i < 3; ++i) push_tagged(r, FarOdLabel::kBlocked, i);
  const SampleRing::Batch b = r.batch();
  EXPECT_EQ(b.size(), 3);
  EXPECT_EQ(b[0].features[0], 2);
  EXPECT_EQ(r.batch(0).size(), 0);
}

TEST(FarOdSampleRing, ExpireDropsTheOldestOfEachClass) {
  SampleRing r(10);
  for (int i = 0; i < 6; ++i) push_tagged(r, FarOdLabel::kGround, i);    // stamps 0..5
  for (int i = 0; i < 3; ++i) push_tagged(r, FarOdLabel::kObstacle, i);  // stamps 0..2
  EXPECT_EQ(r.expire(2), 4);  // ground 0, 1 and obstacle 0, 1
  EXPECT_EQ(r.size(FarOdLabel::kGround), 4);
  EXPECT_EQ(r.size(FarOdLabel::kObstacle), 1);
  EXPECT_EQ(r.newest(FarOdLabel::kGround, 3).features[0], 2);
  EXPECT_EQ(r.newest(FarOdLabel::kGround, 0).features[0], 5);
  push_tagged(r, FarOdLabel::kObstacle, 9);  // the ring goes on after an expiry
  EXPECT_EQ(r.newest(FarOdLabel::kObstacle, 0).features[0], 9);
  EXPECT_EQ(r.newest(FarOdLabel::kObstacle, 1).features[0], 2);
  r.clear();
  EXPECT_EQ(r.size(), 0);
  EXPECT_EQ(r.batch().size(), 0);
}

TEST(FarOdSampleRing, PushAndBatchDoNotAllocateOrMoveStorage) {
  SampleRing r(100);
  const float* storage = r.storage();
  const auto g = tagged(1, FarOdLabel::kGround), o = tagged(2, FarOdLabel::kObstacle);
  ASSERT_EQ(probe_news(), 2);  // the counter itself counts
  float sum = 0.f;
  const Allocations a = count_allocations([&] {
    for (int i = 0; i < 1000; ++i) {
      r.push(FarOdLabel::kGround, FarOdFeatures(g), 1.f, i);
      if (i % 10 == 0) r.push(FarOdLabel::kObstacle, FarOdFeatures(o), 1.f, i);
    }
    for (const SampleView s : r.batch()) sum += s.features[0];
    r.expire(500);
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
  EXPECT_EQ(r.storage(), storage);
  EXPECT_EQ(sum, 100 * 1.f + 100 * 2.f);
}

TEST(FarOdSampleRing, BadArgumentsThrow) {
  EXPECT_THROW(SampleRing(0), std::invalid_argument);
  SampleRing r(3);
  const auto f = tagged(0, FarOdLabel::kGround);
  EXPECT_THROW(r.push(FarOdLabel::kGround, FarOdFeatures(f), -1.f), std::invalid_argument);
  EXPECT_THROW(r.push(FarOdLabel::kGround, FarOdFeatures(f), std::nanf("")), std::invalid_argument);
  EXPECT_EQ(r.size(), 0);
}

}  // namespace
