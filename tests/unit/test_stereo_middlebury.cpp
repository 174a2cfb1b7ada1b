// DisparityEngine (OpenCV BM and SGBM, and our rt_bm against bare BM) on real image pairs from
// Debian packages, against bare OpenCV matchers with
// OpenCV's own defaults (same num_disparities and block size) on the same pair:
//  - Middlebury 2014 "Motorcycle" (python3-skimage: skimage.data.stereo_motorcycle), with its
//    ground-truth disparity (a .npz, read by npz_reader.hpp), evaluated at half size;
//  - Middlebury 2006 "Aloe" (opencv-doc's sample data), with the aloeGT.png shipped beside it
//    (full-size disparities as grey levels, 0 = unknown), evaluated at quarter size.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "nav/stereo/disparity.hpp"
#include "npz_reader.hpp"

using namespace nearfar;

namespace {

const std::string kSkimage = "/usr/lib/python3/dist-packages/skimage/data/";
const std::string kOpenCvDoc = "/usr/share/doc/opencv-doc/examples/data/";

bool have(const std::string& path) {
  return std::filesystem::exists(path);
}

// (left, right) -> CV_32F disparity in pixels, <= 0 invalid.
using Matcher = std::function<void(const cv::Mat&, const cv::Mat&, cv::Mat&)>;

Matcher ours(DisparityParams::Algo algo, int num_disparities, cv::Size size) {
  DisparityParams p;
  p.algo = algo;
  p.num_disparities = num_disparities;
  auto engine = std::make_shared<DisparityEngine>(p, size);
  return [engine](const cv::Mat& l, const cv::Mat& r, cv::Mat& d) { engine->compute(l, r, d); };
}

// OpenCV as people first call it: create() with the search range and block size, defaults for
// the rest (and SGBM's P1/P2 as OpenCV's documentation recommends: its defaults are 0, which is
// no smoothness term at all).
Matcher bare(DisparityParams::Algo algo, int num_disparities) {
  const int block = DisparityParams{}.block_size;
  cv::Ptr<cv::StereoMatcher> m;
  if (algo != DisparityParams::Algo::sgbm) {
    m = cv::StereoBM::create(num_disparities, block);
  } else {
    m = cv::StereoSGBM::create(0, num_disparities, block, 8 * block * block, 32 * block * block);
  }
  return [m](const cv::Mat& l, const cv::Mat& r, cv::Mat& d) {
    cv::Mat gl, gr, d16;
    cv::cvtColor(l, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(r, gr, cv::COLOR_BGR2GRAY);
    m->compute(gl, gr, d16);
    d16.convertTo(d, CV_32F, 1.0 / 16);
  };
}

// The right view's disparity from the same matcher: mirror the pair, swap it, mirror back.
cv::Mat right_disparity(const Matcher& m, const cv::Mat& l, const cv::Mat& r) {
  cv::Mat fl, fr, d, out;
  cv::flip(l, fl, 1);
  cv::flip(r, fr, 1);
  m(fr, fl, d);
  cv::flip(d, out, 1);
  return out;
}

struct Score {
  double bad = 0;      // |d - gt| > 2 px, over pixels with both a disparity and ground truth
  double density = 0;  // pixels with a disparity, over pixels with ground truth
  double lr = 0;       // left disparities the right view's confirms within 1 px
};

Score score(const cv::Mat& d, const cv::Mat& dr, const cv::Mat& gt) {
  long truth = 0, matched = 0, bad = 0, valid = 0, consistent = 0;
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) {
      const float x = d.at<float>(v, u), g = gt.at<float>(v, u);
      if (x > 0) {
        ++valid;
        const int ur = static_cast<int>(std::lround(u - x));
        if (ur >= 0 && dr.at<float>(v, ur) > 0 && std::abs(dr.at<float>(v, ur) - x) <= 1) {
          ++consistent;
        }
      }
      if (!(g > 0) || !std::isfinite(g)) continue;
      ++truth;
      if (!(x > 0)) continue;
      ++matched;
      if (std::abs(x - g) > 2) ++bad;
    }
  Score s;
  s.bad = matched ? static_cast<double>(bad) / matched : 1.0;
  s.density = truth ? static_cast<double>(matched) / truth : 0.0;
  s.lr = valid ? static_cast<double>(consistent) / valid : 0.0;
  return s;
}

// Area-downscale by k: images by cv::INTER_AREA (cropped to a multiple of k), ground truth as
// the mean of each k x k block with every pixel known, divided by k.
void downscale(const cv::Mat& l, const cv::Mat& r, const cv::Mat& gt, int k, cv::Mat& lo,
               cv::Mat& ro, cv::Mat& gto) {
  const cv::Rect crop(0, 0, l.cols / k * k, l.rows / k * k);
  cv::resize(l(crop), lo, crop.size() / k, 0, 0, cv::INTER_AREA);
  cv::resize(r(crop), ro, crop.size() / k, 0, 0, cv::INTER_AREA);
  gto.create(lo.size(), CV_32F);
  for (int v = 0; v < gto.rows; ++v)
    for (int u = 0; u < gto.cols; ++u) {
      double sum = 0;
      bool known = true;
      for (int dv = 0; dv < k; ++dv)
        for (int du = 0; du < k; ++du) {
          const float g = gt.at<float>(v * k + dv, u * k + du);
          known = known && g > 0 && std::isfinite(g);
          sum += g;
        }
      gto.at<float>(v, u) = known ? static_cast<float>(sum / (k * k) / k) : 0.f;
    }
}

void compare(const char* pair, const cv::Mat& l, const cv::Mat& r, const cv::Mat& gt,
             int num_disparities, double max_density_loss) {
  using Algo = DisparityParams::Algo;
  for (auto algo : {Algo::bm, Algo::sgbm, Algo::rt_bm}) {
    // Our own block matcher (rt_bm) answers to bare OpenCV StereoBM.
    const char* name = algo == Algo::bm ? "BM" : algo == Algo::sgbm ? "SGBM" : "rt_bm";
    SCOPED_TRACE(name);
    const Matcher mine = ours(algo, num_disparities, l.size()), base = bare(algo, num_disparities);
    cv::Mat dm, db;
    mine(l, r, dm);
    base(l, r, db);
    const Score a = score(dm, right_disparity(mine, l, r), gt);
    const Score b = score(db, right_disparity(base, l, r), gt);
    std::printf(
        "%s %dx%d %-4s  ours: bad2 %5.1f%% density %5.1f%% lr %5.1f%%   bare OpenCV: "
        "bad2 %5.1f%% density %5.1f%% lr %5.1f%%\n",
        pair, l.cols, l.rows, name, 100 * a.bad, 100 * a.density, 100 * a.lr, 100 * b.bad,
        100 * b.density, 100 * b.lr);
    EXPECT_LE(a.bad, b.bad + 0.01);
    EXPECT_GE(a.lr, b.lr - 0.01);
    // Filtering trades coverage for correctness; bound what it may cost.
    EXPECT_GE(a.density, b.density - max_density_loss);
  }
}

TEST(StereoMiddlebury, Motorcycle) {
  const std::string left = kSkimage + "motorcycle_left.png",
                    right = kSkimage + "motorcycle_right.png",
                    disp = kSkimage + "motorcycle_disp.npz";
  if (!have(left) || !have(right) || !have(disp))
    GTEST_SKIP() << "Debian package python3-skimage is not installed (no " << disp << ")";
  const cv::Mat gt = test_npz::read_npz_float32(disp, "arr_0.npy");
  const cv::Mat l = cv::imread(left), r = cv::imread(right);
  ASSERT_EQ(gt.size(), l.size());
  cv::Mat lo, ro, gto;
  downscale(l, r, gt, 2, lo, ro, gto);  // disparities 3.6 .. 30 px
  compare("motorcycle", lo, ro, gto, 48, 0.03);
}

TEST(StereoMiddlebury, Aloe) {
  const std::string left = kOpenCvDoc + "aloeL.jpg", right = kOpenCvDoc + "aloeR.jpg",
                    truth = kOpenCvDoc + "aloeGT.png";
  if (!have(left) || !have(right) || !have(truth))
    GTEST_SKIP() << "Debian package opencv-doc is not installed (no " << left << ")";
  cv::Mat gt;
  cv::imread(truth, cv::IMREAD_GRAYSCALE).convertTo(gt, CV_32F);
  const cv::Mat l = cv::imread(left), r = cv::imread(right);
  ASSERT_EQ(gt.size(), l.size());
  cv::Mat lo, ro, gto;
  downscale(l, r, gt, 4, lo, ro, gto);  // disparities up to 53 px
  // BM through the engine loses 3.3 points of density here to the 200-pixel speckle window
  // (disparity.hpp: why 200) and halves bare BM's bad pixels (8.4% to 3.6%).
  compare("aloe", lo, ro, gto, 64, 0.04);
}

TEST(StereoMiddlebury, NpzReaderChecksItsInflate) {
  const std::string disp = kSkimage + "motorcycle_disp.npz";
  if (!have(disp)) GTEST_SKIP() << "Debian package python3-skimage is not installed";
  const cv::Mat gt = test_npz::read_npz_float32(disp, "arr_0.npy");  // CRC-32 checked inside
  EXPECT_EQ(gt.size(), cv::Size(741, 500));
  EXPECT_THROW(test_npz::read_npz_float32(disp, "arr_1.npy"), std::runtime_error);
}

}  // namespace
