#pragma once
// FAR-OD's online classifier (Hadsell et al. sec. 5.2): "a logistic regression trained with
// cross-entropy loss. It has 723 trainable parameters and 3 outputs that represent the 3
// possible classes (ground, obstacle, or blocked). Weight decay is used to regularize the
// regression towards a set of previously learned default parameters. Learning is done by
// stochastic gradient descent" (fixed learning rate 1e-4, sec. 7).
//
// Multinomial logistic regression: p = softmax(W [x; 1]), W is 3 x (240 + 1) = 723 parameters,
// one row of weights and a bias per class. Softmax rather than three independent sigmoids: the
// three labels are mutually exclusive (a window is ground, obstacle or blocked), the paper's
// "cross-entropy loss" over "3 possible classes" is the categorical one, and the outputs then
// form a distribution, so p(ground) is a traversability without renormalising. (Softmax is
// invariant to adding a row to every class; the decay towards the defaults pins that freedom.)
//
// Per sample, with weight a >= 0 and target distribution t (one-hot for a hard label):
//   objective = a * CE(t, p) + lambda/2 * ||W - W_default||^2,   CE = -sum_c t_c log p_c
//   gradient  = a * (p - t) [x; 1]^T + lambda * (W - W_default)
// and one SGD step is W -= learning_rate * gradient. The decay covers the biases too: the
// defaults' biases carry the class priors of the terrain they were learned on. With no
// information (a = 0) the parameters relax geometrically to the defaults, by a factor
// (1 - learning_rate * lambda) per step, never towards zero.
//
// Features are used as given. A step changes the sample's own logits by learning_rate *
// (||x||^2 + 1) times its error, so the rate goes with the feature scale: the paper's 1e-4 with
// 240 features of unit variance (||x||^2 ~ 240) corrects ~2.4% of the error per step, and learns
// a well-separated problem within one epoch of a 3 x 300 ring; features k times larger want the
// rate divided by k^2.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>

#include "nav/farod/label_quadtree.hpp"
#include "nav/farod/sample_ring.hpp"

namespace nearfar {

inline constexpr int kFarOdParams = kFarOdClasses * (kFarOdFeatures + 1);  // 723
// Row c: the 240 weights of class c, then its bias.
using FarOdWeights = Eigen::Matrix<float, kFarOdClasses, kFarOdFeatures + 1, Eigen::RowMajor>;
using FarOdProbs = std::array<float, kFarOdClasses>;  // indexed by index_of(FarOdLabel)

struct OnlineClassifierParams {
  float learning_rate = 1e-4f;  // the paper's fixed rate
  // lambda. A weak pull: with the paper's rate the parameters forget a departure from the
  // defaults with a time constant of 1 / (1e-4 * 0.01) = 1e6 steps, about a thousand frames
  // of one epoch over a full 3 x 300 ring, so the data dominates while it lasts and the defaults
  // return when it does not. A guess to tune on logs; 0 disables the decay.
  float weight_decay = 0.01f;
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const OnlineClassifierParams& p);

class OnlineClassifier {
 public:
  // The parameters start at the defaults. Throws std::invalid_argument on bad parameters or
  // non-finite defaults.
  explicit OnlineClassifier(const OnlineClassifierParams& params = {},
                            const FarOdWeights& defaults = FarOdWeights::Zero());

  const OnlineClassifierParams& options() const { return p_; }
  const FarOdWeights& params() const { return w_; }
  const FarOdWeights& defaults() const { return w0_; }
  // Both throw std::invalid_argument if an entry is not finite. set_defaults loads the
  // "previously learned default parameters" as the decay's target; it does not move params()
  // (reset_to_defaults does).
  void set_params(const FarOdWeights& w);
  void set_defaults(const FarOdWeights& w0);
  void reset_to_defaults() { w_ = w0_; }

  // Class probabilities (they sum to 1). No heap allocation.
  FarOdProbs predict(FarOdFeatures x) const;
  // The most probable class (the lowest index on a tie). No heap allocation.
  FarOdLabel classify(FarOdFeatures x) const;

  // One SGD step on one sample; returns its weighted cross-entropy before the step. A sample
  // whose loss is not finite (non-finite features, overflow) is skipped, counted in
  // rejected_steps(), and returns +inf: one bad window must not poison every later frame.
  // weight must be finite and >= 0; a target must be a distribution (entries >= 0, sum 1 within
  // 1e-3); otherwise std::invalid_argument. No heap allocation.
  float train_step(FarOdFeatures x, FarOdLabel label, float weight = 1.f);
  float train_step(FarOdFeatures x, const FarOdProbs& target, float weight = 1.f);

  // `epochs` passes of SGD over ring.batch(), in its interleaved order; returns the mean
  // per-sample weighted cross-entropy of the last pass (0 for an empty ring, which trains
  // nothing). Throws std::invalid_argument if epochs < 1. No heap allocation.
  float train(const SampleRing& ring, int epochs);

  // The full objective (cross-entropy and decay term) at the current parameters, in double
  // from the float parameters, and its gradient: for gradient checks. No heap allocation.
  double objective(FarOdFeatures x, const FarOdProbs& target, float weight = 1.f) const;
  void gradient(FarOdFeatures x, const FarOdProbs& target, FarOdWeights& grad,
                float weight = 1.f) const;
  void gradient(FarOdFeatures x, FarOdLabel label, FarOdWeights& grad, float weight = 1.f) const;

  // The fraction of samples whose classify() differs from their label: every sample held by
  // the ring (a held-out ring, not the training one), or n windows given as n * 240 features
  // and n labels (std::invalid_argument if the sizes disagree). NaN when there are no samples.
  float error_rate(const SampleRing& held_out) const;
  float error_rate(std::span<const float> features, std::span<const FarOdLabel> labels) const;

  std::int64_t steps() const { return steps_; }
  std::int64_t rejected_steps() const { return rejected_; }

 private:
  using Logits = Eigen::Matrix<float, kFarOdClasses, 1>;
  Logits logits(FarOdFeatures x) const;
  OnlineClassifierParams p_;
  FarOdWeights w_, w0_;
  std::int64_t steps_ = 0, rejected_ = 0;
};

// The one-hot target of a label.
FarOdProbs one_hot(FarOdLabel label);

}  // namespace nearfar
