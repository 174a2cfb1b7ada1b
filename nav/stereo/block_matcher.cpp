#include "nav/stereo/block_matcher.hpp"

#include <algorithm>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

// The inner loops run over disparities, contiguous in memory, in fixed chunks (kLanes costs:
// one 128-bit register) so that GCC vectorises them even at -O2, whose very-cheap cost model
// wants a trip count known to be a multiple of the vector width; num_disparities is a multiple
// of 16. Accumulators are lane arrays reduced at the end, so they stay in registers. The
// `unroll 1` pragmas keep -O3 from unrolling the lane loops before the vectoriser sees them.
constexpr int kLanes = 8;
constexpr int kByteLanes = 16;  // 8-bit differences
// The fewest disparities a left-band column searches: with fewer candidates, the uniqueness
// test has too few rivals to mean anything (block_matcher.hpp).
constexpr int kMinBand = 16;
constexpr float kInvalid = -1.f;
using Cost = BlockMatcher::Cost;
constexpr Cost kMaxCost = 0x7FFF;

// Clipped x-Sobel of one row (rows above and below clamped at the image border), offset by cap
// so it fits 0 .. 2 cap. Why this prefilter: block_matcher.hpp.
void xsobel_span(const std::uint8_t* __restrict a, const std::uint8_t* __restrict b,
                 const std::uint8_t* __restrict c, int cap, std::uint8_t* __restrict out, int n) {
  for (int x = 0; x < n; x += kByteLanes) {
#pragma GCC unroll 1
    for (int i = 0; i < kByteLanes; ++i) {
      const int u = x + i;
      const int v = (a[u + 1] - a[u - 1]) + 2 * (b[u + 1] - b[u - 1]) + (c[u + 1] - c[u - 1]);
      out[u] = static_cast<std::uint8_t>(std::clamp(v, -cap, cap) + cap);
    }
  }
}
void xsobel_row(const cv::Mat& img, int y, int cap, std::uint8_t* out) {
  const int w = img.cols;
  const std::uint8_t* a = img.ptr<std::uint8_t>(std::max(y - 1, 0));
  const std::uint8_t* b = img.ptr<std::uint8_t>(y);
  const std::uint8_t* c = img.ptr<std::uint8_t>(std::min(y + 1, img.rows - 1));
  auto at = [&](int x) {
    const int xl = std::max(x - 1, 0), xr = std::min(x + 1, w - 1);
    const int v = (a[xr] - a[xl]) + 2 * (b[xr] - b[xl]) + (c[xr] - c[xl]);
    return static_cast<std::uint8_t>(std::clamp(v, -cap, cap) + cap);
  };
  // Whole chunks inside the row (x - 1 and x + 1 exist), the rest one by one.
  const int chunks = (w - 2) / kByteLanes * kByteLanes;
  xsobel_span(a + 1, b + 1, c + 1, cap, out + 1, chunks);
  out[0] = at(0);
  for (int x = chunks + 1; x < w; ++x) out[x] = at(x);
}

// One column's differences |l - R(x - d)| for every d (r: the mirrored right row from x on),
// added to the column sums; kSlide: those of the row leaving the window (lo, ro) subtracted.
// The leaving row's differences are recomputed rather than kept: a ring of them was the
// matcher's largest buffer (block + 1 rows of W x D bytes), and three more instructions per
// 16 disparities cost less than the cache misses of keeping it.
template <bool kSlide>
void cost_column(std::uint8_t l, const std::uint8_t* __restrict r, std::uint8_t lo,
                 const std::uint8_t* __restrict ro, Cost* __restrict sums, int nd) {
  for (int k = 0; k < nd; k += kByteLanes) {
#pragma GCC unroll 1
    for (int i = 0; i < kByteLanes; ++i) {
      // hi - lo in 8 bits: the form GCC turns into pmaxub, pminub, psubb (std::abs widens).
      const std::uint8_t b = r[k + i], hi = l > b ? l : b, lw = l > b ? b : l;
      const auto diff = static_cast<std::uint8_t>(hi - lw);
      if constexpr (kSlide) {
        const std::uint8_t bo = ro[k + i], hio = lo > bo ? lo : bo, lwo = lo > bo ? bo : lo;
        const auto stale = static_cast<std::uint8_t>(hio - lwo);
        sums[k + i] = static_cast<Cost>(sums[k + i] + diff - stale);
      } else {
        sums[k + i] = static_cast<Cost>(sums[k + i] + diff);
      }
    }
  }
}

// One left column's block costs from the previous column's (adds the column sums entering the
// block, subtracts those leaving). kLeast: returns the least cost and its first disparity (the
// columns of the left band search fewer disparities: slide_band).
struct Least {
  Cost cost;
  int at;
};
template <bool kLeast>
Least slide(const Cost* __restrict prev, const Cost* __restrict in, const Cost* __restrict out,
            Cost* __restrict cost, int nd) {
  Cost least[kLanes], at[kLanes], d[kLanes];
  for (int i = 0; i < kLanes; ++i) {
    least[i] = kMaxCost;
    at[i] = 0;
    d[i] = static_cast<Cost>(i);
  }
  for (int k = 0; k < nd; k += kLanes) {
#pragma GCC unroll 1
    for (int i = 0; i < kLanes; ++i) {
      const auto c = static_cast<Cost>(prev[k + i] + in[k + i] - out[k + i]);
      cost[k + i] = c;
      if constexpr (kLeast) {
        const bool lower = c < least[i];  // strict: each lane keeps its first disparity
        least[i] = lower ? c : least[i];
        at[i] = lower ? d[i] : at[i];
        d[i] = static_cast<Cost>(d[i] + kLanes);
      }
    }
  }
  if constexpr (!kLeast) return {kMaxCost, 0};
  Cost m = kMaxCost;
#pragma GCC unroll 1
  for (int i = 0; i < kLanes; ++i) m = std::min(m, least[i]);
  Cost first = kMaxCost;
#pragma GCC unroll 1
  for (int i = 0; i < kLanes; ++i) {
    // Masks, not a select: the form GCC vectorises at -O2 and -O3 alike.
    const auto miss = static_cast<Cost>(-static_cast<int>(least[i] != m) & kMaxCost);
    first = std::min(first, static_cast<Cost>(at[i] | miss));
  }
  return {m, first};
}

// Offers left column x's block costs to the right view's least cost of the right column each
// pairs with (the minimum along the cost volume's diagonal). Only the cost: where along the
// diagonal the minimum lies is asked later, and only about the few disparities within the
// left-right tolerance of a left match (see match_row), which halved this pass.
void offer(const Cost* __restrict cost, Cost* __restrict right_cost, int nd) {
  for (int k = 0; k < nd; k += kLanes) {
#pragma GCC unroll 1
    for (int i = 0; i < kLanes; ++i) right_cost[k + i] = std::min(right_cost[k + i], cost[k + i]);
  }
}

// slide<true> for a column of the left band, whose costs past disparity n - 1 pair it with
// columns left of the right image: all nd costs slid (the right view's matches want them), the
// least over the first n. Scalar: the band is a few dozen columns of a row.
Least slide_band(const Cost* prev, const Cost* in, const Cost* out, Cost* cost, int nd, int n) {
  slide<false>(prev, in, out, cost, nd);
  Least l{kMaxCost, 0};
  for (int d = 0; d < n; ++d)
    if (cost[d] < l.cost) l = {cost[d], d};
  return l;
}

// How many of the first n disparities cost more than `limit` (a band column's).
int count_above_band(const Cost* cost, Cost limit, int n) {
  int above = 0;
  for (int d = 0; d < n; ++d) above += cost[d] > limit ? 1 : 0;
  return above;
}

// How many disparities cost more than `limit`.
int count_above(const Cost* __restrict cost, Cost limit, int nd) {
  Cost above[kLanes];
  for (int i = 0; i < kLanes; ++i) above[i] = 0;
  for (int k = 0; k < nd; k += kLanes) {
#pragma GCC unroll 1
    for (int i = 0; i < kLanes; ++i)
      above[i] = static_cast<Cost>(above[i] + (cost[k + i] > limit ? 1 : 0));
  }
  Cost n = 0;
#pragma GCC unroll 1
  for (int i = 0; i < kLanes; ++i) n = static_cast<Cost>(n + above[i]);
  return n;
}

DisparityParams checked(DisparityParams p) {
  p.algo = DisparityParams::Algo::rt_bm;
  p.validate();
  return p;
}

cv::Size checked(cv::Size size, const DisparityParams& p) {
  if (size.width <= p.num_disparities + p.block_size || size.height < p.block_size ||
      size.width > 65535)
    throw std::invalid_argument(
        "BlockMatcher: a " + std::to_string(size.width) + "x" + std::to_string(size.height) +
        " image leaves no columns to match with num_disparities = " +
        std::to_string(p.num_disparities) + " and block_size = " + std::to_string(p.block_size) +
        (size.width > 65535 ? " (or is wider than 65535)" : ""));
  return size;
}

}  // namespace

BlockMatcher::BlockMatcher(cv::Size size, const DisparityParams& params)
    : params_(checked(params)),
      size_(checked(size, params_)),
      speckles_(size_, params_.speckle_window, static_cast<float>(params_.speckle_range)) {
  const DisparityParams& p = params_;
  nd_ = p.num_disparities;
  radius_ = p.block_size / 2;
  ring_rows_ = p.block_size + 1;
  const auto w = static_cast<std::size_t>(size.width), h = static_cast<std::size_t>(size.height);
  const auto nd = static_cast<std::size_t>(nd_);
  left_pf_.resize(w * h);
  right_rows_.resize(static_cast<std::size_t>(ring_rows_) * (w + nd));
  right_fwd_.resize(w);
  column_sums_.resize(w * nd);
  block_cost_.resize(nd);
  row_costs_.resize(w * nd);
  row_least_.resize(w);
  zeros_.assign(nd, 0);
  texture_cols_.resize(w);
  right_cost_.resize(w + nd);
  row_disp_.resize(w);
  sub_num_.resize(w);
  sub_den_.resize(w);
}

// Costs of row y_new: |L(x) - R(x - d)| for every column x and disparity d, added to the column
// sums; kSlide: those of the row y_old leaving the window are subtracted.
template <bool kSlide>
void BlockMatcher::add_cost_row(const cv::Mat& right, int y_new, int y_old) {
  const int w = size_.width, nd = nd_, cap = params_.prefilter_cap;
  // Mirrored, so that R(x - d) for d = 0, 1, ... is a forward run starting at w - 1 - x. Past
  // the left edge of the right image: zero response, costs that only reach right columns the
  // check never asks about and left columns inside the band.
  xsobel_row(right, y_new, cap, right_fwd_.data());
  const std::size_t span = static_cast<std::size_t>(w + nd);
  std::uint8_t* __restrict mirrored = right_rows_.data() + (y_new % ring_rows_) * span;
  for (int x = 0; x < w; ++x) mirrored[w - 1 - x] = right_fwd_[x];
  std::fill(mirrored + w, mirrored + w + nd, static_cast<std::uint8_t>(cap));
  const std::uint8_t* __restrict old_mirrored =
      right_rows_.data() + (std::max(y_old, 0) % ring_rows_) * span;

  const std::uint8_t* __restrict lrow = left_pf_.data() + static_cast<std::size_t>(y_new) * w;
  const std::uint8_t* __restrict lold =
      left_pf_.data() + static_cast<std::size_t>(std::max(y_old, 0)) * w;
  Cost* __restrict sums = column_sums_.data();
  for (int x = 0; x < w; ++x) {
    const std::size_t at = static_cast<std::size_t>(x) * nd;
    cost_column<kSlide>(lrow[x], mirrored + (w - 1 - x), lold[x], old_mirrored + (w - 1 - x),
                        sums + at, nd);
  }
  std::uint16_t* __restrict texture = texture_cols_.data();
  for (int x = 0; x < w; ++x) {
    int t = texture[x] + std::abs(lrow[x] - cap);
    if constexpr (kSlide) t -= std::abs(lold[x] - cap);
    texture[x] = static_cast<std::uint16_t>(t);
  }
}

// Matches the output row whose block rows are in the column sums, into out (that row of the
// disparity image). In passes over the row, each a short independent chain per column, so that
// the CPU overlaps consecutive columns (one long chain per column left it waiting on latency).
void BlockMatcher::match_row(float* out) {
  const int w = size_.width, nd = nd_, r = radius_;
  const int first = nd - 1 + r, last = w - 1 - r;  // columns that see the whole search range
  // The left band, columns r .. first - 1, searches the disparities it can see, 0 .. x - r (the
  // block's left edge x - r meets the right image's column 0 at d = x - r), from kMinBand of
  // them on; see block_matcher.hpp.
  const int band = std::min(first, r + kMinBand - 1);
  auto seen_disparities = [&](int x) { return std::min(nd, x - r + 1); };  // nd from `first` on
  // The same in whole lanes (nd is a multiple of kLanes): what column x offers the right view.
  auto band_disparities = [&](int x) {
    return (seen_disparities(x) + kLanes - 1) / kLanes * kLanes;
  };
  const DisparityParams& p = params_;
  std::fill(right_cost_.begin(), right_cost_.end(), kMaxCost);
  std::fill(out, out + w, kInvalid);

  // Block costs of every column (band columns too: the right view's matches need them), as
  // slid from the block left of column r less its leftmost column (which leaves as zeros_).
  Cost* start = block_cost_.data();
  Cost* costs = row_costs_.data();
  const Cost* sums = column_sums_.data();
  std::fill(start, start + nd, Cost{0});
  int texture = 0;
  for (int x = 0; x < 2 * r; ++x) {
    for (int d = 0; d < nd; ++d) start[d] = static_cast<Cost>(start[d] + sums[x * nd + d]);
    texture += texture_cols_[x];
  }
  for (int x = r; x <= last; ++x) {
    const int leaving = x - r - 1;
    const Cost* prev = x > r ? costs + static_cast<std::size_t>(x - 1) * nd : start;
    const Cost* in = sums + static_cast<std::size_t>(x + r) * nd;
    const Cost* gone = leaving >= 0 ? sums + static_cast<std::size_t>(leaving) * nd : zeros_.data();
    Cost* cost = costs + static_cast<std::size_t>(x) * nd;
    texture += texture_cols_[x + r] - (leaving >= 0 ? texture_cols_[leaving] : 0);
    if (x < band) {
      slide<false>(prev, in, gone, cost, nd);
      continue;
    }
    const Least l = x < first ? slide_band(prev, in, gone, cost, nd, seen_disparities(x))
                              : slide<true>(prev, in, gone, cost, nd);
    row_least_[x] = l.cost;
    // Textureless blocks are out before the uniqueness pass.
    row_disp_[x] = static_cast<std::int16_t>(texture < p.texture_threshold ? -1 : l.at);
  }
  // The right view's best matches. Columns in steps of kLanes: the right columns one left
  // column offers to are those of its neighbour shifted by one, and loads that straddle the
  // neighbour's fresh stores would wait for them to reach the cache; shifted by kLanes they
  // coincide with whole earlier stores instead.
  for (int phase = 0; phase < kLanes; ++phase)
    for (int x = r + phase; x <= last; x += kLanes)
      offer(costs + static_cast<std::size_t>(x) * nd, right_cost_.data() + (w - 1 - x),
            x < first ? band_disparities(x) : nd);

  // Uniqueness: other disparities as good as the best, within the margin, are ambiguity; the
  // best's own neighbours are the same minimum seen half a pixel off. Branch-free: whether a
  // column passes is as good as random, and a mispredicted branch costs more than this.
  for (int x = band; x <= last; ++x) {
    const int best = row_disp_[x];
    if (best < 0) continue;
    const Cost* c = costs + static_cast<std::size_t>(x) * nd;
    const int least = row_least_[x];
    const auto limit =
        static_cast<Cost>(std::min<int>(least + least * p.uniqueness / 100, kMaxCost));
    const int n = seen_disparities(x);
    const int has_prev = best > 0, has_next = best < n - 1;
    const int prev = c[best - has_prev], next = c[best + has_next];
    const int above = x < first ? count_above_band(c, limit, n) : count_above(c, limit, nd);
    const int rivals = n - above - 1 - (has_prev & (prev <= limit)) - (has_next & (next <= limit));
    row_disp_[x] = static_cast<std::int16_t>(rivals > 0 ? -1 : best);
    // Parabola through the best cost and its neighbours; its vertex is divided out below, where
    // the divisions overlap. No neighbour: no offset.
    sub_num_[x] = static_cast<float>(prev - next);
    sub_den_[x] = static_cast<float>((has_prev & has_next) * 2 * (prev + next - 2 * least));
  }

  // Left-right check: the right view's best match for the right column j = x - d must lie
  // within the tolerance of d: some disparity d' within it must reach the right column's least
  // cost (stored at w - 1 - j), C(j + d', d') <= that least; unless the right view's match is
  // not unique against ours: it vetoes a match only by beating its cost by the uniqueness
  // margin, the test each left match has passed. Where the least cost is reached both inside
  // and outside the tolerance, the match stands. Then the subpixel offset.
  const int tolerance = p.disp12_max_diff;
  const int margin = 100 + p.uniqueness;
  for (int x = band; x <= last; ++x) {
    const int d = row_disp_[x];
    bool agree = d >= 0;
    if (agree && tolerance >= 0) {
      const int j = x - d;
      const int right_least = right_cost_[static_cast<std::size_t>(w - 1 - j)];
      // Left columns j + d' past `last` offered nothing.
      const int lo = std::max(0, d - tolerance), hi = std::min({nd - 1, d + tolerance, last - j});
      auto diagonal = [&](int e) { return costs[static_cast<std::size_t>(j + e) * nd + e]; };
      int reach = kMaxCost;
      if (tolerance == 1) {
        // The default, without a loop: lo <= d <= hi, so all three are offered costs.
        reach = std::min({diagonal(lo), diagonal(d), diagonal(hi)});
      } else {
        for (int e = lo; e <= hi; ++e) reach = std::min<int>(reach, diagonal(e));
      }
      agree = reach <= right_least || right_least * margin >= row_least_[x] * 100;
    }
    const float den = sub_den_[x];
    const float offset = den > 0.f ? sub_num_[x] / den : 0.f;
    out[x] = agree ? static_cast<float>(d) + offset : kInvalid;
  }
}

namespace {

// seen[i] = 1 where d[i] is invalid (<= 0 or NaN).
void mark_invalid(const float* __restrict d, std::uint8_t* __restrict seen, int n) {
  int i = 0;
  for (; i + kByteLanes <= n; i += kByteLanes) {
#pragma GCC unroll 1
    for (int k = 0; k < kByteLanes; ++k) seen[i + k] = d[i + k] > 0 ? 0 : 1;
  }
  for (; i < n; ++i) seen[i] = d[i] > 0 ? 0 : 1;
}

}  // namespace

SpeckleFilter::SpeckleFilter(cv::Size size, int min_size, float max_diff)
    : size_(size), min_size_(min_size), max_diff_(max_diff) {
  if (size.width < 3 || size.height < 3)
    throw std::invalid_argument("SpeckleFilter: a " + std::to_string(size.width) + "x" +
                                std::to_string(size.height) + " image is smaller than 3x3");
  if (min_size < 0)
    throw std::invalid_argument("SpeckleFilter: min_size = " + std::to_string(min_size) +
                                ": must be >= 0");
  if (!(max_diff >= 0))
    throw std::invalid_argument("SpeckleFilter: max_diff = " + std::to_string(max_diff) +
                                ": must be >= 0");
  const auto n = static_cast<std::size_t>(size.width) * static_cast<std::size_t>(size.height);
  seen_.resize(n);
  blob_.resize(n);
}

void SpeckleFilter::apply(cv::Mat& disparity) {
  if (disparity.size() != size_ || disparity.type() != CV_32F || !disparity.isContinuous())
    throw std::invalid_argument("SpeckleFilter: the disparity image must be a continuous " +
                                std::to_string(size_.width) + "x" + std::to_string(size_.height) +
                                " CV_32F");
  const int w = size_.width, h = size_.height;
  float* d = disparity.ptr<float>();
  std::int32_t* blob = blob_.data();
  std::uint8_t* seen = seen_.data();
  // Invalid pixels and the outermost rows and columns start out seen, so they join no blob,
  // and every pixel a blob reaches has its four neighbours inside the image, the left and
  // right ones on its own row: no bounds checks below.
  mark_invalid(d, seen, w * h);
  std::fill_n(seen, w, std::uint8_t{1});
  std::fill_n(seen + (h - 1) * w, w, std::uint8_t{1});
  for (int y = 1; y < h - 1; ++y) seen[y * w] = seen[y * w + w - 1] = 1;
  for (int start = 0; start < w * h; ++start) {
    if (seen[start]) continue;
    // Grow the blob breadth-first; blob_ keeps its pixels, so a small one can be erased after.
    int head = 0, tail = 0;
    blob[tail++] = start;
    seen[start] = 1;
    while (head < tail) {
      const int i = blob[head++];
      const float v = d[i];
      for (const int j : {i - 1, i + 1, i - w, i + w}) {
        if (!seen[j] && std::abs(d[j] - v) <= max_diff_) {
          seen[j] = 1;
          blob[tail++] = j;
        }
      }
    }
    if (tail < min_size_)
      for (int k = 0; k < tail; ++k) d[blob[k]] = kInvalid;
  }
}

void BlockMatcher::compute(const cv::Mat& left, const cv::Mat& right, cv::Mat& disparity) {
  for (const cv::Mat* m : {&left, &right})
    if (m->size() != size_ || m->type() != CV_8UC1)
      throw std::invalid_argument(
          std::string("BlockMatcher: ") + (m == &left ? "left" : "right") + " image is " +
          std::to_string(m->cols) + "x" + std::to_string(m->rows) + " of type " +
          std::to_string(m->type()) + ", expected " + std::to_string(size_.width) + "x" +
          std::to_string(size_.height) + " CV_8UC1");
  disparity.create(size_, CV_32F);
  if (!disparity.isContinuous())
    throw std::invalid_argument("BlockMatcher: the disparity image must be continuous");
  const int w = size_.width, h = size_.height, r = radius_;
  for (int y = 0; y < h; ++y)
    xsobel_row(left, y, params_.prefilter_cap, left_pf_.data() + static_cast<std::size_t>(y) * w);

  std::fill(column_sums_.begin(), column_sums_.end(), Cost{0});
  std::fill(texture_cols_.begin(), texture_cols_.end(), static_cast<std::uint16_t>(0));
  for (int y = 0; y < r; ++y) std::fill_n(disparity.ptr<float>(y), w, kInvalid);
  for (int y = 0; y < 2 * r + 1; ++y) add_cost_row<false>(right, y, -1);
  for (int y = r; y < h - r; ++y) {
    if (y > r) add_cost_row<true>(right, y + r, y - r - 1);
    match_row(disparity.ptr<float>(y));
  }
  for (int y = h - r; y < h; ++y) std::fill_n(disparity.ptr<float>(y), w, kInvalid);
  if (params_.speckle_window > 0) speckles_.apply(disparity);
}

}  // namespace nearfar
