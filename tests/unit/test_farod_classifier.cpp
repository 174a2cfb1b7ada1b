// FAR-OD's online classifier: a 3-class softmax regression (723 parameters) trained by SGD
// with weight decay towards default parameters. Gradient against finite differences, the decay
// towards the defaults (not zero), learning a separable problem, the validation error.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "nav/farod/online_classifier.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

using Features = std::array<float, kFarOdFeatures>;

FarOdWeights random_weights(std::mt19937& rng, float sigma) {
  std::normal_distribution<float> n(0.f, sigma);
  FarOdWeights w;
  for (int i = 0; i < kFarOdParams; ++i) w.data()[i] = n(rng);
  return w;
}

Features random_features(std::mt19937& rng, float sigma = 1.f) {
  std::normal_distribution<float> n(0.f, sigma);
  Features f;
  for (float& v : f) v = n(rng);
  return f;
}

double distance(const FarOdWeights& a, const FarOdWeights& b) {
  return (a.cast<double>() - b.cast<double>()).norm();
}

// 3 Gaussian clusters in 240-d, unit variance per dimension, means 0.25 * N(0, 1) per
// dimension: about 5.5 standard deviations between two means.
struct Clusters {
  std::array<Features, kFarOdClasses> mean;
  explicit Clusters(std::mt19937& rng) {
    for (Features& m : mean) m = random_features(rng, 0.25f);
  }
  Features draw(std::mt19937& rng, FarOdLabel label) const {
    Features f = random_features(rng);
    for (int j = 0; j < kFarOdFeatures; ++j) f[j] += mean[index_of(label)][j];
    return f;
  }
  void fill(std::mt19937& rng, SampleRing& ring, int per_class) const {
    for (int i = 0; i < per_class; ++i)
      for (int c = 0; c < kFarOdClasses; ++c) {
        const auto l = static_cast<FarOdLabel>(c);
        const Features f = draw(rng, l);
        ring.push(l, FarOdFeatures(f));
      }
  }
};

TEST(FarOdClassifier, HasThePapersParameterCount) {
  EXPECT_EQ(kFarOdParams, 723);
  EXPECT_EQ(FarOdWeights::SizeAtCompileTime, 723);
}

TEST(FarOdClassifier, PredictIsADistributionOrderedLikeTheLogits) {
  std::mt19937 rng(1);
  OnlineClassifier c({}, random_weights(rng, 0.2f));
  for (int k = 0; k < 20; ++k) {
    const Features x = random_features(rng);
    const FarOdProbs p = c.predict(FarOdFeatures(x));
    EXPECT_NEAR(p[0] + p[1] + p[2], 1.f, 1e-6);
    int best = 0;
    for (int i = 1; i < kFarOdClasses; ++i)
      if (p[i] > p[best]) best = i;
    EXPECT_EQ(index_of(c.classify(FarOdFeatures(x))), best);
  }
  // Huge logits neither overflow nor give NaN.
  FarOdWeights w = FarOdWeights::Zero();
  w(0, kFarOdFeatures) = 1000.f;
  w(2, kFarOdFeatures) = -1000.f;
  c.set_params(w);
  const Features zero{};
  const FarOdProbs p = c.predict(FarOdFeatures(zero));
  EXPECT_FLOAT_EQ(p[0], 1.f);
  EXPECT_FLOAT_EQ(p[2], 0.f);
}

// The analytic gradient (in float) against central differences of the objective (in double),
// every one of the 723 entries, the decay term included, for hard and soft targets.
TEST(FarOdClassifier, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(2);
  OnlineClassifierParams op;
  op.weight_decay = 0.3f;
  for (int trial = 0; trial < 4; ++trial) {
    OnlineClassifier c(op, random_weights(rng, 0.1f));
    const FarOdWeights w = random_weights(rng, 0.1f);
    c.set_params(w);
    const Features x = random_features(rng);
    const FarOdProbs target =
        trial < 3 ? one_hot(static_cast<FarOdLabel>(trial)) : FarOdProbs{0.2f, 0.5f, 0.3f};
    const float weight = trial == 1 ? 0.7f : 1.f;
    FarOdWeights g;
    c.gradient(FarOdFeatures(x), target, g, weight);
    ASSERT_GT(g.norm(), 0.1f);
    double worst = 0.0;
    for (int i = 0; i < kFarOdParams; ++i) {
      const float h = 1e-3f;
      FarOdWeights plus = w, minus = w;
      plus.data()[i] += h;
      minus.data()[i] -= h;
      c.set_params(plus);
      const double fp = c.objective(FarOdFeatures(x), target, weight);
      c.set_params(minus);
      const double fm = c.objective(FarOdFeatures(x), target, weight);
      const double step = static_cast<double>(plus.data()[i]) - minus.data()[i];
      const double fd = (fp - fm) / step;
      const double err = std::fabs(g.data()[i] - fd) / std::max(1.0, std::fabs(fd));
      worst = std::max(worst, err);
      ASSERT_LT(err, 1e-3) << "trial " << trial << " param " << i << ": analytic " << g.data()[i]
                           << " vs " << fd;
    }
    c.set_params(w);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2e", worst);
    RecordProperty("worst_relative_error_trial_" + std::to_string(trial), buf);
  }
}

TEST(FarOdClassifier, TrainStepIsOneStepAlongTheGradient) {
  std::mt19937 rng(3);
  OnlineClassifierParams op;
  op.learning_rate = 0.05f;
  op.weight_decay = 0.5f;
  OnlineClassifier c(op, random_weights(rng, 0.1f));
  c.set_params(random_weights(rng, 0.1f));
  const Features x = random_features(rng);
  FarOdWeights g;
  c.gradient(FarOdFeatures(x), FarOdLabel::kObstacle, g, 0.8f);
  const FarOdWeights before = c.params();
  const double loss_before = c.objective(FarOdFeatures(x), one_hot(FarOdLabel::kObstacle), 0.8f);
  const float ce = c.train_step(FarOdFeatures(x), FarOdLabel::kObstacle, 0.8f);
  const FarOdWeights expected = before - op.learning_rate * g;
  EXPECT_LT((c.params() - expected).cwiseAbs().maxCoeff(), 1e-6f);
  // The returned loss is the weighted cross-entropy before the step (the objective minus the
  // decay term), and the step lowered the objective.
  const double decay = 0.5 * op.weight_decay * std::pow(distance(before, c.defaults()), 2);
  EXPECT_NEAR(ce, loss_before - decay, 1e-4);
  EXPECT_LT(c.objective(FarOdFeatures(x), one_hot(FarOdLabel::kObstacle), 0.8f), loss_before);
  EXPECT_EQ(c.steps(), 1);
}

TEST(FarOdClassifier, WithoutInformationParamsRelaxTowardsTheDefaultsNotZero) {
  std::mt19937 rng(4);
  OnlineClassifierParams op;
  op.learning_rate = 0.05f;
  op.weight_decay = 1.f;
  const FarOdWeights defaults = random_weights(rng, 0.5f);
  OnlineClassifier c(op, defaults);
  c.set_params(random_weights(rng, 0.5f));
  const double start = distance(c.params(), defaults);
  ASSERT_GT(start, 1.0);
  double last = start;
  for (int k = 0; k < 200; ++k) {
    const Features x = random_features(rng);
    if (k % 2 == 0) {
      c.train_step(FarOdFeatures(x), static_cast<FarOdLabel>(k % 3), 0.f);  // no weight
    } else {
      // Zero features and the model's own prediction as the target: nothing to learn.
      const Features zero{};
      c.train_step(FarOdFeatures(zero), c.predict(FarOdFeatures(zero)));
    }
    const double d = distance(c.params(), defaults);
    ASSERT_LT(d, last) << "step " << k;
    last = d;
  }
  EXPECT_LT(last, 1e-3 * start);  // 0.95^200 = 3.5e-5
  EXPECT_NEAR(c.params().norm(), defaults.norm(), 1e-3 * defaults.norm());
}

TEST(FarOdClassifier, WithoutDecayUninformativeStepsDoNotMove) {
  std::mt19937 rng(5);
  OnlineClassifierParams op;
  op.learning_rate = 0.05f;
  op.weight_decay = 0.f;
  OnlineClassifier c(op, random_weights(rng, 0.5f));
  const FarOdWeights start = random_weights(rng, 0.5f);
  c.set_params(start);
  for (int k = 0; k < 50; ++k) {
    const Features x = random_features(rng);
    c.train_step(FarOdFeatures(x), FarOdLabel::kGround, 0.f);
  }
  EXPECT_EQ(c.params(), start);
  c.reset_to_defaults();
  EXPECT_EQ(c.params(), c.defaults());
}

TEST(FarOdClassifier, LearnsSeparableClustersFromZeroDefaults) {
  std::mt19937 rng(6);
  const Clusters clusters(rng);
  SampleRing train(300), held_out(300);
  clusters.fill(rng, train, 300);
  clusters.fill(rng, held_out, 300);
  OnlineClassifier c;  // the paper's rate, 1e-4: right for 240 unit-variance features
  const float before = c.error_rate(held_out);
  EXPECT_GT(before, 0.5f);  // all-zero parameters: every window is called ground
  float first = 0.f, loss = 0.f;
  for (int round = 0; round < 10; ++round) {
    loss = c.train(train, 2);
    if (round == 0) first = loss;
  }
  const float after = c.error_rate(held_out);
  EXPECT_LT(after, 0.05f) << "held-out error " << after;
  EXPECT_LT(loss, first);
  EXPECT_EQ(c.steps(), 10 * 2 * 900);
  RecordProperty("held_out_error_before", std::to_string(before));
  RecordProperty("held_out_error_after", std::to_string(after));
}

TEST(FarOdClassifier, ErrorRateOnAHandMadeSet) {
  // Class c's score is feature c: a one-hot window on feature c is classified c.
  FarOdWeights w = FarOdWeights::Zero();
  for (int c = 0; c < kFarOdClasses; ++c) w(c, c) = 1.f;
  OnlineClassifier clf;
  clf.set_params(w);
  std::vector<float> features(4 * kFarOdFeatures, 0.f);
  const int hot[4] = {0, 1, 2, 0};
  for (int i = 0; i < 4; ++i) features[i * kFarOdFeatures + hot[i]] = 1.f;
  // The third window says blocked but is labelled obstacle.
  const std::vector<FarOdLabel> labels = {FarOdLabel::kGround, FarOdLabel::kObstacle,
                                          FarOdLabel::kObstacle, FarOdLabel::kGround};
  EXPECT_FLOAT_EQ(clf.error_rate(features, labels), 0.25f);
  SampleRing ring(4);
  for (int i = 0; i < 4; ++i)
    ring.push(labels[i], FarOdFeatures(features.data() + i * kFarOdFeatures, kFarOdFeatures));
  EXPECT_FLOAT_EQ(clf.error_rate(ring), 0.25f);
  EXPECT_TRUE(std::isnan(clf.error_rate(SampleRing(1))));
  EXPECT_THROW(clf.error_rate(std::span<const float>(features).first(100), labels),
               std::invalid_argument);
}

TEST(FarOdClassifier, NonFiniteSampleIsSkippedNotLearned) {
  std::mt19937 rng(7);
  OnlineClassifier c({}, random_weights(rng, 0.1f));
  Features x = random_features(rng);
  x[17] = std::numeric_limits<float>::quiet_NaN();
  const FarOdWeights before = c.params();
  EXPECT_TRUE(std::isinf(c.train_step(FarOdFeatures(x), FarOdLabel::kGround)));
  EXPECT_EQ(c.params(), before);
  EXPECT_EQ(c.rejected_steps(), 1);
  EXPECT_EQ(c.steps(), 0);
}

TEST(FarOdClassifier, PredictAndTrainDoNotAllocate) {
  std::mt19937 rng(8);
  OnlineClassifier c({}, random_weights(rng, 0.1f));
  SampleRing ring(50);
  const Clusters clusters(rng);
  clusters.fill(rng, ring, 50);
  const Features x = random_features(rng);
  FarOdWeights g;
  ASSERT_EQ(probe_news(), 2);
  float sink = 0.f;
  const Allocations a = count_allocations([&] {
    sink += c.predict(FarOdFeatures(x))[1];
    sink += c.train_step(FarOdFeatures(x), FarOdLabel::kBlocked);
    sink += c.train(ring, 3);
    c.gradient(FarOdFeatures(x), FarOdLabel::kGround, g);
    sink += c.error_rate(ring);
  });
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(FarOdClassifier, BadParametersThrow) {
  auto make = [](float lr, float decay) {
    OnlineClassifierParams p;
    p.learning_rate = lr;
    p.weight_decay = decay;
    return OnlineClassifier(p);
  };
  EXPECT_THROW(make(0.f, 0.f), std::invalid_argument);
  EXPECT_THROW(make(std::nanf(""), 0.f), std::invalid_argument);
  EXPECT_THROW(make(1e-4f, -1.f), std::invalid_argument);
  EXPECT_THROW(make(0.5f, 2.f), std::invalid_argument);  // the decay step would overshoot
  FarOdWeights bad = FarOdWeights::Zero();
  bad(1, 3) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(OnlineClassifier({}, bad), std::invalid_argument);
  OnlineClassifier c;
  EXPECT_THROW(c.set_defaults(bad), std::invalid_argument);
  const Features x{};
  EXPECT_THROW(c.train_step(FarOdFeatures(x), FarOdProbs{0.5f, 0.2f, 0.1f}), std::invalid_argument);
  EXPECT_THROW(c.train_step(FarOdFeatures(x), FarOdLabel::kGround, -1.f), std::invalid_argument);
  EXPECT_THROW(c.train(SampleRing(1), 0), std::invalid_argument);
  try {
    make(1e-4f, -1.f);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("weight_decay"), std::string::npos) << e.what();
  }
}

}  // namespace
