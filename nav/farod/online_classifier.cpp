#include "nav/farod/online_classifier.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

using FeatureMap = Eigen::Map<const Eigen::Matrix<float, kFarOdFeatures, 1>>;

void require_finite(const FarOdWeights& w, const char* what) {
  if (!w.allFinite())
    throw std::invalid_argument(std::string("online classifier: ") + what +
                                " must be finite in every entry");
}

void check_weight(float weight) {
  if (!std::isfinite(weight) || weight < 0)
    throw std::invalid_argument("online classifier: sample weight must be finite and >= 0, got " +
                                std::to_string(weight));
}

// Returns the target's sum (which the gradient uses, so that it stays the objective's exact
// derivative).
float check_target(const FarOdProbs& t) {
  float sum = 0.f;
  for (float v : t) {
    if (!(v >= 0) || !std::isfinite(v))
      throw std::invalid_argument("online classifier: target entries must be finite and >= 0");
    sum += v;
  }
  if (std::fabs(sum - 1.f) > 1e-3f)
    throw std::invalid_argument("online classifier: target must sum to 1 (within 1e-3), got " +
                                std::to_string(sum));
  return sum;
}

}  // namespace

FarOdProbs one_hot(FarOdLabel label) {
  FarOdProbs t{};
  t[index_of(label)] = 1.f;
  return t;
}

void validate(const OnlineClassifierParams& p) {
  if (!std::isfinite(p.learning_rate) || p.learning_rate <= 0)
    throw std::invalid_argument(
        "online classifier params: learning_rate must be finite and > 0, got " +
        std::to_string(p.learning_rate));
  if (!std::isfinite(p.weight_decay) || p.weight_decay < 0)
    throw std::invalid_argument(
        "online classifier params: weight_decay must be finite and >= 0, got " +
        std::to_string(p.weight_decay));
  // Beyond 1 the decay step overshoots the defaults and oscillates.
  if (p.learning_rate * p.weight_decay >= 1.f)
    throw std::invalid_argument(
        "online classifier params: learning_rate * weight_decay must be < 1, got " +
        std::to_string(p.learning_rate * p.weight_decay));
}

OnlineClassifier::OnlineClassifier(const OnlineClassifierParams& params,
                                   const FarOdWeights& defaults)
    : p_(params) {
  validate(p_);
  set_defaults(defaults);
  reset_to_defaults();
}

void OnlineClassifier::set_params(const FarOdWeights& w) {
  require_finite(w, "params");
  w_ = w;
}

void OnlineClassifier::set_defaults(const FarOdWeights& w0) {
  require_finite(w0, "defaults");
  w0_ = w0;
}

OnlineClassifier::Logits OnlineClassifier::logits(FarOdFeatures x) const {
  const FeatureMap xm(x.data());
  Logits z;
  z.noalias() = w_.leftCols<kFarOdFeatures>() * xm;
  z += w_.col(kFarOdFeatures);
  return z;
}

FarOdProbs OnlineClassifier::predict(FarOdFeatures x) const {
  const Logits z = logits(x);
  const float m = z.maxCoeff();
  FarOdProbs p;
  float sum = 0.f;
  for (int c = 0; c < kFarOdClasses; ++c) sum += (p[c] = std::exp(z[c] - m));
  for (float& v : p) v /= sum;
  return p;
}

FarOdLabel OnlineClassifier::classify(FarOdFeatures x) const {
  const Logits z = logits(x);
  int best = 0;
  for (int c = 1; c < kFarOdClasses; ++c)
    if (z[c] > z[best]) best = c;
  return static_cast<FarOdLabel>(best);
}

float OnlineClassifier::train_step(FarOdFeatures x, FarOdLabel label, float weight) {
  return train_step(x, one_hot(label), weight);
}

float OnlineClassifier::train_step(FarOdFeatures x, const FarOdProbs& target, float weight) {
  check_weight(weight);
  const float tsum = check_target(target);
  const Logits z = logits(x);
  const float m = z.maxCoeff();
  Logits p;
  for (int c = 0; c < kFarOdClasses; ++c) p[c] = std::exp(z[c] - m);
  const float sum = p.sum();
  const float lse = m + std::log(sum);
  p /= sum;
  float ce = 0.f;
  for (int c = 0; c < kFarOdClasses; ++c) ce -= target[c] * (z[c] - lse);
  const float loss = weight * ce;
  if (!std::isfinite(loss) || !std::isfinite(sum)) {
    ++rejected_;
    return std::numeric_limits<float>::infinity();
  }
  // dCE/dz_c = p_c * sum(t) - t_c, scaled by the weight and the rate.
  Logits g;
  for (int c = 0; c < kFarOdClasses; ++c)
    g[c] = p_.learning_rate * weight * (p[c] * tsum - target[c]);
  // The decay uses the parameters before this step, as the CE gradient above did.
  if (p_.weight_decay > 0) w_ -= (p_.learning_rate * p_.weight_decay) * (w_ - w0_);
  const FeatureMap xm(x.data());
  w_.leftCols<kFarOdFeatures>().noalias() -= g * xm.transpose();
  w_.col(kFarOdFeatures) -= g;
  ++steps_;
  return loss;
}

float OnlineClassifier::train(const SampleRing& ring, int epochs) {
  if (epochs < 1)
    throw std::invalid_argument("online classifier train: epochs must be >= 1, got " +
                                std::to_string(epochs));
  const SampleRing::Batch batch = ring.batch();
  if (batch.size() == 0) return 0.f;
  double total = 0.0;
  int counted = 0;
  for (int e = 0; e < epochs; ++e) {
    total = 0.0;
    counted = 0;
    for (const SampleView s : batch) {
      const float l = train_step(s.features, s.label, s.weight);
      if (std::isfinite(l)) {
        total += l;
        ++counted;
      }
    }
  }
  return counted > 0 ? static_cast<float>(total / counted) : std::numeric_limits<float>::infinity();
}

double OnlineClassifier::objective(FarOdFeatures x, const FarOdProbs& target, float weight) const {
  double z[kFarOdClasses];
  double m = -std::numeric_limits<double>::infinity();
  for (int c = 0; c < kFarOdClasses; ++c) {
    double s = w_(c, kFarOdFeatures);
    for (int j = 0; j < kFarOdFeatures; ++j) s += static_cast<double>(w_(c, j)) * x[j];
    z[c] = s;
    m = std::max(m, s);
  }
  double sum = 0.0;
  for (double v : z) sum += std::exp(v - m);
  const double lse = m + std::log(sum);
  double ce = 0.0;
  for (int c = 0; c < kFarOdClasses; ++c) ce -= target[c] * (z[c] - lse);
  double decay = 0.0;
  for (int i = 0; i < kFarOdParams; ++i) {
    const double d = static_cast<double>(w_.data()[i]) - w0_.data()[i];
    decay += d * d;
  }
  return weight * ce + 0.5 * p_.weight_decay * decay;
}

void OnlineClassifier::gradient(FarOdFeatures x, const FarOdProbs& target, FarOdWeights& grad,
                                float weight) const {
  check_weight(weight);
  const float tsum = check_target(target);
  const FarOdProbs p = predict(x);
  Logits g;
  for (int c = 0; c < kFarOdClasses; ++c) g[c] = weight * (p[c] * tsum - target[c]);
  const FeatureMap xm(x.data());
  grad.leftCols<kFarOdFeatures>().noalias() = g * xm.transpose();
  grad.col(kFarOdFeatures) = g;
  grad += p_.weight_decay * (w_ - w0_);
}

void OnlineClassifier::gradient(FarOdFeatures x, FarOdLabel label, FarOdWeights& grad,
                                float weight) const {
  gradient(x, one_hot(label), grad, weight);
}

float OnlineClassifier::error_rate(const SampleRing& held_out) const {
  int n = 0, wrong = 0;
  for (int c = 0; c < kFarOdClasses; ++c) {
    const auto label = static_cast<FarOdLabel>(c);
    for (int k = 0; k < held_out.size(label); ++k) {
      ++n;
      if (classify(held_out.newest(label, k).features) != label) ++wrong;
    }
  }
  return n > 0 ? static_cast<float>(wrong) / n : std::numeric_limits<float>::quiet_NaN();
}

float OnlineClassifier::error_rate(std::span<const float> features,
                                   std::span<const FarOdLabel> labels) const {
  if (features.size() != labels.size() * kFarOdFeatures)
    throw std::invalid_argument(
        "online classifier error_rate: features must hold 240 floats per "
        "label, got " +
        std::to_string(features.size()) + " for " + std::to_string(labels.size()) + " labels");
  int wrong = 0;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const FarOdFeatures x(features.data() + i * kFarOdFeatures, kFarOdFeatures);
    if (classify(x) != labels[i]) ++wrong;
  }
  return labels.empty() ? std::numeric_limits<float>::quiet_NaN()
                        : static_cast<float>(wrong) / labels.size();
}

}  // namespace nearfar
