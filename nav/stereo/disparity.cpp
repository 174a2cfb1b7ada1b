#include "nav/stereo/disparity.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

#include "nav/stereo/block_matcher.hpp"

namespace nearfar {
namespace {

[[noreturn]] void bad(const char* name, int value, const std::string& rule) {
  throw std::invalid_argument(std::string("DisparityParams.") + name + " = " +
                              std::to_string(value) + ": " + rule);
}

}  // namespace

void DisparityParams::validate() const {
  if (algo != Algo::bm && algo != Algo::sgbm && algo != Algo::rt_bm)
    bad("algo", static_cast<int>(algo), "not bm, sgbm or rt_bm");
  if (num_disparities <= 0 || num_disparities % 16 != 0)
    bad("num_disparities", num_disparities, "must be a positive multiple of 16");
  if (num_disparities > 1024) bad("num_disparities", num_disparities, "must be <= 1024");
  const int min_block = algo == Algo::sgbm ? 1 : 5;
  if (block_size % 2 == 0 || block_size < min_block || block_size > 255)
    bad("block_size", block_size,
        std::string("must be odd and in ") + std::to_string(min_block) + "..255 for " +
            (algo == Algo::sgbm ? "SGBM" : "BM"));
  if (uniqueness < 0 || uniqueness > 100) bad("uniqueness", uniqueness, "must be in 0..100");
  if (speckle_window < 0) bad("speckle_window", speckle_window, "must be >= 0 (0 = off)");
  if (speckle_range < 0 || (speckle_window > 0 && speckle_range == 0))
    bad("speckle_range", speckle_range, "must be > 0 when speckle_window > 0");
  if (speckle_range > 64) bad("speckle_range", speckle_range, "must be <= 64 pixels");
  if (texture_threshold < 0) bad("texture_threshold", texture_threshold, "must be >= 0");
  if (prefilter_cap < 1 || prefilter_cap > 63)
    bad("prefilter_cap", prefilter_cap, "must be in 1..63");
  // rt_bm sums block_size^2 differences of at most 2 * prefilter_cap in signed 16 bits.
  if (algo == Algo::rt_bm && prefilter_cap >= 1 && prefilter_cap <= 63 &&
      block_size * block_size * 2 * prefilter_cap > 32767)
    bad("block_size", block_size,
        "with prefilter_cap = " + std::to_string(prefilter_cap) +
            ", rt_bm's 16-bit costs need block_size^2 * 2 * prefilter_cap <= 32767");
  if (disp12_max_diff < -1) bad("disp12_max_diff", disp12_max_diff, "must be >= 0, or -1 (off)");
  if (p1 < 0) bad("p1", p1, "must be >= 0 (0 = 8 * block_size^2)");
  if (p2 < 0) bad("p2", p2, "must be >= 0 (0 = 32 * block_size^2)");
  if (p1 > 0 && p2 > 0 && p2 <= p1) bad("p2", p2, "must be > p1 (" + std::to_string(p1) + ")");
}

DisparityEngine::DisparityEngine(const DisparityParams& params, cv::Size size)
    : params_(params), size_(size) {
  params_.validate();
  if (size.width <= params_.num_disparities + params_.block_size ||
      size.height < params_.block_size)
    throw std::invalid_argument("DisparityEngine: a " + std::to_string(size.width) + "x" +
                                std::to_string(size.height) +
                                " image leaves no columns to match with num_disparities = " +
                                std::to_string(params_.num_disparities) +
                                " and block_size = " + std::to_string(params_.block_size));
  const DisparityParams& p = params_;
  if (p.algo == DisparityParams::Algo::rt_bm) {
    rt_ = std::make_unique<BlockMatcher>(size, p);
  } else if (p.algo == DisparityParams::Algo::bm) {
    auto bm = cv::StereoBM::create(p.num_disparities, p.block_size);
    bm->setUniquenessRatio(p.uniqueness);
    bm->setSpeckleWindowSize(p.speckle_window);
    bm->setSpeckleRange(p.speckle_range * 16);  // BM filters its 1/16-px output as is
    bm->setTextureThreshold(p.texture_threshold);
    bm->setPreFilterCap(p.prefilter_cap);
    bm->setDisp12MaxDiff(p.disp12_max_diff);
    matcher_ = bm;
  } else {
    const int area = p.block_size * p.block_size;
    const int p1 = p.p1 > 0 ? p.p1 : 8 * area;
    const int p2 = p.p2 > 0 ? p.p2 : std::max(32 * area, p1 + 1);
    matcher_ = cv::StereoSGBM::create(0, p.num_disparities, p.block_size, p1, p2, p.disp12_max_diff,
                                      p.prefilter_cap, p.uniqueness, p.speckle_window,
                                      p.speckle_range, cv::StereoSGBM::MODE_SGBM_3WAY);
  }
  grey_left_.create(size, CV_8UC1);
  grey_right_.create(size, CV_8UC1);
  if (matcher_) disp16_.create(size, CV_16SC1);
}

DisparityEngine::~DisparityEngine() = default;
DisparityEngine::DisparityEngine(DisparityEngine&&) noexcept = default;
DisparityEngine& DisparityEngine::operator=(DisparityEngine&&) noexcept = default;

const cv::Mat& DisparityEngine::grey(const cv::Mat& image, cv::Mat& buffer,
                                     const char* which) const {
  if (image.size() != size_)
    throw std::invalid_argument(std::string("DisparityEngine: ") + which + " image is " +
                                std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                ", expected " + std::to_string(size_.width) + "x" +
                                std::to_string(size_.height));
  if (image.type() == CV_8UC1) return image;
  if (image.type() != CV_8UC3)
    throw std::invalid_argument(std::string("DisparityEngine: ") + which +
                                " image must be CV_8UC1 or CV_8UC3 (BGR)");
  cv::cvtColor(image, buffer, cv::COLOR_BGR2GRAY);
  return buffer;
}

void DisparityEngine::compute(const cv::Mat& left, const cv::Mat& right, cv::Mat& disparity) {
  const cv::Mat& gl = grey(left, grey_left_, "left");
  const cv::Mat& gr = grey(right, grey_right_, "right");
  if (rt_) {
    rt_->compute(gl, gr, disparity);
    return;
  }
  matcher_->compute(gl, gr, disp16_);
  // Both matchers mark invalid pixels (min_disparity - 1) * 16 = -16, i.e. -1 px.
  disp16_.convertTo(disparity, CV_32F, 1.0 / static_cast<int>(cv::StereoMatcher::DISP_SCALE));
}

}  // namespace nearfar
