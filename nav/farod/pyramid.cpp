#include "nav/farod/pyramid.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

void require(bool ok, const char* name, const std::string& what, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("pyramid params: ") + name + " must be " + what +
                                ", got " + std::to_string(got));
}

// A band wider than this is a configuration mistake (a far band of a huge image, or a tiny
// band_height_m), not something to allocate silently.
constexpr int kMaxBandWidth = 16384;

// Bilinear sample of a CV_8UC3 image at pixel-centre coordinates, the border replicated.
void sample(const cv::Mat& img, double u, double v, std::uint8_t* out) {
  u = std::clamp(u, 0.0, img.cols - 1.0);
  v = std::clamp(v, 0.0, img.rows - 1.0);
  const int x0 = std::min(static_cast<int>(u), std::max(img.cols - 2, 0));
  const int y0 = std::min(static_cast<int>(v), std::max(img.rows - 2, 0));
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const auto fx = static_cast<float>(u - x0), fy = static_cast<float>(v - y0);
  const std::uint8_t* a = img.ptr(y0) + 3 * x0;
  const std::uint8_t* b = img.ptr(y0) + 3 * x1;
  const std::uint8_t* c = img.ptr(y1) + 3 * x0;
  const std::uint8_t* d = img.ptr(y1) + 3 * x1;
  for (int ch = 0; ch < 3; ++ch) {
    const float top = a[ch] + fx * (b[ch] - a[ch]), bottom = c[ch] + fx * (d[ch] - c[ch]);
    out[ch] = cv::saturate_cast<std::uint8_t>(top + fy * (bottom - top));
  }
}

}  // namespace

void validate(const PyramidParams& p) {
  require(p.bands >= 1 && p.bands <= 64, "bands", "in [1, 64]", p.bands);
  require(p.band_ratio > 1.0 && p.band_ratio <= 4.0, "band_ratio", "in (1, 4]", p.band_ratio);
  require(p.nearest_m > 0.0 && std::isfinite(p.nearest_m), "nearest_m", "> 0 and finite",
          p.nearest_m);
  require(p.band_height_m > 0.0 && std::isfinite(p.band_height_m), "band_height_m",
          "> 0 and finite", p.band_height_m);
  require(p.band_rows >= 1 && p.band_rows <= 256, "band_rows", "in [1, 256]", p.band_rows);
  require(p.window_w >= 1, "window_w", ">= 1", p.window_w);
  require(p.window_h >= 1 && p.window_h <= p.band_rows, "window_h",
          "in [1, band_rows (" + std::to_string(p.band_rows) + ")]", p.window_h);
  require(p.window_stride >= 1, "window_stride", ">= 1", p.window_stride);
  require(p.max_band_width == 0 || p.max_band_width >= p.window_w, "max_band_width",
          "0 or >= window_w (" + std::to_string(p.window_w) + ")", p.max_band_width);
}

DistancePyramid::DistancePyramid(const PyramidParams& params, const StereoCalibration& cal)
    : p_(params), cal_(cal) {
  validate(p_);
  if (cal.width <= 0 || cal.height <= 0 || !(cal.fx > 0) || !(cal.fy > 0) || !(cal.baseline_m > 0))
    throw std::invalid_argument(
        "DistancePyramid: calibration needs width, height, fx, fy and baseline_m > 0");
  const int w = cal.width, h = cal.height;
  uc_ = 0.5 * (w - 1);
  vc_ = 0.5 * (h - 1);
  bands_.resize(static_cast<std::size_t>(p_.bands));
  std::size_t max_windows = 0;
  for (int k = 0; k < p_.bands; ++k) {
    PyramidBand& b = bands_[static_cast<std::size_t>(k)];
    b.distance_m = p_.nearest_m * std::pow(p_.band_ratio, k);
    b.disparity = disparity_at_distance(cal, b.distance_m);
    b.scale = p_.band_rows * b.distance_m / (cal.fy * p_.band_height_m);
    const double full = std::max(1.0, std::round(w * b.scale));
    if (full > kMaxBandWidth && p_.max_band_width == 0)
      throw std::invalid_argument("DistancePyramid: band " + std::to_string(k) + " would be " +
                                  std::to_string(full) + " px wide (> " +
                                  std::to_string(kMaxBandWidth) + "); set max_band_width");
    int width = static_cast<int>(full);
    if (p_.max_band_width > 0) width = std::min(width, p_.max_band_width);
    b.image = cv::Mat::zeros(p_.band_rows, width, CV_8UC3);
    // Square band pixels of 1 / s original pixels, the crop centred on the image columns.
    b.pitch = 1.0 / b.scale;
    b.crop_left = 0.5 * (w - width * b.pitch) - 0.5;
    if (width >= p_.window_w)
      max_windows += static_cast<std::size_t>((width - p_.window_w) / p_.window_stride + 1);
  }
  windows_.reserve(max_windows);
  // The nearest band's crop is the tallest; half of it may hang below the bottom row.
  const double tallest = cal.fy * p_.band_height_m / p_.nearest_m;
  pad_ = std::min(static_cast<int>(std::ceil(0.5 * tallest)) + 2, 2 * h);
  canvas_ = cv::Mat::zeros(h + 2 * pad_, w, CV_8UC3);
  acc_.assign(static_cast<std::size_t>(w) * 3, 0.0f);
}

cv::Point2d DistancePyramid::leveled_to_original(double ul, double vl) const {
  const double du = ul - uc_, dv = vl - vc_;
  return {uc_ + cos_ * du + sin_ * dv, vc_ - sin_ * du + cos_ * dv};
}

cv::Point2d DistancePyramid::original_to_leveled(double u, double v) const {
  const double du = u - uc_, dv = v - vc_;
  return {uc_ + cos_ * du - sin_ * dv, vc_ + sin_ * du + cos_ * dv};
}

void DistancePyramid::build(const cv::Mat& left, const GroundPlane& g) {
  if (left.type() != CV_8UC3 || left.cols != cal_.width || left.rows != cal_.height)
    throw std::invalid_argument("DistancePyramid::build: left image must be CV_8UC3 " +
                                std::to_string(cal_.width) + "x" + std::to_string(cal_.height));
  plane_ = g;
  roll_ = horizon_roll_rad(g);
  cos_ = std::cos(roll_);
  sin_ = std::sin(roll_);
  level(left);

  windows_.clear();
  const double a = g.disparity[0], b = g.disparity[1], c = g.disparity[2];
  const double slope = std::hypot(a, b);
  const double d_centre = a * uc_ + b * vc_ + c;
  for (std::size_t k = 0; k < bands_.size(); ++k) {
    PyramidBand& band = bands_[k];
    band.valid = false;
    if (g.valid && slope > 0.0 &&
        footline_at_disparity(g, band.disparity, cal_.width, cal_.height).valid) {
      // In the leveled image the disparity grows by `slope` per row and not along rows.
      band.row_in_leveled = vc_ + (band.disparity - d_centre) / slope;
      band.valid = band.row_in_leveled >= 0.0 && band.row_in_leveled <= cal_.height - 1.0;
    }
    if (!band.valid) {
      band.image = cv::Scalar::all(0);  // setTo(Scalar) allocates a temporary in OpenCV 4.6
      continue;
    }
    band.crop_top = band.row_in_leveled - 0.5 * p_.band_rows * band.pitch;
    if (band.scale < 1.0)
      area_resample(band);
    else
      bilinear_resample(band);
    const double row = band.row_in_leveled;
    for (int x = 0; x + p_.window_w <= band.image.cols; x += p_.window_stride) {
      PyramidWindow win;
      win.band = static_cast<int>(k);
      win.x = x;
      win.y = (p_.band_rows - p_.window_h) / 2;
      const cv::Point2d foot =
          leveled_to_original(band.crop_left + (x + 0.5 * p_.window_w) * band.pitch, row);
      win.u = foot.x;
      win.v = foot.y;
      win.u_begin = leveled_to_original(band.crop_left + x * band.pitch, row).x;
      win.u_end = leveled_to_original(band.crop_left + (x + p_.window_w) * band.pitch, row).x;
      windows_.push_back(win);
    }
  }
}

void DistancePyramid::level(const cv::Mat& left) {
  const int h = cal_.height, w = cal_.width;
  if (sin_ == 0.0 && cos_ == 1.0) {  // no rotation: rows copied, the pad replicates the edges
    for (int y = 0; y < canvas_.rows; ++y)
      std::memcpy(canvas_.ptr(y), left.ptr(std::clamp(y - pad_, 0, h - 1)),
                  static_cast<std::size_t>(w) * 3);
    return;
  }
  for (int y = 0; y < canvas_.rows; ++y) {
    std::uint8_t* out = canvas_.ptr(y);
    const double dv = y - pad_ - vc_;
    for (int x = 0; x < w; ++x, out += 3) {
      const double du = x - uc_;
      sample(left, uc_ + cos_ * du + sin_ * dv, vc_ - sin_ * du + cos_ * dv, out);
    }
  }
}

// Upsampling: bilinear interpolation is alias-free, and it places the crop exactly.
void DistancePyramid::bilinear_resample(PyramidBand& b) {
  for (int y = 0; y < b.image.rows; ++y) {
    std::uint8_t* out = b.image.ptr(y);
    const double v = pad_ + b.crop_top + (y + 0.5) * b.pitch;
    for (int x = 0; x < b.image.cols; ++x, out += 3)
      sample(canvas_, b.crop_left + (x + 0.5) * b.pitch, v, out);
  }
}

// Downsampling: each band pixel is the mean of the canvas over its footprint, partial pixels
// weighted by their covered fraction, so the crop need not start on a whole row.
void DistancePyramid::area_resample(PyramidBand& b) {
  const int w = canvas_.cols, rows = canvas_.rows;
  const double k = b.pitch, inv = 1.0 / (k * k);
  // Edge coordinates: canvas pixel i covers [i, i + 1).
  const double left = b.crop_left + 0.5, top = pad_ + b.crop_top + 0.5;
  for (int y = 0; y < b.image.rows; ++y) {
    std::fill(acc_.begin(), acc_.end(), 0.0f);
    const double r0 = top + y * k, r1 = r0 + k;
    for (int i = static_cast<int>(std::floor(r0)); i < r1; ++i) {
      const auto wgt = static_cast<float>(std::min(r1, i + 1.0) - std::max(r0, double(i)));
      const std::uint8_t* src = canvas_.ptr(std::clamp(i, 0, rows - 1));
      for (int j = 0; j < 3 * w; ++j) acc_[static_cast<std::size_t>(j)] += wgt * src[j];
    }
    std::uint8_t* out = b.image.ptr(y);
    for (int x = 0; x < b.image.cols; ++x, out += 3) {
      const double c0 = left + x * k, c1 = c0 + k;
      float sum[3] = {0.f, 0.f, 0.f};
      for (int j = static_cast<int>(std::floor(c0)); j < c1; ++j) {
        const auto wgt = static_cast<float>(std::min(c1, j + 1.0) - std::max(c0, double(j)));
        const float* a = acc_.data() + 3 * std::clamp(j, 0, w - 1);
        for (int ch = 0; ch < 3; ++ch) sum[ch] += wgt * a[ch];
      }
      for (int ch = 0; ch < 3; ++ch)
        out[ch] = cv::saturate_cast<std::uint8_t>(sum[ch] * static_cast<float>(inv));
    }
  }
}

cv::Mat DistancePyramid::window(const PyramidWindow& w) const {
  return bands_.at(static_cast<std::size_t>(w.band))
      .image(cv::Rect(w.x, w.y, p_.window_w, p_.window_h));
}

cv::Point2d DistancePyramid::to_original(int band, double x, double y) const {
  const PyramidBand& b = bands_.at(static_cast<std::size_t>(band));
  return leveled_to_original(b.crop_left + (x + 0.5) * b.pitch, b.crop_top + (y + 0.5) * b.pitch);
}

cv::Point2d DistancePyramid::to_band(int band, double u, double v) const {
  const PyramidBand& b = bands_.at(static_cast<std::size_t>(band));
  const cv::Point2d l = original_to_leveled(u, v);
  return {(l.x - b.crop_left) / b.pitch - 0.5, (l.y - b.crop_top) / b.pitch - 0.5};
}

std::optional<Eigen::Vector3d> DistancePyramid::foot_camera(const PyramidWindow& w) const {
  if (!bands_.at(static_cast<std::size_t>(w.band)).valid) return std::nullopt;
  return ground_point_camera(plane_, cal_, w.u, w.v);
}

std::optional<Eigen::Vector3d> DistancePyramid::foot_robot(const PyramidWindow& w) const {
  const auto p = foot_camera(w);
  if (!p) return std::nullopt;
  return camera_to_robot(cal_, *p);
}

cv::Mat DistancePyramid::render() const {
  int width = 0, rows = -1;
  for (const PyramidBand& b : bands_) {
    width = std::max(width, b.image.cols);
    rows += b.image.rows + 1;
  }
  cv::Mat out = cv::Mat::zeros(rows, width, CV_8UC3);
  int y = 0;
  for (auto it = bands_.rbegin(); it != bands_.rend(); ++it) {
    const cv::Mat& img = it->image;
    img.copyTo(out(cv::Rect((width - img.cols) / 2, y, img.cols, img.rows)));
    y += img.rows + 1;
  }
  return out;
}

}  // namespace nearfar
