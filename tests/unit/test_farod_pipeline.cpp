// The FAR-OD pipeline (nav/farod/farod.hpp) on a synthetic drive: flat textured ground with
// rows of green boxes, ray cast through the shared 320x240 test camera as the robot drives
// forward a metre per frame. The stereo cloud is exact (160x120, cloud_scale 2, as FAST-OD's),
// the ground plane analytic, the feature net tests/data/farod/good.onnx (random weights: the
// classifier has to learn from features nobody trained for this scene).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "nav/farod/farod.hpp"
#include "nav/stereo/rectifier.hpp"
#include "tests/unit/farod_test_camera.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

using V = Eigen::Vector3d;

const std::string kModel = std::string(NEARFAR_SOURCE_DIR) + "/tests/data/farod/good.onnx";

struct Box {  // axis-aligned, odometry (world) frame
  V lo, hi;
};

// Rows of 0.6 m boxes, 0.8 m high, staggered so that the camera sees past the near ones.
std::vector<Box> course() {
  std::vector<Box> b;
  for (int row = 0; row < 9; ++row) {
    const double x = 9.0 + 4.0 * row;
    for (int col = 0; col < 3; ++col) {
      const double y = -6.0 + 5.0 * col + ((row % 2) ? 2.5 : 0.0);
      b.push_back({V(x, y - 0.3, 0.0), V(x + 0.6, y + 0.3, 0.8)});
    }
  }
  return b;
}

std::uint32_t hash2(std::int64_t a, std::int64_t b) {
  std::uint64_t z = static_cast<std::uint64_t>(a) * 0x9e3779b97f4a7c15ULL ^
                    static_cast<std::uint64_t>(b) * 0xc2b2ae3d27d4eb4fULL;
  z = (z ^ (z >> 29)) * 0xbf58476d1ce4e5b9ULL;
  return static_cast<std::uint32_t>(z >> 32);
}

// Nearest hit of the ray o + t d (robot frame; the robot at odometry x = rx, y = 0, yaw 0).
// Returns the depth t (d . cam.z = 1) and whether it hit a box; t > 1e8: sky.
double cast(const std::vector<Box>& boxes, double rx, const V& o, const V& d, bool& on_box) {
  double best = d.z() < 0 ? -o.z() / d.z() : 1e9;
  on_box = false;
  for (const Box& b : boxes) {
    const V lo = b.lo - V(rx, 0, 0), hi = b.hi - V(rx, 0, 0);
    double t0 = 0, t1 = 1e9;
    for (int a = 0; a < 3; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        if (o[a] < lo[a] || o[a] > hi[a]) t1 = -1;
        continue;
      }
      double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 <= t1 && t0 > 0 && t0 < best) {
      best = t0;
      on_box = true;
    }
  }
  return best;
}

// Ground plane z = 0 of the test camera in disparity space and in the robot frame.
GroundPlane flat_plane(const StereoCalibration& c) {
  const test::TestCamera cam = test::test_camera(c, 0.0);
  const V n(cam.x.z(), cam.y.z(), cam.z.z());
  const double k = c.fx * c.baseline_m / c.camera_height_m;
  GroundPlane g;
  g.valid = true;
  g.disparity = {-k * n.x() / c.fx, -k * n.y() / c.fy,
                 -k * (n.z() - n.x() * c.cx / c.fx - n.y() * c.cy / c.fy)};
  g.normal = V(0, 0, 1);
  g.offset_m = 0.0;
  return g;
}

struct Frame {
  cv::Mat left;
  PointCloud cloud;
  Pose2 pose;
  std::int64_t stamp_ns = 0;
};

// The view at odometry x = rx: ground a sandy texture of 0.1 m tiles, boxes green with
// vertical stripes, sky pale blue; the cloud every pixel of the 160x120 image.
Frame render(const StereoCalibration& cal, const std::vector<Box>& boxes, double rx, int k) {
  const test::TestCamera cam = test::test_camera(cal, 0.0);
  Frame f;
  f.pose = {rx, 0.0, 0.0};
  f.stamp_ns = static_cast<std::int64_t>(k) * 1'000'000'000;
  f.left.create(cal.height, cal.width, CV_8UC3);
  for (int v = 0; v < cal.height; ++v) {
    for (int u = 0; u < cal.width; ++u) {
      const V d = cam.x * ((u - cal.cx) / cal.fx) + cam.y * ((v - cal.cy) / cal.fy) + cam.z;
      bool on_box = false;
      const double t = cast(boxes, rx, cam.o, d, on_box);
      cv::Vec3b px(235, 205, 170);
      if (t < 1e8) {
        const V p = cam.o + t * d + V(rx, 0, 0);
        if (on_box) {
          const int s =
              (hash2(static_cast<std::int64_t>(std::floor(p.y() * 8 + p.x() * 8)), 7) & 31);
          px = cv::Vec3b(static_cast<uchar>(10 + s), static_cast<uchar>(60 + 2 * s),
                         static_cast<uchar>(10 + s));
        } else {
          const int s = static_cast<int>(hash2(static_cast<std::int64_t>(std::floor(p.x() * 10)),
                                               static_cast<std::int64_t>(std::floor(p.y() * 10))) &
                                         31);
          px = cv::Vec3b(static_cast<uchar>(150 + s), static_cast<uchar>(190 + s),
                         static_cast<uchar>(215 + s));
        }
      }
      f.left.at<cv::Vec3b>(v, u) = px;
    }
  }
  const StereoCalibration c = scale_calibration(cal, {160, 120});
  f.cloud.reserve(160 * 120);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const double xn = (u - c.cx) / c.fx, yn = (v - c.cy) / c.fy;
      bool on_box = false;
      const double t = cast(boxes, rx, cam.o, cam.x * xn + cam.y * yn + cam.z, on_box);
      if (t > 60.0) continue;
      const V p = camera_to_robot(c, V(xn * t, yn * t, t));
      f.cloud.push({static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()),
                    static_cast<float>(u), static_cast<float>(v),
                    static_cast<float>(c.fx * c.baseline_m / t)});
    }
  }
  return f;
}

struct Drive {
  StereoCalibration cal = test::farod_test_calibration();
  std::vector<Box> boxes = course();
  GroundPlane g = flat_plane(cal);
  std::vector<Frame> frames;
  explicit Drive(int n) {
    for (int k = 0; k < n; ++k) frames.push_back(render(cal, boxes, 1.0 * k, k));
  }
};

const Drive& drive() {
  static const Drive d(12);
  return d;
}

// The test net's features are not the unit-variance features the paper's 1e-4 is for
// (online_classifier.hpp: the rate goes with 1 / scale^2): their rms is ~0.34 and they vary
// across windows by ~0.03 per dimension, so the class difference is a small, ill-conditioned
// direction. A dozen frames are a short drive, too: 50x the rate and 40 epochs a frame learn
// in it what a trained net's features would let the paper's settings learn. The pyramid's
// denser default tiling (windows 3/4 overlapping, not FarOdParams' cheaper half) gives those
// frames twice the labels.
FarOdParams learning_params() {
  FarOdParams p;
  p.pyramid = PyramidParams{};
  p.classifier.learning_rate = 5e-3f;
  p.epochs_per_frame = 40;
  return p;
}

FarOd make_farod(const FarOdParams& p = learning_params(), FarOdTimer timer = nullptr) {
  return FarOd(p, drive().cal, FeatureNet::from_file(kModel), FarOdWeights::Zero(),
               VehicleMapParams{}, timer);
}

// Per-class recall of held-out windows this frame (ground, obstacle), counts added to n.
void held_out_recall(const FarOd& f, std::array<int, 2>& right, std::array<int, 2>& n) {
  const auto roles = f.roles();
  for (std::size_t i = 0; i < roles.size(); ++i) {
    FarOdLabel label;
    if (roles[i] != FarOdWindowRole::kHeldOut ||
        !to_label(f.training_labels()[i].decision, label) || label == FarOdLabel::kBlocked)
      continue;
    const FarOdProbs& p = f.probabilities()[i];
    const auto best = static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
    ++n[index_of(label)];
    right[index_of(label)] += best == index_of(label);
  }
}

}  // namespace

TEST(FarodPipeline, AfterAFewFramesHeldOutGroundAndObstacleWindowsAreSeparated) {
  FarOd f = make_farod();
  VehicleMap out;
  std::array<int, 2> right{}, n{};
  float first_error_before = std::numeric_limits<float>::quiet_NaN();
  double late_error = 0;
  int late_frames = 0;
  for (std::size_t k = 0; k < drive().frames.size(); ++k) {
    const Frame& fr = drive().frames[k];
    const FarOdStats st = f.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, fr.stamp_ns, out);
    EXPECT_GT(st.windows, 100) << k;
    EXPECT_EQ(st.trained + st.held_out, st.labelled[0] + st.labelled[1] + st.labelled[2]) << k;
    EXPECT_EQ(st.trained, static_cast<int>(std::count(f.roles().begin(), f.roles().end(),
                                                      FarOdWindowRole::kTrained)));
    if (k >= drive().frames.size() - 5) held_out_recall(f, right, n);
    if (st.held_out > 0) {
      EXPECT_TRUE(std::isfinite(st.error_rate)) << k;
      EXPECT_TRUE(std::isfinite(st.error_rate_before)) << k;
    }
    // The confusion holds every held-out window once, in its label's row, and its off-diagonal
    // is the error rate.
    int held = 0, wrong = 0;
    for (int l = 0; l < kFarOdClasses; ++l) {
      int row = 0;
      for (int c = 0; c < kFarOdClasses; ++c) {
        row += st.held_confusion[l][c];
        if (c != l) wrong += st.held_confusion[l][c];
      }
      held += row;
      EXPECT_LE(row, st.labelled[l]) << k << " class " << l;
    }
    EXPECT_EQ(held, st.held_out) << k;
    if (held > 0) {
      EXPECT_NEAR(double(wrong) / held, st.error_rate, 1e-6) << k;
    }
    if (k == 0) first_error_before = st.error_rate_before;
    if (k >= drive().frames.size() - 5 && st.held_out > 0) {
      late_error += st.error_rate;
      ++late_frames;
    }
  }
  ASSERT_GE(n[0], 20) << "too few held-out ground windows to measure";
  ASSERT_GE(n[1], 10) << "too few held-out obstacle windows to measure";
  const double rg = double(right[0]) / n[0], ro = double(right[1]) / n[1];
  // A classifier that separates nothing gets a balanced accuracy over the two classes of 0.5
  // at best (the untrained one, all weights 0, ties every window to ground: 1 and 0). With
  // the weak random test net about 0.9 and 0.6 are reached.
  EXPECT_GT(rg, 0.7) << right[0] << "/" << n[0];
  EXPECT_GT(ro, 0.45) << right[1] << "/" << n[1];
  EXPECT_GT(0.5 * (rg + ro), 0.65) << rg << " " << ro;
  ASSERT_GT(late_frames, 0);
  EXPECT_LT(late_error / late_frames, 0.35);
  // Training did it: before any, the zero weights call every window ground, and most of the
  // first frame's held-out windows are obstacles.
  EXPECT_GT(first_error_before, 0.5);
}

TEST(FarodPipeline, ErrorRateIsNaNWithNoLabels) {
  FarOd f = make_farod();
  VehicleMap out;
  const Frame& fr = drive().frames[0];
  const PointCloud empty(16);
  const FarOdStats st = f.step(fr.left, empty, 2.0, drive().g, fr.pose, fr.stamp_ns, out);
  EXPECT_GT(st.windows, 100);
  EXPECT_EQ(st.stereo_labelled, 0);
  EXPECT_EQ(st.held_out, 0);
  EXPECT_EQ(st.trained, 0);
  EXPECT_TRUE(std::isnan(st.error_rate));
  EXPECT_TRUE(std::isnan(st.error_rate_before));
  EXPECT_EQ(st.train_loss, 0.f);
  // Labels but nothing held out: NaN too, and every labelled window trained on.
  FarOdParams none_held = learning_params();
  none_held.held_out_fraction = 0.0;
  FarOd g = make_farod(none_held);
  const FarOdStats s1 = g.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, fr.stamp_ns, out);
  EXPECT_GT(s1.trained, 20);
  EXPECT_EQ(s1.held_out, 0);
  EXPECT_TRUE(std::isnan(s1.error_rate));
  // Without a plane no band is valid: no windows, an empty map, still NaN.
  GroundPlane none;
  const FarOdStats s2 = f.step(fr.left, fr.cloud, 2.0, none, fr.pose, fr.stamp_ns + 1, out);
  EXPECT_EQ(s2.windows, 0);
  EXPECT_TRUE(std::isnan(s2.error_rate));
}

TEST(FarodPipeline, TheFarMapHasCostAtTheBoxesLittleOnOpenGroundAndNothingNearerThan5m) {
  FarOd f = make_farod();
  VehicleMap out;
  for (const Frame& fr : drive().frames)
    f.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, fr.stamp_ns, out);
  const Frame& last = drive().frames.back();
  EXPECT_EQ(out.stamp_ns, last.stamp_ns);
  EXPECT_EQ(out.pose.x, last.pose.x);
  double box_cost = 0, box_n = 0, open_cost = 0, open_n = 0;
  int near_known = 0, far_known = 0;
  for (int a = 0; a < out.angles(); ++a) {
    for (int r = 0; r < out.ranges(); ++r) {
      if (out.confidence(a, r) <= 0.f) continue;
      const double range = out.range_of(r);
      if (range < 5.0 - 1e-9) {
        ++near_known;
        continue;
      }
      ++far_known;
      const Vec2 c = out.centre_of(a, r);
      const double wx = c.x + last.pose.x, wy = c.y;
      // Distance to the nearest box's footprint (the windows' feet sit in front of it).
      double dist = 1e9;
      for (const Box& b : drive().boxes) {
        const double dx = std::max({b.lo.x() - wx, 0.0, wx - b.hi.x()});
        const double dy = std::max({b.lo.y() - wy, 0.0, wy - b.hi.y()});
        dist = std::min(dist, std::hypot(dx, dy));
      }
      if (range > 12.0) continue;  // where stereo taught it: ranges it has seen labelled
      if (dist < 0.3) {
        box_cost += out.cost(a, r);
        ++box_n;
      } else if (dist > 1.5) {
        open_cost += out.cost(a, r);
        ++open_n;
      }
    }
  }
  EXPECT_EQ(near_known, 0);
  EXPECT_GT(far_known, 1000);
  ASSERT_GT(box_n, 10);
  ASSERT_GT(open_n, 100);
  EXPECT_GT(box_cost / box_n, 0.5) << box_n;
  EXPECT_LT(open_cost / open_n, 0.3) << open_n;
}

TEST(FarodPipeline, TwoRunsOnTheSameFramesAgreeExactly) {
  FarOd a = make_farod(), b = make_farod();
  VehicleMap oa, ob;
  // The worker's warm-up before its first frame changes nothing that a frame gives.
  b.warm_up();
  EXPECT_EQ(b.frames(), 0);
  EXPECT_TRUE(b.features().empty());
  EXPECT_EQ(b.ring().size(), 0);
  for (std::size_t k = 0; k < 4; ++k) {
    const Frame& fr = drive().frames[k];
    const FarOdStats sa = a.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, fr.stamp_ns, oa);
    const FarOdStats sb = b.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, fr.stamp_ns, ob);
    EXPECT_EQ(sa.held_out, sb.held_out);
    EXPECT_EQ(sa.train_loss, sb.train_loss);
    EXPECT_TRUE(std::equal(a.features().begin(), a.features().end(), b.features().begin(),
                           b.features().end()))
        << k;
  }
  EXPECT_TRUE(a.params() == b.params());
  // reset() returns to the defaults and forgets the labels.
  a.reset();
  EXPECT_TRUE(a.params() == FarOdWeights::Zero());
  EXPECT_EQ(a.ring().size(), 0);
  EXPECT_EQ(a.label_tree().size(), 0);
}

std::int64_t g_fake_ns = 0;
std::int64_t fake_timer() {
  return g_fake_ns += 1000;
}

TEST(FarodPipeline, StageTimesComeFromTheInjectedTimerOnly) {
  FarOd f = make_farod(learning_params(), &fake_timer);
  VehicleMap out;
  const Frame& fr = drive().frames[0];
  const FarOdStats st = f.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, fr.stamp_ns, out);
  for (int s = 0; s < kFarOdStages; ++s) EXPECT_EQ(st.stage_ns[s], 1000) << s;
  EXPECT_EQ(st.total_ns, 6000);
  EXPECT_STREQ(stage_name(FarOdStage::kFeatures), "features");
  FarOd untimed = make_farod();
  const FarOdStats s0 = untimed.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, 0, out);
  EXPECT_EQ(s0.total_ns, 0);
}

TEST(FarodPipeline, StepAllocatesNothingAfterWarmUpButInsideTheNetsForward) {
  ASSERT_EQ(probe_news(), 2) << "the allocation counter does not count";
  FarOd f = make_farod();
  VehicleMap out;
  const auto& fr = drive().frames;
  for (int k = 0; k < 3; ++k)
    f.step(fr[k].left, fr[k].cloud, 2.0, drive().g, fr[k].pose, fr[k].stamp_ns, out);
  // No windows, so no forward: nothing may allocate (the pyramid zeroes its invalid bands
  // in place).
  GroundPlane none;
  const Allocations idle =
      count_allocations([&] { f.step(fr[3].left, fr[3].cloud, 2.0, none, fr[3].pose, 1, out); });
  EXPECT_EQ(idle.news, 0);
  EXPECT_LE(idle.mallocs, 0);
  // A full frame allocates exactly what the net's forward allocates on the same windows.
  FarOdStats st;
  const Allocations full = count_allocations([&] {
    st = f.step(fr[4].left, fr[4].cloud, 2.0, drive().g, fr[4].pose, fr[4].stamp_ns, out);
  });
  ASSERT_GT(st.windows, 0);
  FeatureNet net = FeatureNet::from_file(kModel);
  std::vector<cv::Mat> views;
  for (const PyramidWindow& w : f.pyramid().windows()) views.push_back(f.pyramid().window(w));
  std::vector<float> feats(views.size() * kFarOdFeatures);
  net.extract(views, feats);  // warm-up, as f's net was
  const Allocations net_only = count_allocations([&] { net.extract(views, feats); });
  EXPECT_EQ(full.news, net_only.news);
  if (full.mallocs >= 0) {
    EXPECT_EQ(full.mallocs, net_only.mallocs);
  }
  RecordProperty("forward_news", static_cast<int>(net_only.news));
  RecordProperty("forward_mallocs", static_cast<int>(net_only.mallocs));
  std::printf("step: %ld new, %ld malloc; the net's forward alone: %ld new, %ld malloc\n",
              full.news, full.mallocs, net_only.news, net_only.mallocs);
}

TEST(FarodPipeline, WrongInputsAndBadParametersAreRefusedNamingWhatIsWrong) {
  auto message = [](auto&& fn) -> std::string {
    try {
      fn();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  FarOd f = make_farod();
  VehicleMap out;
  const Frame& fr = drive().frames[0];
  cv::Mat small(120, 160, CV_8UC3, cv::Scalar::all(0));
  std::string m = message([&] { f.step(small, fr.cloud, 2.0, drive().g, fr.pose, 0, out); });
  EXPECT_NE(m.find("320x240"), std::string::npos) << m;
  cv::Mat gray(240, 320, CV_8UC1, cv::Scalar::all(0));
  EXPECT_NE(
      message([&] { f.step(gray, fr.cloud, 2.0, drive().g, fr.pose, 0, out); }).find("CV_8UC3"),
      std::string::npos);
  m = message([&] { f.step(fr.left, fr.cloud, 0.0, drive().g, fr.pose, 0, out); });
  EXPECT_NE(m.find("cloud_scale"), std::string::npos) << m;
  VehicleMapParams other;
  other.angle_step_deg = 2.0;
  VehicleMap wrong(other);
  m = message([&] { f.step(fr.left, fr.cloud, 2.0, drive().g, fr.pose, 0, wrong); });
  EXPECT_NE(m.find("geometry"), std::string::npos) << m;
  EXPECT_EQ(f.frames(), 0);  // refused before anything changed

  struct Bad {
    const char* name;
    void (*set)(FarOdParams&);
  };
  const Bad bad[] = {
      {"held_out_fraction", [](FarOdParams& p) { p.held_out_fraction = 1.0; }},
      {"held_out_block_m", [](FarOdParams& p) { p.held_out_block_m = 0.0; }},
      {"epochs_per_frame", [](FarOdParams& p) { p.epochs_per_frame = 0; }},
      {"ring_per_class", [](FarOdParams& p) { p.ring_per_class = 0; }},
      {"sample_max_age_s", [](FarOdParams& p) { p.sample_max_age_s = -1.0; }},
      {"pyramid", [](FarOdParams& p) { p.pyramid.bands = 0; }},
      {"classifier", [](FarOdParams& p) { p.classifier.learning_rate = -1.f; }},
      {"far_map", [](FarOdParams& p) { p.far_map.max_range_m = 1.0; }},
      {"window_w", [](FarOdParams& p) { p.pyramid.window_w = 22; }},
  };
  for (const Bad& b : bad) {
    FarOdParams p = learning_params();
    b.set(p);
    m = message([&] { make_farod(p); });
    EXPECT_NE(m.find(b.name), std::string::npos) << b.name << ": " << m;
  }
  FarOdParams p;
  p.far_map.max_range_m = 45.0;  // beyond the 40 m vehicle map
  m = message([&] { make_farod(p); });
  EXPECT_NE(m.find("max_range_m"), std::string::npos) << m;
}
