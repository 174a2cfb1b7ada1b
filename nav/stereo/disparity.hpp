#pragma once
// Dense disparity of a rectified pair, by one of three matchers:
//  - rt_bm (the default, for the real-time loop): our block matcher, block_matcher.hpp. The
//    StereoBM method with every buffer made in the constructor: compute() allocates nothing.
//  - bm: OpenCV's StereoBM (fast, sparse on weak texture);
//  - sgbm: OpenCV's semi-global matcher (MODE_SGBM_3WAY: denser, about 3-5x the cost).
// OpenCV's two allocate heap memory inside every compute() call, whatever we reuse.
//
// Threads: OpenCV's matchers run on cv::parallel_for_; rt_bm runs on the calling thread. This
// stage never calls cv::setNumThreads (process-wide state); the firmware's composition root
// decides how many threads OpenCV may use.
#include <memory>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace nearfar {

class BlockMatcher;

struct DisparityParams {
  // bm, sgbm: OpenCV's, allocate per call; rt_bm: ours, allocates nothing per call.
  enum class Algo { bm, sgbm, rt_bm };
  Algo algo = Algo::rt_bm;
  int num_disparities = 48;  // search range 0 .. num_disparities - 1; a positive multiple of 16
  // Odd; BM and rt_bm 5..255, SGBM 1..255. rt_bm's 16-bit costs also need
  // block_size^2 * 2 * prefilter_cap <= 32767 (block_size <= 21 at prefilter_cap 31).
  int block_size = 9;
  int uniqueness = 10;  // percent margin of the best match over the second best, 0..100
  // Blobs of fewer pixels are removed (0 = no speckle filter). 200, not OpenCV's usual 50: at
  // 160x120 the trunks of a treeline against the sky mismatch in blobs of 60-150 pixels at
  // 10-20 px, which put points 0.7-1.5 m ahead at 0.5-0.9 m high, an obstacle right in front
  // that the camera cannot look at again (it sees the ground from 1.3 m on): on course 2 the
  // robot turned away from the free trail at the corner, every run. A real obstacle's blob
  // runs into the ground at its foot (within speckle_range), so this filter keeps it.
  int speckle_window = 200;
  // Largest disparity step (pixels) inside one blob. In pixels for every matcher: StereoBM
  // takes this in 1/16 px and StereoSGBM in pixels, and the engine converts.
  int speckle_range = 2;
  int texture_threshold = 10;  // BM, rt_bm: minimum summed prefiltered texture of a block
  int prefilter_cap = 31;      // 1..63: clips the prefiltered (BM, rt_bm) or gradient (SGBM) image
  int disp12_max_diff = 1;     // left-right check tolerance in pixels; -1 disables it
  // SGBM smoothness penalties; 0 = OpenCV's recommendation 8 * block^2 and 32 * block^2.
  int p1 = 0, p2 = 0;

  // Throws std::invalid_argument naming the parameter, its value and the allowed range.
  void validate() const;
};

class DisparityEngine {
 public:
  // Validates params, and that `size` leaves columns to match (width > num_disparities +
  // block_size); allocates every buffer for that size.
  DisparityEngine(const DisparityParams& params, cv::Size size);
  ~DisparityEngine();
  DisparityEngine(DisparityEngine&&) noexcept;
  DisparityEngine& operator=(DisparityEngine&&) noexcept;

  // left, right: rectified CV_8UC1 or CV_8UC3 (BGR) images of size(). disparity: CV_32F of
  // size(), in pixels; values <= 0 are invalid (no match, filtered, or the left band that
  // cannot see the whole search range: OpenCV's matchers leave all num_disparities columns of
  // it invalid, rt_bm only its first 16 + block_size / 2). Created only when its size or
  // type differs, so this code allocates nothing per call, nor does rt_bm; OpenCV's matchers
  // do, whatever is reused (OpenCV 4.6, 320x240, per call: BM 10 operator new + 1 malloc, SGBM
  // 3-way 26 + 10; small block lists and stripe buffers, see test_stereo_allocations.cpp).
  // Throws std::invalid_argument on a wrong size or type.
  void compute(const cv::Mat& left, const cv::Mat& right, cv::Mat& disparity);

  const DisparityParams& params() const { return params_; }
  cv::Size size() const { return size_; }

 private:
  const cv::Mat& grey(const cv::Mat& image, cv::Mat& buffer, const char* which) const;

  DisparityParams params_;
  cv::Size size_;
  cv::Ptr<cv::StereoMatcher> matcher_;  // bm, sgbm
  std::unique_ptr<BlockMatcher> rt_;    // rt_bm
  cv::Mat grey_left_, grey_right_, disp16_;
};

}  // namespace nearfar
