#pragma once
// FAR-OD, the long-range obstacle detector of Hadsell et al. (secs. 5-6), one frame at a time:
// the building blocks of nav/farod/ composed into the paper's per-frame pipeline,
//   1. pyramid    the leveled, distance-normalized pyramid of the left image (pyramid.hpp)
//   2. labels     stereo labels of the windows, accumulated in the quad-tree at their foot
//                 points, and every window's training label looked up there (stereo_labels.hpp)
//   3. features   the offline CNN's 240 floats for every window (feature_net.hpp)
//   4. train      the labelled windows that are not held out go into the per-class ring, and
//                 the online classifier takes epochs_per_frame SGD passes over its balanced
//                 batch (sample_ring.hpp, online_classifier.hpp)
//   5. classify   every window, and the held-out windows' error rate
//   6. map        cost + confidence 5-35 m into the caller's VehicleMap (far_map.hpp)
//
// Held-out windows: a deterministic fraction of the labelled windows is never trained on, so
// that their error rate is a validation error (the paper's Fig. 8). The split is spatial:
// a window is held out when its foot point falls in a held-out square of held_out_block_m in
// the odometry frame (a hash of the square's index against held_out_fraction). Windows overlap
// by 3/4 and a location is seen again by the next frames, so a split by window index would
// validate on pixels and locations trained on a moment before; a location's square stays
// held out in every frame that sees it.
//
// The error rate is measured after this frame's training, on the classifier that classifies
// this frame's pyramid and makes the map the planner gets: it is that map's error. Held-out
// windows never reach the ring, so training on this frame cannot have seen them.
// error_rate_before (the same windows before the update) is reported too: the error of
// yesterday's parameters on today's terrain, which shows how much one frame of training helps.
//
// Stage times: nav/ reads no clock (it does not include hal/, and in lockstep simulation the
// composition root decides what time is). The caller injects a timer, e.g. &hal::wall_ns or
// &hal::thread_cpu_ns, as the navigator measures its stage_ns with hal::wall_ns; without one
// every stage time is 0.
//
// Cost (tests/bench/bench_farod.cpp, -O2, one OpenCV thread, course 1 frames, the shipped
// model): ~0.1 ms of CPU per window in the features (dnn's forward, ~97% of a frame), the rest
// ~3 ms (pyramid ~4.5 ms wall, labels ~0.7, training ~0.3, classification ~0.1, map ~0.3). The
// window count is the knob: ~360 windows with FarOdParams' pyramid (~37 ms), ~870 with the
// pyramid's defaults (~80 ms).
//
// Not thread-safe: one FarOd per worker thread, and the accessors read the last step()'s
// results, so read them on that thread between steps (copy what another thread needs).
#include <array>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "nav/core/calibration.hpp"
#include "nav/core/geometry.hpp"
#include "nav/core/ground_plane.hpp"
#include "nav/core/point_cloud.hpp"
#include "nav/farod/far_map.hpp"
#include "nav/farod/feature_net.hpp"
#include "nav/farod/label_quadtree.hpp"
#include "nav/farod/online_classifier.hpp"
#include "nav/farod/pyramid.hpp"
#include "nav/farod/sample_ring.hpp"
#include "nav/farod/stereo_labels.hpp"
#include "nav/map/vehicle_map.hpp"

namespace nearfar {

struct FarOdParams {
  // For a 320x240 left image (the calibration's size). The features are ~97% of a frame's cost
  // and scale with the window count; with the pyramid's defaults (windows 5 band px apart, 3/4
  // overlapping, bands as wide as the image) a frame takes ~80 ms of one core, over the 50 ms
  // goal (tests/bench/bench_farod.cpp). So: windows 10 band px (0.9 m) apart, half overlapping
  // (a location is still seen by two windows across, and again by the next frames), and bands
  // at most 400 band px (36 m of ground) wide, which only trims the sides of the bands past
  // ~28 m (a 66 deg camera sees 1.3 m across per metre of depth), ahead of the robot where
  // the far map matters. nav.farod.window_stride / max_band_width set them.
  PyramidParams pyramid{.window_stride = 10, .max_band_width = 400};
  StereoLabelParams labels;
  // Odometry frame. The root is moved to the robot (and forgets, which the 20 s half-life
  // would soon do anyway) when the robot is more than a quarter of side_m from its centre.
  LabelQuadTreeParams quadtree;
  int ring_per_class = 300;  // the ring's capacity per class
  OnlineClassifierParams classifier;
  int epochs_per_frame = 1;  // SGD passes over the ring's balanced batch per frame
  // Scale each sample's loss by its label's confidence. Off: the two confidences are not
  // comparable (a blocked label's is this frame's stereo confidence, up to 1 at once; a ground
  // or obstacle cell's is the tree's evidence / confident_count, 0.2 after one sighting), so
  // weighting would hand the class balance the ring keeps back to blocked, and the classifier
  // learns to call every uncertain window blocked. The paper weights no samples; cells below
  // the tree's decision thresholds are not trained on at all.
  bool confidence_weights = false;
  // Fraction of the held_out_block_m squares whose windows are held out for validation, in
  // [0, 1). 0.2: a fifth of the labels is worth a validation curve; the ring gets the rest.
  double held_out_fraction = 0.2;
  // 2 m: wider than a window's ground footprint (0.45 m across, up to 1.8 m deep at 10 m)
  // and than odometry drift between the frames that see a location, so a held-out window
  // shares few pixels with a trained one.
  double held_out_block_m = 2.0;
  // Ring samples older than this are dropped each frame (SampleRing::expire). Infinite: the
  // ring's own replacement refreshes it; a finite value would empty the obstacle ring on a
  // long obstacle-free stretch, and the batch would then teach ground alone.
  double sample_max_age_s = std::numeric_limits<double>::infinity();
  FarMapParams far_map;
};

// Throws std::invalid_argument naming the first bad parameter ("farod params: NAME must be
// RULE, got VALUE"), including those of the nested building blocks.
void validate(const FarOdParams& p);

// The stages of step(), in order (the list at the top of this file).
enum class FarOdStage : int { kPyramid, kLabels, kFeatures, kTrain, kClassify, kMap };
inline constexpr int kFarOdStages = 6;
inline constexpr int index_of(FarOdStage s) {
  return static_cast<int>(s);
}
const char* stage_name(FarOdStage s);  // "pyramid", "labels", "features", ...

// Nanoseconds on some monotonic timeline (e.g. hal::wall_ns); a plain function pointer, so
// calling it cannot allocate.
using FarOdTimer = std::int64_t (*)();

// What each window was used for this frame.
enum class FarOdWindowRole : std::uint8_t {
  kUnlabelled,  // no training label (unknown, uncertain, or at least half blocked)
  kTrained,     // pushed into the ring
  kHeldOut,     // labelled, counted in the error rate, never trained on
};

using FarOdConfusion = std::array<std::array<int, kFarOdClasses>, kFarOdClasses>;

// The windows a confusion holds, and the fraction of them off its diagonal (NaN for none).
// Inline: the shell's reports use them, and its fuzz build links no FAR-OD code.
inline long confusion_total(const FarOdConfusion& m) {
  long n = 0;
  for (const auto& row : m)
    for (int v : row) n += v;
  return n;
}
inline double pooled_error(const FarOdConfusion& m) {
  const long n = confusion_total(m);
  long right = 0;
  for (std::size_t l = 0; l < m.size(); ++l) right += m[l][l];
  return n > 0 ? static_cast<double>(n - right) / static_cast<double>(n)
               : std::numeric_limits<double>::quiet_NaN();
}
// "ground a/b/c, obstacle d/e/f, blocked g/h/i": each label's windows as ground/obstacle/blocked,
// for the shell and the replay's report.
inline std::string confusion_text(const FarOdConfusion& m) {
  char text[160];
  std::snprintf(text, sizeof text, "ground %d/%d/%d, obstacle %d/%d/%d, blocked %d/%d/%d", m[0][0],
                m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]);
  return text;
}

struct FarOdStats {
  int windows = 0;          // pyramid windows this frame
  int stereo_labelled = 0;  // windows stereo labelled this frame (StereoLabeler::label)
  // Training labels (quad-tree lookups that to_label accepts), per class (index_of), held out
  // or not.
  std::array<int, kFarOdClasses> labelled{};
  int held_out = 0;  // of those, held out
  int trained = 0;   // of those, pushed into the ring (labelled - held_out)
  // Error rate on the held-out windows after this frame's training, and before it; NaN when
  // nothing is held out.
  float error_rate = std::numeric_limits<float>::quiet_NaN();
  float error_rate_before = std::numeric_limits<float>::quiet_NaN();
  // The held-out windows after this frame's training, [label][prediction] by index_of: the
  // diagonal is what error_rate counts right. Which classes the errors confuse (obstacle for
  // blocked is not ground for obstacle) and, summed over frames, the pooled rate.
  FarOdConfusion held_confusion{};
  // Mean weighted cross-entropy of the last epoch (OnlineClassifier::train); 0 when the ring is
  // empty.
  float train_loss = 0.f;
  int batch = 0;  // samples per epoch (the ring's balanced batch)
  std::array<std::int64_t, kFarOdStages> stage_ns{};  // by index_of(stage); 0 without a timer
  std::int64_t total_ns = 0;
  double ms(FarOdStage s) const { return 1e-6 * static_cast<double>(stage_ns[index_of(s)]); }
  double total_ms() const { return 1e-6 * static_cast<double>(total_ns); }
};

class FarOd {
 public:
  // cal: the rectified left image step() gets (its size, fx, fy, cx, cy, baseline, mount);
  // net: the feature network, moved in; defaults: the classifier's starting parameters and
  // the target of its weight decay (FarOdWeights::Zero() for the untrained mode, or a
  // farod_defaults.yaml of tools/farod_train); map: the geometry of the VehicleMaps step()
  // writes. Allocates every buffer step() uses. Throws std::invalid_argument on bad
  // parameters, non-finite defaults, a calibration the pyramid refuses, pyramid windows
  // other than the net's 20 x 11, or a far map range beyond the map's.
  FarOd(const FarOdParams& params, const StereoCalibration& cal, FeatureNet&& net,
        const FarOdWeights& defaults, const VehicleMapParams& map, FarOdTimer timer = nullptr);

  // One frame. left: the rectified left image, CV_8UC3 BGR of the calibration's size. cloud:
  // FAST-OD's robot-frame stereo cloud of this frame, its pixels cloud_scale times smaller than
  // left's (2 for a 160x120 cloud). g: this frame's ground plane (not valid: no band is valid,
  // no window, nothing learned, an empty map). robot_in_odom: the robot's pose at the frame,
  // odometry frame; stamp_ns: the frame's stamp on the injected Clock's timeline. out: cleared,
  // then the far map of this frame (out.pose = robot_in_odom, out.stamp_ns = stamp_ns).
  // Throws std::invalid_argument, before changing anything, if left has another size or type,
  // cloud_scale is not finite and > 0, or out's geometry is not the constructor's.
  // Heap allocation after construction happens in two places only, both in OpenCV, and
  // that is why FAR-OD runs on a worker off the real-time path: dnn's forward() inside
  // FeatureNet::extract allocates its layer buffers on every call (measured with
  // tests/data/farod/good.onnx: ~870 allocations for a frame of 867 windows, 4 forwards of
  // 256; a frame without windows runs none), and DistancePyramid::build zeroes each band that
  // is not valid this frame with cv::Mat::setTo, one allocation each (up to 24 a frame: all of
  // them when the plane is not valid). The rest of step() allocates nothing (the tests count).
  FarOdStats step(const cv::Mat& left, const PointCloud& cloud, double cloud_scale,
                  const GroundPlane& g, const Pose2& robot_in_odom, std::int64_t stamp_ns,
                  VehicleMap& out);

  // Forgets every label, ring sample and frame; the classifier goes back to its defaults.
  void reset();

  // One forward of the feature net over as many (blank) windows as a frame can have, and
  // nothing else changes (no frame, label or sample; the accessors' spans become empty). dnn's
  // forward allocates its layer buffers on every call: the first calls grow the calling
  // thread's heap (on the robot, under mlockall, faulting every page in while holding the
  // process's memory-map lock), later ones reuse it. A worker calls this on its own thread
  // before the loop starts, so that growth happens while nothing has a deadline.
  void warm_up();

  // The classifier's parameters (--save-params writes them) and loading them (a warm-up
  // drive's, for --mode far-trained). set_params throws std::invalid_argument on a non-finite
  // entry; the decay target stays the defaults.
  const FarOdWeights& params() const { return clf_.params(); }
  void set_params(const FarOdWeights& w) { clf_.set_params(w); }
  const OnlineClassifier& classifier() const { return clf_; }

  // The last step()'s results, for pictures and logs; each span has one entry per
  // pyramid().windows() entry of that frame.
  const DistancePyramid& pyramid() const { return pyr_; }
  std::span<const WindowLabel> stereo_labels() const { return {labels_.data(), n_}; }
  std::span<const LabelCell> training_labels() const { return {cells_.data(), n_}; }
  std::span<const FarOdWindowRole> roles() const { return {roles_.data(), n_}; }
  std::span<const FarOdProbs> probabilities() const { return {probs_.data(), n_}; }
  // n x 240 floats, row i the features of window i.
  std::span<const float> features() const { return {features_.data(), n_ * kFarOdFeatures}; }

  const LabelQuadTree& label_tree() const { return tree_; }
  const SampleRing& ring() const { return ring_; }
  const FeatureNet& net() const { return net_; }
  const FarOdParams& params_in_use() const { return p_; }
  const StereoCalibration& calibration() const { return cal_; }
  std::int64_t frames() const { return frames_; }
  // The most windows a frame can have (the size of every per-window buffer).
  std::size_t max_windows() const { return labels_.size(); }

 private:
  bool held_out(double x, double y) const;
  void check_inputs(const cv::Mat& left, double cloud_scale, const VehicleMap& out) const;

  FarOdParams p_;
  StereoCalibration cal_;
  VehicleMapParams mp_;
  FarOdTimer timer_;
  DistancePyramid pyr_;
  StereoLabeler labeler_;
  LabelQuadTree tree_;
  SampleRing ring_;
  OnlineClassifier clf_;
  FeatureNet net_;
  std::size_t n_ = 0;  // windows of the last frame
  std::vector<WindowLabel> labels_;
  std::vector<LabelCell> cells_;
  std::vector<FarOdWindowRole> roles_;
  std::vector<FarOdProbs> probs_;
  std::vector<float> features_;
  std::vector<cv::Mat> views_;  // window views into the pyramid's band images
  // The held-out windows' features and labels, packed for OnlineClassifier::error_rate.
  std::vector<float> held_features_;
  std::vector<FarOdLabel> held_labels_;
  std::int64_t frames_ = 0;
};

}  // namespace nearfar
