#include "nav/stereo/rectifier.hpp"

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace nearfar {
namespace {

std::string size_text(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

void check_input(const cv::Mat& m, const char* which, cv::Size expected, int type) {
  if (m.size() != expected)
    throw std::invalid_argument(std::string("Rectifier: ") + which + " image is " +
                                size_text(m.size()) + ", expected " + size_text(expected));
  if (m.type() != type || (type != CV_8UC1 && type != CV_8UC3))
    throw std::invalid_argument(std::string("Rectifier: ") + which +
                                " image must be CV_8UC1 or CV_8UC3, the same type as the left");
}

// The mean of k x k blocks, rounded: what cv::INTER_AREA computes for an integer factor,
// without the tables cv::resize allocates on every call.
void box_downscale(const cv::Mat& src, cv::Mat& dst, int k) {
  dst.create(src.rows / k, src.cols / k, src.type());
  const int ch = src.channels(), area = k * k;
  for (int y = 0; y < dst.rows; ++y) {
    std::uint8_t* out = dst.ptr<std::uint8_t>(y);
    for (int x = 0; x < dst.cols; ++x) {
      for (int c = 0; c < ch; ++c) {
        int sum = 0;
        for (int dy = 0; dy < k; ++dy) {
          const std::uint8_t* in = src.ptr<std::uint8_t>(y * k + dy) + x * k * ch + c;
          for (int dx = 0; dx < k; ++dx) sum += in[dx * ch];
        }
        out[x * ch + c] = static_cast<std::uint8_t>((sum + area / 2) / area);
      }
    }
  }
}

}  // namespace

RectificationMaps make_rectification_maps(const StereoRig& rig) {
  auto fail = [&](const std::string& what) { throw std::runtime_error(rig.source + ": " + what); };
  RectificationMaps maps;
  maps.size = rig.size;
  cv::Mat R1 = rig.R1, R2 = rig.R2, P1 = rig.P1, P2 = rig.P2;
  const bool fisheye = rig.model == DistortionModel::equidistant;
  if (P1.empty()) {
    cv::Mat Q;
    if (fisheye) {
      cv::fisheye::stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, rig.size, rig.R, rig.T, R1, R2, P1,
                                 P2, Q, cv::CALIB_ZERO_DISPARITY, rig.size, 0.0, 1.0);
    } else {
      cv::stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, rig.size, rig.R, rig.T, R1, R2, P1, P2, Q,
                        cv::CALIB_ZERO_DISPARITY, 0.0, rig.size);
    }
  }
  P2 = P2.clone();
  const double fx = P1.at<double>(0, 0), fy = P1.at<double>(1, 1);
  if (std::abs(P2.at<double>(0, 0) - fx) > 1e-6 * fx ||
      std::abs(P2.at<double>(1, 1) - fy) > 1e-6 * fy)
    fail("left and right rectified focal lengths differ (P1, P2): not a rectified pair");
  if (std::abs(P2.at<double>(1, 2) - P1.at<double>(1, 2)) > 0.01)
    fail("left and right rectified principal points differ in y: rows would not align");
  if (std::abs(P2.at<double>(1, 3)) > 1e-6 * fx)
    fail("P2 has a vertical offset: only horizontal stereo rigs are supported");
  P2.at<double>(0, 2) = P1.at<double>(0, 2);
  const double baseline = (P1.at<double>(0, 3) - P2.at<double>(0, 3)) / fx;
  if (!(baseline > 0))
    fail("the right camera is left of the left camera (baseline " + std::to_string(baseline) +
         "): are left and right swapped?");
  const double t = cv::norm(rig.T);
  if (std::abs(baseline - t) > 0.01 * t)
    fail("baseline from P2 (" + std::to_string(baseline) + ") disagrees with |T| (" +
         std::to_string(t) + ")");

  StereoCalibration& c = maps.calibration;
  c = rig.mount;
  c.width = rig.size.width;
  c.height = rig.size.height;
  c.fx = fx;
  c.fy = fy;
  c.cx = P1.at<double>(0, 2);
  c.cy = P1.at<double>(1, 2);
  c.baseline_m = baseline;
  if (rig.rectified) return maps;

  const cv::Rect k(0, 0, 3, 3);
  if (fisheye) {
    cv::fisheye::initUndistortRectifyMap(rig.K1, rig.D1, R1, P1(k), rig.size, CV_16SC2, maps.left1,
                                         maps.left2);
    cv::fisheye::initUndistortRectifyMap(rig.K2, rig.D2, R2, P2(k), rig.size, CV_16SC2, maps.right1,
                                         maps.right2);
  } else {
    cv::initUndistortRectifyMap(rig.K1, rig.D1, R1, P1(k), rig.size, CV_16SC2, maps.left1,
                                maps.left2);
    cv::initUndistortRectifyMap(rig.K2, rig.D2, R2, P2(k), rig.size, CV_16SC2, maps.right1,
                                maps.right2);
  }
  return maps;
}

StereoCalibration scale_calibration(const StereoCalibration& calib, cv::Size to) {
  StereoCalibration c = calib;
  const double sx = static_cast<double>(to.width) / calib.width;
  const double sy = static_cast<double>(to.height) / calib.height;
  c.width = to.width;
  c.height = to.height;
  c.fx = calib.fx * sx;
  c.fy = calib.fy * sy;
  c.cx = (calib.cx + 0.5) * sx - 0.5;
  c.cy = (calib.cy + 0.5) * sy - 0.5;
  return c;
}

Rectifier::Rectifier(const StereoRig& rig, int target_width) : maps_(make_rectification_maps(rig)) {
  calib_ = maps_.calibration;
  const int w = maps_.size.width, h = maps_.size.height;
  if (target_width < 0 || target_width > w)
    throw std::invalid_argument("Rectifier: target width " + std::to_string(target_width) +
                                " must be in 1.." + std::to_string(w) + " (0 = no downscale)");
  if (target_width > 0 && target_width < w) {
    const int th = static_cast<int>(std::lround(static_cast<double>(h) * target_width / w));
    if (th < 1) throw std::invalid_argument("Rectifier: target width too small");
    calib_ = scale_calibration(calib_, {target_width, th});
    downscale_ = true;
    if (w % target_width == 0 && h == th * (w / target_width)) box_factor_ = w / target_width;
  }
}

Rectifier::Rectifier(const StereoCalibration& rectified, int target_width)
    : Rectifier(rig_from_rectified(rectified), target_width) {}

void Rectifier::downscale(const cv::Mat& full, cv::Mat& out) const {
  if (box_factor_ > 0) {
    box_downscale(full, out, box_factor_);
  } else {
    cv::resize(full, out, output_size(), 0, 0, cv::INTER_AREA);
  }
}

void Rectifier::one(const cv::Mat& raw, const cv::Mat& m1, const cv::Mat& m2, cv::Mat& full,
                    cv::Mat& out) const {
  if (m1.empty()) {
    if (downscale_) {
      downscale(raw, out);
    } else {
      raw.copyTo(out);
    }
    return;
  }
  cv::Mat& dst = downscale_ ? full : out;
  dst.create(maps_.size, raw.type());
  cv::remap(raw, dst, m1, m2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  if (downscale_) downscale(full, out);
}

void Rectifier::rectify(const cv::Mat& left_raw, const cv::Mat& right_raw, cv::Mat& left,
                        cv::Mat& right) {
  check_input(left_raw, "left", maps_.size, left_raw.type());
  check_input(right_raw, "right", maps_.size, left_raw.type());
  if ((!left.empty() && (left.data == left_raw.data || left.data == right_raw.data)) ||
      (!right.empty() && (right.data == left_raw.data || right.data == right_raw.data)))
    throw std::invalid_argument("Rectifier: outputs must not share memory with the inputs");
  one(left_raw, maps_.left1, maps_.left2, full_left_, left);
  one(right_raw, maps_.right1, maps_.right2, full_right_, right);
}

}  // namespace nearfar
