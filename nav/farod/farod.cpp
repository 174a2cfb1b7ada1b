#include "nav/farod/farod.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace nearfar {
namespace {

void require(bool ok, const char* name, const std::string& what, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("farod params: ") + name + " must be " + what +
                                ", got " + std::to_string(got));
}

// Nested blocks name their own parameters; the prefix says which block they belong to.
template <class P>
void nested(const char* block, const P& p) {
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("farod params: ") + block + ": " + e.what());
  }
}

// splitmix64's finaliser: a fixed, platform-independent mix, so the held-out squares are the
// same on every run and machine.
std::uint64_t mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

bool same_geometry(const VehicleMapParams& a, const VehicleMapParams& b) {
  return a.fov_deg == b.fov_deg && a.range_m == b.range_m && a.angle_step_deg == b.angle_step_deg &&
         a.range_step_m == b.range_step_m;
}

}  // namespace

void validate(const FarOdParams& p) {
  nested("pyramid", p.pyramid);
  nested("labels", p.labels);
  nested("quadtree", p.quadtree);
  require(p.ring_per_class >= 1, "ring_per_class", ">= 1", p.ring_per_class);
  nested("classifier", p.classifier);
  require(p.epochs_per_frame >= 1, "epochs_per_frame", ">= 1", p.epochs_per_frame);
  require(p.held_out_fraction >= 0.0 && p.held_out_fraction < 1.0, "held_out_fraction", "in [0, 1)",
          p.held_out_fraction);
  require(std::isfinite(p.held_out_block_m) && p.held_out_block_m > 0.0, "held_out_block_m",
          "finite and > 0", p.held_out_block_m);
  require(p.sample_max_age_s > 0.0, "sample_max_age_s", "> 0 (infinity: never)",
          p.sample_max_age_s);
  nested("far_map", p.far_map);
}

const char* stage_name(FarOdStage s) {
  switch (s) {
    case FarOdStage::kPyramid:
      return "pyramid";
    case FarOdStage::kLabels:
      return "labels";
    case FarOdStage::kFeatures:
      return "features";
    case FarOdStage::kTrain:
      return "train";
    case FarOdStage::kClassify:
      return "classify";
    case FarOdStage::kMap:
      return "map";
  }
  return "?";
}

FarOd::FarOd(const FarOdParams& params, const StereoCalibration& cal, FeatureNet&& net,
             const FarOdWeights& defaults, const VehicleMapParams& map, FarOdTimer timer)
    : p_((validate(params), params)),
      cal_(cal),
      mp_(map),
      timer_(timer),
      pyr_(p_.pyramid, cal),
      labeler_(p_.labels, p_.pyramid, cal),
      tree_(p_.quadtree),
      ring_(p_.ring_per_class),
      clf_(p_.classifier, defaults),
      net_(std::move(net)) {
  if (p_.pyramid.window_w != kFeatureNetCols || p_.pyramid.window_h != kFeatureNetRows)
    throw std::invalid_argument(
        "farod params: pyramid.window_w x window_h must be the feature net's " +
        std::to_string(kFeatureNetCols) + " x " + std::to_string(kFeatureNetRows) + ", got " +
        std::to_string(p_.pyramid.window_w) + " x " + std::to_string(p_.pyramid.window_h));
  const VehicleMap geometry(map);  // validates the map parameters
  if (p_.far_map.max_range_m > map.range_m)
    throw std::invalid_argument(
        "farod params: far_map.max_range_m must be <= the vehicle map's "
        "range_m (" +
        std::to_string(map.range_m) + "), got " + std::to_string(p_.far_map.max_range_m));
  const std::size_t n = labeler_.max_windows();
  labels_.resize(n);
  cells_.resize(n);
  roles_.assign(n, FarOdWindowRole::kUnlabelled);
  probs_.assign(n, FarOdProbs{});
  features_.assign(n * kFarOdFeatures, 0.f);
  views_.resize(n);
  held_features_.assign(n * kFarOdFeatures, 0.f);
  held_labels_.assign(n, FarOdLabel::kGround);
}

void FarOd::check_inputs(const cv::Mat& left, double cloud_scale, const VehicleMap& out) const {
  if (left.empty() || left.type() != CV_8UC3 || left.cols != cal_.width || left.rows != cal_.height)
    throw std::invalid_argument("farod step: the left image must be CV_8UC3 " +
                                std::to_string(cal_.width) + "x" + std::to_string(cal_.height) +
                                " (the calibration's size), got " + std::to_string(left.cols) +
                                "x" + std::to_string(left.rows) + " of type " +
                                std::to_string(left.type()));
  if (!std::isfinite(cloud_scale) || !(cloud_scale > 0.0))
    throw std::invalid_argument("farod step: cloud_scale must be finite and > 0, got " +
                                std::to_string(cloud_scale));
  if (!same_geometry(out.params(), mp_))
    throw std::invalid_argument(
        "farod step: the output vehicle map's geometry differs from the one given at "
        "construction");
}

bool FarOd::held_out(double x, double y) const {
  if (p_.held_out_fraction <= 0.0) return false;
  const auto ix = static_cast<std::int64_t>(std::floor(x / p_.held_out_block_m));
  const auto iy = static_cast<std::int64_t>(std::floor(y / p_.held_out_block_m));
  const std::uint64_t h = mix(mix(static_cast<std::uint64_t>(ix)) ^ static_cast<std::uint64_t>(iy));
  return static_cast<double>(h >> 11) * 0x1.0p-53 < p_.held_out_fraction;
}

FarOdStats FarOd::step(const cv::Mat& left, const PointCloud& cloud, double cloud_scale,
                       const GroundPlane& g, const Pose2& robot_in_odom, std::int64_t stamp_ns,
                       VehicleMap& out) {
  check_inputs(left, cloud_scale, out);
  FarOdStats st;
  const std::int64_t start = timer_ ? timer_() : 0;
  std::int64_t t = start;
  auto lap = [&](FarOdStage s) {
    if (!timer_) return;
    const std::int64_t now = timer_();
    st.stage_ns[static_cast<std::size_t>(index_of(s))] = now - t;
    t = now;
  };

  // The tree is fixed in the odometry frame; a robot that drives towards its edge would
  // have its new labels refused, so it is moved (and forgets) well before the labels reach it.
  const LabelQuadTreeParams& qp = tree_.params();
  if (std::hypot(robot_in_odom.x - qp.centre_x, robot_in_odom.y - qp.centre_y) > 0.25 * qp.side_m)
    tree_.clear(robot_in_odom.x, robot_in_odom.y);

  pyr_.build(left, g);
  lap(FarOdStage::kPyramid);

  const auto& windows = pyr_.windows();
  n_ = windows.size();
  st.windows = static_cast<int>(n_);
  const std::span<WindowLabel> labels(labels_.data(), n_);
  st.stereo_labelled = labeler_.label(pyr_, cloud, cloud_scale, g, labels);
  tree_.decay(stamp_ns);  // lazy decay keeps values right; this returns faded leaves
  labeler_.accumulate(pyr_, labels, robot_in_odom, stamp_ns, tree_);
  labeler_.lookup(pyr_, labels, robot_in_odom, stamp_ns, tree_, {cells_.data(), n_});
  lap(FarOdStage::kLabels);

  for (std::size_t i = 0; i < n_; ++i) views_[i] = pyr_.window(windows[i]);
  if (n_ > 0) net_.extract({views_.data(), n_}, {features_.data(), n_ * kFarOdFeatures});
  lap(FarOdStage::kFeatures);

  if (std::isfinite(p_.sample_max_age_s))
    ring_.expire(stamp_ns - static_cast<std::int64_t>(p_.sample_max_age_s * 1e9));
  std::size_t held = 0;
  for (std::size_t i = 0; i < n_; ++i) {
    roles_[i] = FarOdWindowRole::kUnlabelled;
    FarOdLabel label;
    if (!to_label(cells_[i].decision, label)) continue;
    const auto foot = pyr_.foot_robot(windows[i]);
    if (!foot) continue;  // lookup gives no cell without a foot point; kept for safety
    ++st.labelled[static_cast<std::size_t>(index_of(label))];
    const FarOdFeatures x(features_.data() + i * kFarOdFeatures, kFarOdFeatures);
    // The tree's own foot point, so the split and the labels agree on the location.
    const Pose2 world = robot_in_odom.compose({foot->x(), foot->y(), 0.0});
    if (held_out(world.x, world.y)) {
      roles_[i] = FarOdWindowRole::kHeldOut;
      std::copy(x.begin(), x.end(), held_features_.begin() + held * kFarOdFeatures);
      held_labels_[held++] = label;
    } else {
      roles_[i] = FarOdWindowRole::kTrained;
      ring_.push(label, x, p_.confidence_weights ? cells_[i].confidence : 1.f, stamp_ns);
      ++st.trained;
    }
  }
  st.held_out = static_cast<int>(held);
  const std::span<const float> held_x(held_features_.data(), held * kFarOdFeatures);
  const std::span<const FarOdLabel> held_y(held_labels_.data(), held);
  st.error_rate_before = clf_.error_rate(held_x, held_y);
  st.batch = ring_.batch().size();
  st.train_loss = clf_.train(ring_, p_.epochs_per_frame);
  lap(FarOdStage::kTrain);

  for (std::size_t i = 0; i < n_; ++i)
    probs_[i] = clf_.predict(FarOdFeatures(features_.data() + i * kFarOdFeatures, kFarOdFeatures));
  // One classification per held-out window gives both the confusion and the error rate.
  int wrong = 0;
  for (std::size_t k = 0; k < held; ++k) {
    const FarOdFeatures x(held_features_.data() + k * kFarOdFeatures, kFarOdFeatures);
    const FarOdLabel predicted = clf_.classify(x);
    ++st.held_confusion[static_cast<std::size_t>(index_of(held_labels_[k]))]
                       [static_cast<std::size_t>(index_of(predicted))];
    wrong += predicted != held_labels_[k];
  }
  if (held > 0) st.error_rate = static_cast<float>(wrong) / held;
  lap(FarOdStage::kClassify);

  project_far_od(pyr_, {probs_.data(), n_}, p_.far_map, stamp_ns, robot_in_odom, out);
  lap(FarOdStage::kMap);
  st.total_ns = t - start;
  ++frames_;
  return st;
}

void FarOd::warm_up() {
  const cv::Mat blank(p_.pyramid.window_h, p_.pyramid.window_w, CV_8UC3, cv::Scalar::all(0));
  const std::size_t n = max_windows();
  for (std::size_t i = 0; i < n; ++i) views_[i] = blank;
  if (n > 0) net_.extract({views_.data(), n}, {features_.data(), n * kFarOdFeatures});
  n_ = 0;
}

void FarOd::reset() {
  tree_.clear(p_.quadtree.centre_x, p_.quadtree.centre_y);
  ring_.clear();
  clf_.reset_to_defaults();
  n_ = 0;
  frames_ = 0;
}

}  // namespace nearfar
