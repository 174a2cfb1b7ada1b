// BlockMatcher (DisparityParams::Algo::rt_bm): no heap allocation per call; accuracy on
// rendered frames against their depth; exact behaviour on synthetic pairs. This
// file replaces the global operator new to count allocations, so it is a binary of its own.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "hal/sim/renderer.hpp"
#include "hal/sim/world.hpp"
#include "nav/stereo/block_matcher.hpp"
#include "nav/stereo/disparity.hpp"

#include "alloc_probe.hpp"

using namespace nearfar;
using namespace nearfar::sim;

namespace {

void report(const char* what, const Allocations& a) {
  std::printf("%-36s %4ld operator new, %4ld heap allocations in all%s\n", what, a.news, a.mallocs,
              kCountsMalloc ? "" : " (malloc counted only under ASan)");
}

std::string world_path(const char* name) {
  return std::string(NEARFAR_SOURCE_DIR) + "/hal/sim/worlds/" + name + ".yaml";
}

DisparityParams rt_bm(int num_disparities = 48) {
  DisparityParams p;
  p.algo = DisparityParams::Algo::rt_bm;
  p.num_disparities = num_disparities;
  return p;
}

cv::Mat grey(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return g;
}

// ---- allocations -------------------------------------------------------------------------

TEST(BlockMatcher, AllocatesNothingPerCall) {
  const World w = load_world(world_path("course1"));
  CameraParams cp;
  cp.width = 320;
  cp.height = 240;
  StereoRenderer renderer(w, cp);
  cv::Mat left, right, disp;
  renderer.render(w.start, left, right, nullptr, 1.f, 1.f, 1.f, 3);
  const cv::Mat gl = grey(left), gr = grey(right);

  EXPECT_EQ(DisparityParams{}.algo, DisparityParams::Algo::rt_bm) << "rt_bm is the default";
  BlockMatcher matcher(gl.size(), rt_bm());
  cv::Mat first(gl.size(), CV_32F);  // made by the caller: the first call allocates nothing
  const Allocations first_call = count_allocations([&] { matcher.compute(gl, gr, first); });
  matcher.compute(gl, gr, disp);
  const Allocations direct = count_allocations([&] {
    for (int i = 0; i < 9; ++i) matcher.compute(gl, gr, disp);
  });
  DisparityEngine engine(DisparityParams{}, left.size());  // BGR in: the engine's grey buffers
  engine.compute(left, right, disp);
  const Allocations via_engine = count_allocations([&] {
    for (int i = 0; i < 9; ++i) engine.compute(left, right, disp);
  });
  SpeckleFilter speckles(disp.size(), 50, 2.f);
  const Allocations speckle = count_allocations([&] { speckles.apply(disp); });
  auto bm = cv::StereoBM::create(48, 9);
  cv::Mat d16;
  bm->compute(gl, gr, d16);
  const Allocations bare = count_allocations([&] {
    for (int i = 0; i < 9; ++i) bm->compute(gl, gr, d16);
  });

  report("BlockMatcher::compute, first call", first_call);
  report("BlockMatcher::compute, calls 2..10", direct);
  report("DisparityEngine rt_bm BGR, calls 2..10", via_engine);
  report("SpeckleFilter::apply", speckle);
  report("  bare cv::StereoBM, calls 2..10", bare);
  for (const Allocations* a : {&first_call, &direct, &via_engine, &speckle}) {
    EXPECT_EQ(a->news, 0);
    EXPECT_LE(a->mallocs, 0);
  }
  EXPECT_GT(bare.news + bare.mallocs, 0) << "the counter sees OpenCV's per-call allocations";
}

// Quality on real pairs (Middlebury motorcycle, aloe) against bare StereoBM: in
// test_stereo_middlebury.cpp, with the OpenCV matchers.

// ---- rendered frames: against the renderer's depth -----------------------------------------

TEST(BlockMatcherSim, MatchesRenderedDepth) {
  for (const char* world : {"field", "course1"}) {
    const World w = load_world(world_path(world));
    for (int width : {320, 160}) {
      CameraParams cp;
      cp.width = width;
      cp.height = width * 3 / 4;
      StereoRenderer renderer(w, cp);
      cv::Mat left, right, depth, disp;
      renderer.render(w.start, left, right, &depth, 1.f, 1.f, 1.f, 11);
      DisparityEngine engine(rt_bm(), left.size());
      engine.compute(left, right, disp);
      const double fb = renderer.calibration().fx * renderer.calibration().baseline_m;
      long valid = 0, close = 0;
      for (int v = 0; v < disp.rows; ++v)
        for (int u = 0; u < disp.cols; ++u) {
          const float d = disp.at<float>(v, u);
          const std::uint16_t mm = depth.at<std::uint16_t>(v, u);
          if (!(d > 0) || mm == 0) continue;
          ++valid;
          if (std::abs(d - fb * 1000.0 / mm) <= 1.0) ++close;
        }
      const double frac = valid ? static_cast<double>(close) / valid : 0;
      std::printf("%s %dx%d: %ld valid pixels (%.0f%%), %.1f%% within 1 px of the truth\n", world,
                  width, cp.height, valid, 100.0 * valid / (width * cp.height), 100 * frac);
      EXPECT_GT(valid, width * cp.height / 4) << world << " " << width;
      EXPECT_GE(frac, 0.90) << world << " " << width;
    }
  }
}

// ---- synthetic pairs -----------------------------------------------------------------------

// Random dots, blurred so that resampling them at fractional shifts is faithful.
cv::Mat texture(cv::Size size, double sigma, int seed) {
  cv::Mat t(size, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(t, cv::RNG::UNIFORM, 0, 256);
  if (sigma > 0) cv::GaussianBlur(t, t, {0, 0}, sigma);
  cv::normalize(t, t, 0, 255, cv::NORM_MINMAX);
  return t;
}

// right(x) = left(x + d): the pair of a fronto-parallel plane at disparity d.
cv::Mat shifted(const cv::Mat& left, double d) {
  cv::Mat mapx(left.size(), CV_32F), mapy(left.size(), CV_32F), right;
  for (int v = 0; v < left.rows; ++v)
    for (int u = 0; u < left.cols; ++u) {
      mapx.at<float>(v, u) = static_cast<float>(u + d);
      mapy.at<float>(v, u) = static_cast<float>(v);
    }
  cv::remap(left, right, mapx, mapy, cv::INTER_CUBIC, cv::BORDER_REFLECT);
  return right;
}

TEST(BlockMatcherSynthetic, ConstantShiftComesBack) {
  const cv::Size size(200, 120);
  for (double shift : {13.0, 13.25, 13.5, 13.75, 30.4}) {
    const cv::Mat left = texture(size, 1.2, 5), right = shifted(left, shift);
    BlockMatcher matcher(size, rt_bm(48));
    cv::Mat disp;
    matcher.compute(left, right, disp);
    // Columns whose block and match lie inside both images.
    long inside = 0, valid = 0, rounded = 0;
    double sum = 0;
    for (int v = 4; v < size.height - 4; ++v)
      for (int u = 47 + 4; u < size.width - 4 - static_cast<int>(std::ceil(shift)); ++u) {
        ++inside;
        const float d = disp.at<float>(v, u);
        if (!(d > 0)) continue;
        ++valid;
        sum += d;
        if (std::abs(d - shift) < 0.5) ++rounded;
      }
    const double mean = valid ? sum / valid : 0;
    std::printf("shift %5.2f: %ld of %ld matched, %ld within 0.5 px, mean %.3f\n", shift, valid,
                inside, rounded, mean);
    EXPECT_GE(valid, inside * 95 / 100) << shift;
    EXPECT_GE(rounded, valid * 99 / 100) << shift;
    EXPECT_NEAR(mean, shift, 0.1) << shift;
  }
}

// The left band (columns 4 .. 50 at 48 disparities, block 9): a column u searches 0 .. u - 4,
// from u = 19 on. Where the true shift is in that range it comes back as in the middle of the
// image; where it is not, the column has no match of its own and must say so, not offer the
// best wrong one.
TEST(BlockMatcherSynthetic, LeftBandMatchesWhatItSeesAndRefusesTheRest) {
  const cv::Size size(200, 120);
  for (double shift : {6.0, 13.0, 22.5, 30.4}) {
    const cv::Mat left = texture(size, 1.2, 9), right = shifted(left, shift);
    BlockMatcher matcher(size, rt_bm(48));
    cv::Mat disp;
    matcher.compute(left, right, disp);
    long in_range = 0, good = 0, out_of_range = 0, wrong = 0, narrow = 0;
    for (int v = 4; v < size.height - 4; ++v)
      for (int u = 4; u < 47 + 4; ++u) {
        const float d = disp.at<float>(v, u);
        const bool matched = d > 0;
        if (u < 19) {
          narrow += matched;              // fewer than 16 disparities: never matched
        } else if (u - 4 >= shift + 1) {  // the shift and its subpixel neighbour in range
          ++in_range;
          good += matched && std::abs(d - shift) < 0.5;
        } else if (u - 4 < shift - 1) {
          ++out_of_range;
          wrong += matched;
        }
      }
    std::printf("shift %5.2f: band in range %ld, %ld right; out of range %ld, %ld matched\n", shift,
                in_range, good, out_of_range, wrong);
    EXPECT_EQ(narrow, 0) << shift;
    EXPECT_GE(good, in_range * 95 / 100) << shift;
    EXPECT_LE(wrong, out_of_range / 100) << shift;
    EXPECT_GT(shift < 20 ? in_range : out_of_range, 0) << shift;
  }
}

// A flat patch (no texture at all), a faint one (texture well below the strong dots') and a
// patch of vertical stripes every 6 px (identical costs every 6 disparities) in random dots.
TEST(BlockMatcherSynthetic, TextureAndUniquenessReject) {
  const cv::Size size(240, 120);
  cv::Mat left = texture(size, 1.0, 7);
  const cv::Rect flat(70, 20, 40, 40), faint(140, 20, 40, 40), stripes(70, 70, 60, 40);
  left(flat).setTo(128);
  cv::Mat weak = texture(faint.size(), 1.0, 8);
  weak.convertTo(left(faint), CV_8U, 6.0 / 255, 125);  // 125 .. 131
  for (int u = 0; u < stripes.width; ++u) left(stripes).col(u).setTo(u % 6 < 3 ? 60 : 190);
  const cv::Mat right = shifted(left, 10);
  // Share of valid pixels inside r, 5 px in (a block radius, and the Sobel's reach).
  auto valid_in = [](const cv::Mat& d, cv::Rect r) {
    const cv::Mat inner = d(cv::Rect(r.x + 5, r.y + 5, r.width - 10, r.height - 10));
    return static_cast<double>(cv::countNonZero(inner > 0)) / static_cast<double>(inner.total());
  };
  const cv::Rect dots(190, 20, 40, 90);
  DisparityParams p = rt_bm(48);
  cv::Mat d;
  BlockMatcher(size, p).compute(left, right, d);
  std::printf("valid: flat %.2f, stripes %.2f, faint %.2f, dots %.2f\n", valid_in(d, flat),
              valid_in(d, stripes), valid_in(d, faint), valid_in(d, dots));
  EXPECT_EQ(valid_in(d, flat), 0) << "no texture";
  EXPECT_EQ(valid_in(d, stripes), 0) << "periodic: not unique";
  EXPECT_GT(valid_in(d, faint), 0.5) << "faint texture passes the default threshold";
  EXPECT_GT(valid_in(d, dots), 0.9);
  p.texture_threshold = 1000;  // faint blocks sum to a few hundred, the dots' to thousands
  BlockMatcher(size, p).compute(left, right, d);
  EXPECT_EQ(valid_in(d, faint), 0);
  EXPECT_GT(valid_in(d, dots), 0.9);
}

TEST(SpeckleFilter, RemovesSmallBlobsKeepsLargeOnes) {
  cv::Mat d(60, 80, CV_32F, cv::Scalar(-1));
  d(cv::Rect(5, 5, 20, 20)).setTo(10);     // 400 px: kept
  d(cv::Rect(40, 5, 7, 7)).setTo(30);      // 49 px: removed
  d(cv::Rect(40, 30, 10, 4)).setTo(20);    // 40 px at 20 ...
  d(cv::Rect(40, 34, 10, 4)).setTo(22.5);  // ... touching 40 px at 22.5: one step too many
  d(cv::Rect(60, 30, 10, 5)).setTo(5);     // 50 + 50 px in steps of 2: one blob of 100
  d(cv::Rect(60, 35, 10, 5)).setTo(7);
  d.at<float>(0, 0) = 3;  // the border is left alone
  d.at<float>(50, 5) = 0.f;
  SpeckleFilter f(d.size(), 50, 2.f);
  f.apply(d);
  EXPECT_EQ(cv::countNonZero(d == 10), 400);
  EXPECT_EQ(cv::countNonZero(d == 30), 0);
  EXPECT_EQ(cv::countNonZero(d == 20) + cv::countNonZero(d == 22.5), 0);
  EXPECT_EQ(cv::countNonZero(d == 5) + cv::countNonZero(d == 7), 100);
  EXPECT_EQ(d.at<float>(0, 0), 3.f);
  EXPECT_EQ(d.at<float>(50, 5), 0.f) << "an invalid pixel stays as it was";
  EXPECT_EQ(cv::countNonZero(d == -1), 80 * 60 - 400 - 100 - 2);

  cv::Mat wrong(60, 80, CV_16S);
  EXPECT_THROW(f.apply(wrong), std::invalid_argument);
  EXPECT_THROW(SpeckleFilter({2, 60}, 50, 2.f), std::invalid_argument);
  EXPECT_THROW(SpeckleFilter({80, 60}, -1, 2.f), std::invalid_argument);
}

// The definition, as a flood fill: 4-connected blobs of valid pixels (the border excluded) whose
// steps change the disparity by at most max_diff; blobs under min_size pixels become -1.
void reference_speckles(cv::Mat& d, int min_size, float max_diff) {
  const int w = d.cols, h = d.rows;
  std::vector<int> blob_of(static_cast<std::size_t>(w * h), -1), queue;
  float* p = d.ptr<float>();
  auto inside = [&](int i) { return i % w > 0 && i % w < w - 1 && i / w > 0 && i / w < h - 1; };
  for (int s0 = 0; s0 < w * h; ++s0) {
    if (blob_of[s0] >= 0 || !inside(s0) || !(p[s0] > 0)) continue;
    queue.assign(1, s0);
    blob_of[s0] = s0;
    for (std::size_t k = 0; k < queue.size(); ++k) {
      const int i = queue[k];
      for (const int j : {i - 1, i + 1, i - w, i + w})
        if (inside(j) && blob_of[j] < 0 && p[j] > 0 && std::abs(p[j] - p[i]) <= max_diff) {
          blob_of[j] = s0;
          queue.push_back(j);
        }
    }
    if (static_cast<int>(queue.size()) < min_size)
      for (const int i : queue) p[i] = -1.f;
  }
}

// Random disparity images (smooth ramps, steps, holes, noise), against the definition.
TEST(SpeckleFilter, AgreesWithFloodFillOnRandomImages) {
  cv::RNG rng(11);
  for (int trial = 0; trial < 40; ++trial) {
    const int w = rng.uniform(3, 90), h = rng.uniform(3, 70);
    cv::Mat d(h, w, CV_32F);
    const float slope = rng.uniform(0.f, 1.5f);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        float v = 5.f + slope * static_cast<float>(x % 13) + static_cast<float>(y / 9) * 3.f;
        v += rng.uniform(-1.5f, 1.5f);
        if (rng.uniform(0.f, 1.f) < 0.2f) v = rng.uniform(0, 3) == 0 ? 0.f : -1.f;
        d.at<float>(y, x) = v;
      }
    const int min_size = rng.uniform(0, 60);
    const float max_diff = rng.uniform(0.5f, 3.f);
    cv::Mat want = d.clone();
    reference_speckles(want, min_size, max_diff);
    SpeckleFilter f(d.size(), min_size, max_diff);
    f.apply(d);
    ASSERT_EQ(cv::countNonZero(d != want), 0)
        << "trial " << trial << ": " << w << "x" << h << " min_size " << min_size;
  }
}

TEST(BlockMatcher, RejectsBadParametersAndImages) {
  DisparityParams p = rt_bm();
  p.block_size = 23;  // 23^2 * 2 * 31 > 32767
  try {
    BlockMatcher m({320, 240}, p);
    ADD_FAILURE() << "block_size 23 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("DisparityParams.block_size = 23"), std::string::npos)
        << e.what();
  }
  p.block_size = 21;
  EXPECT_NO_THROW(BlockMatcher({320, 240}, p));
  EXPECT_THROW(BlockMatcher({56, 40}, rt_bm()), std::invalid_argument);
  BlockMatcher m({160, 120}, rt_bm());
  cv::Mat ok(120, 160, CV_8UC1, cv::Scalar(0)), d;
  EXPECT_THROW(m.compute(ok, cv::Mat(120, 160, CV_8UC3), d), std::invalid_argument);
  EXPECT_THROW(m.compute(cv::Mat(100, 160, CV_8UC1), ok, d), std::invalid_argument);
  m.compute(ok, ok, d);
  EXPECT_EQ(cv::countNonZero(d > 0), 0) << "a black pair has nothing to match";
}

}  // namespace
