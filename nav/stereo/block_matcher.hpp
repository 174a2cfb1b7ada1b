#pragma once
// Our block matcher for the real-time loop (DisparityParams::Algo::rt_bm): the StereoBM method
// with every buffer sized in the constructor, so compute() allocates nothing (OpenCV's
// StereoBM allocates on every call). Per frame:
//  1. prefilter: x-Sobel response clipped to +-prefilter_cap. Rather than the response
//     normalised by the local mean (StereoBM's other prefilter): the x-Sobel sees only the
//     horizontal gradient, the one that pins a horizontal disparity, while a centre-surround
//     response also passes horizontal edges, which match at every disparity along them yet
//     look textured. Measured with this matcher (half-size Motorcycle, quarter-size Aloe, our
//     defaults): centre-surround 6.5% / 5.0% of pixels off by > 2 px, x-Sobel 5.2% / 3.9%,
//     for at most 1.5 points less density.
//  2. cost: SAD of the prefiltered images over block_size x block_size, as box sums over the
//     cost volume (O(W H D), not O(W H D B^2)): a ring of block_size + 1 rows of per-pixel
//     differences, their column sums, and a running sum along the row;
//  3. rejects: texture (summed |response| of the left block < texture_threshold), uniqueness
//     (another disparity outside +-1 of the best costs <= best * (1 + uniqueness%)), and the
//     left-right check: the right view's best match, the minimum along the cost volume's
//     diagonal, must lie within disp12_max_diff of the left's (some disparity within it reaches
//     the minimum), unless it is not unique against the left's pair (costs no less than that
//     pair's cost / (1 + uniqueness%)): the right view vetoes only by the margin each left match
//     had to clear;
//  4. subpixel: parabola through the best cost and its neighbours;
//  5. speckle filter (SpeckleFilter below), speckle_window and speckle_range.
// The left band: a left column x < num_disparities - 1 + r (r = block_size / 2) cannot see the
// whole search range, only disparities 0 .. x - r. StereoBM leaves the band invalid: at 160x120
// with 48 disparities that is 47 of 160 columns, the left 20 degrees of a 66 degree camera,
// where the robot saw nothing it was about to turn into (course 2's scrub border on the
// inside of its left turn: 4 bumps in 120 s, 2 when 16 disparities narrowed the band). So a
// band column searches what it sees, from 16 disparities on (x >= r + 15: at 160x120, what
// is >= 1 m away), with the same rejects over that range. A nearer point there, whose true
// disparity is out of range, has no match of its own; its best in range is a wrong one that
// the left-right check vetoes, because the right column it points to has its own match, a
// better one, in range (the right column j = x - d >= r sees all its disparities).
// Costs are signed 16-bit: block_size^2 * 2 * prefilter_cap must stay <= 32767 (checked).
// Single-threaded, on the caller's thread.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "nav/stereo/disparity.hpp"

namespace nearfar {

// Removes speckles from a disparity image: 4-connected blobs of valid (> 0) disparities whose
// neighbours differ by at most max_diff, of fewer than min_size pixels, become -1. Pixels of
// the outermost rows and columns join no blob and are left as they are. Unlike
// cv::filterSpeckles, which allocates its buffers on every call, this sizes them once.
class SpeckleFilter {
 public:
  // Throws std::invalid_argument for a size under 3x3, min_size < 0 or max_diff < 0.
  SpeckleFilter(cv::Size size, int min_size, float max_diff);
  // disparity: continuous CV_32F of size(), else std::invalid_argument.
  void apply(cv::Mat& disparity);
  cv::Size size() const { return size_; }

 private:
  cv::Size size_;
  int min_size_;
  float max_diff_;
  std::vector<std::uint8_t> seen_;  // per pixel: in a blob already, or never to be
  std::vector<std::int32_t> blob_;  // pixel indices of the blob being grown
};

class BlockMatcher {
 public:
  // Block costs. Signed 16-bit: x86-64's baseline SSE2 has min and compare for signed 16-bit
  // lanes only, so unsigned ones would cost extra instructions in every inner loop.
  using Cost = std::int16_t;

  // Uses num_disparities, block_size, uniqueness, texture_threshold, prefilter_cap,
  // disp12_max_diff, speckle_window and speckle_range of `params` (algo, p1, p2 are ignored).
  // Throws std::invalid_argument for parameters DisparityParams::validate rejects for rt_bm,
  // or a size that leaves no columns to match (width <= num_disparities + block_size, height
  // < block_size) or is wider than 65535.
  BlockMatcher(cv::Size size, const DisparityParams& params);

  // left, right: rectified CV_8UC1 images of size(). disparity: CV_32F of size(), in pixels;
  // -1 where invalid (rejected, filtered, the border of block_size / 2, and the left band's
  // first columns, which see fewer than 16 disparities); 0 is disparity 0
  // (infinitely far), which callers also treat as invalid. Created only when its size or type
  // differs. Throws std::invalid_argument on a wrong size or type.
  void compute(const cv::Mat& left, const cv::Mat& right, cv::Mat& disparity);

  cv::Size size() const { return size_; }
  const DisparityParams& params() const { return params_; }

 private:
  template <bool kSlide>
  void add_cost_row(const cv::Mat& right, int y_new, int y_old);
  void match_row(float* out);

  DisparityParams params_;
  cv::Size size_;
  int nd_ = 0, radius_ = 0, ring_rows_ = 0;
  std::vector<std::uint8_t> left_pf_;        // H x W prefiltered left image, 0 .. 2 cap
  std::vector<std::uint8_t> right_rows_;     // ring of block + 1 prefiltered right rows, mirrored,
                                             // W + D each
  std::vector<std::uint8_t> right_fwd_;      // W: the same row before mirroring
  std::vector<Cost> column_sums_;            // W x D: vertical box sums of |L - R|
  std::vector<Cost> block_cost_;             // D: the block sums left of the first column
  std::vector<Cost> row_costs_;              // W x D: block sums of the current row
  std::vector<Cost> row_least_;              // W: their minimum
  std::vector<Cost> zeros_;                  // D: the column left of the image
  std::vector<std::uint16_t> texture_cols_;  // W: vertical box sums of |response|
  // Right view's least block cost per right column xr, stored at W - 1 - xr so that one left
  // column's disparities are contiguous.
  std::vector<Cost> right_cost_;
  std::vector<std::int16_t> row_disp_;    // W: integer disparity of the current row, -1 = none
  std::vector<float> sub_num_, sub_den_;  // W: its subpixel offsets, num / den (den 0: none)
  SpeckleFilter speckles_;
};

}  // namespace nearfar
