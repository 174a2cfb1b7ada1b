#include "nav/stereo/camera_info.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <stdexcept>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "nav/core/yaml.hpp"

namespace nearfar {
namespace {

// Coefficient counts OpenCV accepts for each model (ROS writes 5 for plumb_bob, 8 for
// rational_polynomial, 4 for equidistant; OpenCV's own files may carry any of these).
std::vector<int> allowed_coefficients(DistortionModel m) {
  switch (m) {
    case DistortionModel::plumb_bob:
      return {5, 4, 8, 12, 14};
    case DistortionModel::rational_polynomial:
      return {8, 12, 14};
    case DistortionModel::equidistant:
      return {4};
  }
  return {};
}

std::string join(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : ", ") + std::to_string(x);
  return s;
}

bool parse_model(const std::string& name, DistortionModel& out) {
  if (name == "plumb_bob") {
    out = DistortionModel::plumb_bob;
  } else if (name == "rational_polynomial") {
    out = DistortionModel::rational_polynomial;
  } else if (name == "equidistant" || name == "fisheye") {
    out = DistortionModel::equidistant;
  } else {
    return false;
  }
  return true;
}

// Checks shared by every reader; `where` names the file(s) the rig came from.
void check_rig(const StereoRig& rig, const std::string& where) {
  auto fail = [&](const std::string& what) { throw std::runtime_error(where + ": " + what); };
  if (rig.size.width <= 0 || rig.size.height <= 0) fail("image size must be > 0");
  for (const cv::Mat* k : {&rig.K1, &rig.K2}) {
    const char* name = k == &rig.K1 ? "left camera matrix" : "right camera matrix";
    if (!((*k).at<double>(0, 0) > 0) || !((*k).at<double>(1, 1) > 0))
      fail(std::string(name) + ": focal lengths must be > 0");
  }
  const cv::Mat err = rig.R.t() * rig.R - cv::Mat::eye(3, 3, CV_64F);
  if (cv::norm(err, cv::NORM_INF) > 1e-3 || cv::determinant(rig.R) < 0)
    fail("R is not a rotation matrix");
  const double b = cv::norm(rig.T);
  if (!(b > 1e-6)) fail("T is zero: the two cameras are at the same place");
  // stereoCalibrate's T is in the units of the board's square size: a rig calibrated with
  // squares given in millimetres would silently make every range 1000 times too long.
  if (b > 2.0)
    fail("|T| = " + std::to_string(b) +
         ": nearfar expects metres (was the calibration board measured in mm?)");
}

// ---- ROS camera_info ----------------------------------------------------------------------

cv::Mat ros_matrix(const yaml::Node& root, const char* key, int rows, int cols) {
  const yaml::Node& m = root.at(key);
  m.expect_keys({"rows", "cols", "data", "dt"});
  const yaml::Node& r = m.at("rows");
  const yaml::Node& c = m.at("cols");
  if (r.as_int() != rows)
    r.fail("expected " + std::to_string(rows) + ", got " + std::to_string(r.as_int()));
  if (c.as_int() != cols)
    c.fail("expected " + std::to_string(cols) + ", got " + std::to_string(c.as_int()));
  std::vector<double> v = m.at("data").as_doubles(static_cast<std::size_t>(rows * cols));
  return cv::Mat(rows, cols, CV_64F, v.data()).clone();
}

struct RosCamera {
  cv::Size size;
  cv::Mat K, D, R, P;
  DistortionModel model = DistortionModel::plumb_bob;
};

RosCamera read_ros_camera(const std::string& path) {
  const yaml::Node root = yaml::load_file(path);
  root.expect_keys({"image_width", "image_height", "camera_name", "camera_matrix",
                    "distortion_model", "distortion_coefficients", "rectification_matrix",
                    "projection_matrix"});
  RosCamera cam;
  const yaml::Node& w = root.at("image_width");
  const yaml::Node& h = root.at("image_height");
  cam.size = {static_cast<int>(w.as_int()), static_cast<int>(h.as_int())};
  if (cam.size.width <= 0) w.fail("must be > 0");
  if (cam.size.height <= 0) h.fail("must be > 0");
  cam.K = ros_matrix(root, "camera_matrix", 3, 3);
  if (!(cam.K.at<double>(0, 0) > 0) || !(cam.K.at<double>(1, 1) > 0))
    root.at("camera_matrix").fail("focal lengths must be > 0");
  const yaml::Node& model = root.at("distortion_model");
  if (!parse_model(model.as_string(), cam.model))
    model.fail("unknown distortion model '" + model.as_string() +
               "' (known: plumb_bob, rational_polynomial, equidistant)");
  const yaml::Node& dist = root.at("distortion_coefficients");
  const yaml::Node& dcols = dist.at("cols");
  const int n = static_cast<int>(dcols.as_int());
  const std::vector<int> ok = allowed_coefficients(cam.model);
  if (std::find(ok.begin(), ok.end(), n) == ok.end())
    dcols.fail(std::string(to_string(cam.model)) + " takes " + join(ok) + " coefficients, got " +
               std::to_string(n));
  cam.D = ros_matrix(root, "distortion_coefficients", 1, n);
  cam.R = ros_matrix(root, "rectification_matrix", 3, 3);
  cam.P = ros_matrix(root, "projection_matrix", 3, 4);
  if (!(cam.P.at<double>(0, 0) > 0) || !(cam.P.at<double>(1, 1) > 0))
    root.at("projection_matrix").fail("focal lengths must be > 0");
  return cam;
}

// The offset of a projection matrix's camera from the rectified left frame: P = K' [I | t].
cv::Mat projection_offset(const cv::Mat& P) {
  return P(cv::Rect(0, 0, 3, 3)).inv() * P.col(3);
}

// ---- OpenCV FileStorage --------------------------------------------------------------------

// Opens `path` for reading into `fs`; errors name the file.
void open_storage(cv::FileStorage& fs, const std::string& path) {
  require_readable(path);
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": not an OpenCV FileStorage file: " + e.msg);
  }
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot open for reading");
}

class StorageFiles {
 public:
  StorageFiles(const std::string& a, const std::string& b) {
    open(a);
    if (!b.empty()) open(b);
    for (const auto& f : files_) names_ += (names_.empty() ? "" : " + ") + f.path;
  }
  const std::string& names() const { return names_; }
  // The first file's node for key, or an empty node.
  cv::FileNode find(const char* key, std::string* from = nullptr) const {
    for (const auto& f : files_) {
      cv::FileNode n = f.fs[key];
      if (!n.empty()) {
        if (from) *from = f.path;
        return n;
      }
    }
    return {};
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::runtime_error(names_ + ": key '" + key + "': " + what);
  }
  cv::Mat matrix(const char* key, bool required) const {
    std::string from;
    const cv::FileNode n = find(key, &from);
    if (n.empty()) {
      if (required) fail(key, "missing");
      return {};
    }
    cv::Mat m;
    try {
      n >> m;
    } catch (const cv::Exception& e) {
      throw std::runtime_error(from + ": key '" + key + "': not a matrix: " + e.msg);
    }
    if (m.empty()) throw std::runtime_error(from + ": key '" + key + "': not a matrix");
    m.convertTo(m, CV_64F);
    return m;
  }

 private:
  struct File {
    std::string path;
    cv::FileStorage fs;
  };
  void open(const std::string& path) {
    File f{path, {}};
    open_storage(f.fs, path);
    files_.push_back(std::move(f));
  }
  std::vector<File> files_;
  std::string names_;
};

cv::Mat expect_shape(const StorageFiles& s, const char* key, cv::Mat m, int rows, int cols) {
  if (m.empty()) return m;
  if (m.rows != rows || m.cols != cols)
    s.fail(key, "expected " + std::to_string(rows) + "x" + std::to_string(cols) + ", got " +
                    std::to_string(m.rows) + "x" + std::to_string(m.cols));
  return m;
}

cv::Size read_size(const StorageFiles& s) {
  const cv::FileNode w = s.find("image_width"), h = s.find("image_height");
  if (!w.empty() || !h.empty()) {
    if (w.empty() || h.empty()) s.fail(w.empty() ? "image_width" : "image_height", "missing");
    if (!w.isInt()) s.fail("image_width", "must be an integer");
    if (!h.isInt()) s.fail("image_height", "must be an integer");
    return {static_cast<int>(w), static_cast<int>(h)};
  }
  for (const char* key : {"size", "image_size", "imageSize"}) {
    const cv::FileNode n = s.find(key);
    if (n.empty()) continue;
    if (!n.isSeq() || n.size() != 2 || !n[0].isInt() || !n[1].isInt())
      s.fail(key, "must be [width, height]");
    return {static_cast<int>(n[0]), static_cast<int>(n[1])};
  }
  s.fail("image_width", "missing (give image_width + image_height, or size: [w, h])");
}

cv::Mat distortion(const StorageFiles& s, const char* key, DistortionModel model) {
  cv::Mat d = s.matrix(key, true);
  if (d.rows != 1 && d.cols != 1) s.fail(key, "must be a row or column vector");
  d = d.reshape(1, 1).clone();
  const std::vector<int> ok = allowed_coefficients(model);
  if (std::find(ok.begin(), ok.end(), d.cols) == ok.end())
    s.fail(key, std::string(to_string(model)) + " takes " + join(ok) + " coefficients, got " +
                    std::to_string(d.cols));
  return d;
}

}  // namespace

const char* to_string(DistortionModel m) {
  switch (m) {
    case DistortionModel::plumb_bob:
      return "plumb_bob";
    case DistortionModel::rational_polynomial:
      return "rational_polynomial";
    case DistortionModel::equidistant:
      return "equidistant";
  }
  return "?";
}

StereoRig read_ros_camera_info(const std::string& left_yaml, const std::string& right_yaml) {
  const RosCamera l = read_ros_camera(left_yaml);
  const RosCamera r = read_ros_camera(right_yaml);
  StereoRig rig;
  rig.source = left_yaml + " + " + right_yaml;
  if (l.size != r.size)
    throw std::runtime_error(rig.source + ": image sizes differ (" + std::to_string(l.size.width) +
                             "x" + std::to_string(l.size.height) + " vs " +
                             std::to_string(r.size.width) + "x" + std::to_string(r.size.height) +
                             ")");
  if (l.model != r.model)
    throw std::runtime_error(rig.source + ": distortion models differ (" + to_string(l.model) +
                             " vs " + to_string(r.model) + ")");
  rig.size = l.size;
  rig.model = l.model;
  rig.K1 = l.K;
  rig.D1 = l.D;
  rig.K2 = r.K;
  rig.D2 = r.D;
  rig.R1 = l.R;
  rig.P1 = l.P;
  rig.R2 = r.R;
  rig.P2 = r.P;
  // In the rectified left frame the right camera sits at -(t2 - t1); undo each rectification
  // rotation to get the raw extrinsics x_r = R x_l + T.
  rig.R = r.R.t() * l.R;
  rig.T = r.R.t() * (projection_offset(r.P) - projection_offset(l.P));
  check_rig(rig, rig.source);
  return rig;
}

StereoRig read_opencv_stereo(const std::string& path, const std::string& extrinsics_path) {
  const StorageFiles s(path, extrinsics_path);
  StereoRig rig;
  rig.source = s.names();
  const cv::FileNode m = s.find("distortion_model");
  if (!m.empty() && (!m.isString() || !parse_model(static_cast<std::string>(m), rig.model)))
    s.fail("distortion_model", "must be plumb_bob, rational_polynomial or equidistant");
  rig.size = read_size(s);
  rig.K1 = expect_shape(s, "M1", s.matrix("M1", true), 3, 3);
  rig.K2 = expect_shape(s, "M2", s.matrix("M2", true), 3, 3);
  rig.D1 = distortion(s, "D1", rig.model);
  rig.D2 = distortion(s, "D2", rig.model);
  rig.R = s.matrix("R", true);
  if (rig.R.total() == 3) {
    cv::Mat rot;
    cv::Rodrigues(rig.R, rot);  // saved as a rotation vector
    rig.R = rot;
  }
  expect_shape(s, "R", rig.R, 3, 3);
  rig.T = s.matrix("T", true);
  if (rig.T.total() != 3) s.fail("T", "must have 3 elements");
  rig.T = rig.T.reshape(1, 3).clone();
  rig.R1 = expect_shape(s, "R1", s.matrix("R1", false), 3, 3);
  rig.R2 = expect_shape(s, "R2", s.matrix("R2", false), 3, 3);
  rig.P1 = expect_shape(s, "P1", s.matrix("P1", false), 3, 4);
  rig.P2 = expect_shape(s, "P2", s.matrix("P2", false), 3, 4);
  const int given = !rig.R1.empty() + !rig.R2.empty() + !rig.P1.empty() + !rig.P2.empty();
  if (given != 0 && given != 4) s.fail("R1", "R1, R2, P1 and P2 go together: give all or none");
  check_rig(rig, rig.source);
  return rig;
}

StereoRig rig_from_rectified(const StereoCalibration& c) {
  StereoRig rig;
  rig.size = {c.width, c.height};
  rig.K1 = (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  rig.K2 = rig.K1.clone();
  rig.D1 = cv::Mat::zeros(1, 5, CV_64F);
  rig.D2 = rig.D1.clone();
  rig.R = cv::Mat::eye(3, 3, CV_64F);
  rig.T = (cv::Mat_<double>(3, 1) << -c.baseline_m, 0, 0);
  rig.R1 = rig.R.clone();
  rig.R2 = rig.R.clone();
  rig.P1 = cv::Mat::zeros(3, 4, CV_64F);
  rig.K1.copyTo(rig.P1(cv::Rect(0, 0, 3, 3)));
  rig.P2 = rig.P1.clone();
  rig.P2.at<double>(0, 3) = -c.fx * c.baseline_m;
  rig.rectified = true;
  rig.mount = c;
  rig.source = "rectified calibration";
  return rig;
}

StereoRig read_rectified_calibration(const std::string& path) {
  StereoRig rig = rig_from_rectified(read_calibration(path));
  rig.source = path;
  return rig;
}

StereoRig read_stereo_calibration(const std::string& path, const std::string& right_path) {
  if (!right_path.empty()) return read_ros_camera_info(path, right_path);
  cv::FileStorage fs;  // which kind of file it is
  open_storage(fs, path);
  if (!fs["baseline_m"].empty()) return read_rectified_calibration(path);
  return read_opencv_stereo(path);
}

}  // namespace nearfar
