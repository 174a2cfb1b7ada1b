#include "nav/core/calibration.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "nav/core/geometry.hpp"

namespace nearfar {

double hfov_deg(const StereoCalibration& c) {
  return rad2deg(2.0 * std::atan(0.5 * c.width / c.fx));
}

double vfov_deg(const StereoCalibration& c) {
  return rad2deg(2.0 * std::atan(0.5 * c.height / c.fy));
}

double ground_line_m(double height_m, double depression_rad) {
  if (depression_rad >= 0.5 * kPi) return 0.0;
  if (depression_rad <= 0.0) return std::numeric_limits<double>::infinity();
  return height_m / std::tan(depression_rad);
}

void write_calibration(const StereoCalibration& c, const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot open for writing");
  const cv::Matx33d K(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  fs << "image_width" << c.width << "image_height" << c.height;
  fs << "K" << cv::Mat(K);
  fs << "baseline_m" << c.baseline_m << "camera_height_m" << c.camera_height_m;
  fs << "camera_pitch_deg" << c.camera_pitch_deg;
  fs << "mount_x_m" << c.mount_x_m << "mount_y_m" << c.mount_y_m;
}

void require_readable(const std::string& path, const std::string& what) {
  const std::string name = what.empty() ? path : what + " " + path;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw std::runtime_error(name + ": cannot open for reading (" + std::strerror(EISDIR) + ")");
  errno = 0;
  if (std::ifstream(path)) return;
  const int e = errno;
  throw std::runtime_error(name + ": cannot open for reading" +
                           (e ? std::string(" (") + std::strerror(e) + ")" : std::string()));
}

StereoCalibration read_calibration(const std::string& path) {
  require_readable(path);
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": not OpenCV FileStorage YAML: " + e.msg);
  }
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot open for reading");
  auto number = [&](const char* key, bool required, double fallback) {
    const cv::FileNode n = fs[key];
    if (n.empty()) {
      if (required) throw std::runtime_error(path + ": missing key '" + key + "'");
      return fallback;
    }
    if (!n.isReal() && !n.isInt())
      throw std::runtime_error(path + ": key '" + key + "' must be a number");
    return static_cast<double>(n);
  };
  StereoCalibration c;
  c.width = static_cast<int>(number("image_width", true, 0));
  c.height = static_cast<int>(number("image_height", true, 0));
  cv::Mat K;
  fs["K"] >> K;
  if (K.rows != 3 || K.cols != 3) throw std::runtime_error(path + ": key 'K' must be a 3x3 matrix");
  K.convertTo(K, CV_64F);
  c.fx = K.at<double>(0, 0);
  c.fy = K.at<double>(1, 1);
  c.cx = K.at<double>(0, 2);
  c.cy = K.at<double>(1, 2);
  c.baseline_m = number("baseline_m", true, 0);
  c.camera_height_m = number("camera_height_m", false, c.camera_height_m);
  c.camera_pitch_deg = number("camera_pitch_deg", false, c.camera_pitch_deg);
  c.mount_x_m = number("mount_x_m", false, c.mount_x_m);
  c.mount_y_m = number("mount_y_m", false, c.mount_y_m);
  if (c.width <= 0 || c.height <= 0)
    throw std::runtime_error(path + ": image_width and image_height must be > 0");
  if (!(c.fx > 0) || !(c.fy > 0))
    throw std::runtime_error(path + ": key 'K': focal lengths must be > 0");
  if (!(c.baseline_m > 0)) throw std::runtime_error(path + ": key 'baseline_m' must be > 0");
  return c;
}

}  // namespace nearfar
