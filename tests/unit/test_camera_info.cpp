// Reading stereo rigs (ROS camera_info pair, OpenCV FileStorage, nearfar calib.yaml) and
// rectifying a raw rig with rotation and distortion.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "nav/core/calibration.hpp"
#include "nav/stereo/camera_info.hpp"
#include "nav/stereo/rectifier.hpp"

using namespace nearfar;
namespace fs = std::filesystem;

namespace {

// A 640x480 rig with a slightly rotated right camera, different intrinsics and real lens
// distortion: what a hand-assembled pair looks like after cv::stereoCalibrate.
struct RawRig {
  cv::Size size{640, 480};
  cv::Mat K1 = (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 502, 240, 0, 0, 1);
  cv::Mat K2 = (cv::Mat_<double>(3, 3) << 505, 0, 330, 0, 506, 236, 0, 0, 1);
  cv::Mat D1 = (cv::Mat_<double>(1, 5) << -0.25, 0.08, 0.001, -0.0008, -0.01);
  cv::Mat D2 = (cv::Mat_<double>(1, 5) << -0.22, 0.06, -0.0005, 0.0007, 0.0);
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.01, -0.02, 0.005);
  cv::Mat T = (cv::Mat_<double>(3, 1) << -0.12, 0.003, -0.002);
  cv::Mat R() const {
    cv::Mat r;
    cv::Rodrigues(rvec, r);
    return r;
  }
};

class CameraInfo : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) / ("nearfar_camera_info_" + std::string(info->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name)) << text;
    return path(name);
  }
  fs::path dir_;
};

std::string numbers(const cv::Mat& m) {
  std::string s;
  char buf[32];
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) {
      std::snprintf(buf, sizeof buf, "%.12g", m.at<double>(r, c));
      s += (s.empty() ? "" : ", ") + std::string(buf);
    }
  return "[" + s + "]";
}

std::string ros_matrix(const char* key, const cv::Mat& m) {
  return std::string(key) + ":\n  rows: " + std::to_string(m.rows) +
         "\n  cols: " + std::to_string(m.cols) + "\n  data: " + numbers(m) + "\n";
}

// The layout camera_calibration writes; the line numbers below depend on it.
std::string ros_yaml(const char* name, const cv::Mat& K, const char* model, const cv::Mat& D,
                     const cv::Mat& R, const cv::Mat& P) {
  return "image_width: 640\nimage_height: 480\ncamera_name: " + std::string(name) + "\n" +
         ros_matrix("camera_matrix", K) +            // lines 4-7
         "distortion_model: " + model + "\n" +       // line 8
         ros_matrix("distortion_coefficients", D) +  // lines 9-12
         ros_matrix("rectification_matrix", R) +     // lines 13-16
         ros_matrix("projection_matrix", P);         // lines 17-20
}

struct RosPair {
  std::string left, right;
};

RosPair ros_pair(const RawRig& rig) {
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, rig.size, rig.R(), rig.T, R1, R2, P1, P2, Q,
                    cv::CALIB_ZERO_DISPARITY, 0.0);
  return {ros_yaml("narrow_stereo/left", rig.K1, "plumb_bob", rig.D1, R1, P1),
          ros_yaml("narrow_stereo/right", rig.K2, "plumb_bob", rig.D2, R2, P2)};
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST_F(CameraInfo, RosPairGivesBackTheRigAndItsRectification) {
  const RawRig raw;
  const RosPair p = ros_pair(raw);
  const StereoRig rig =
      read_ros_camera_info(write("left.yaml", p.left), write("right.yaml", p.right));
  EXPECT_EQ(rig.size, raw.size);
  EXPECT_EQ(rig.model, DistortionModel::plumb_bob);
  EXPECT_LT(cv::norm(rig.K1, raw.K1), 1e-9);
  EXPECT_LT(cv::norm(rig.D2, raw.D2), 1e-9);
  // R and T are not in camera_info; they come back from the rectification and projection.
  EXPECT_LT(cv::norm(rig.R, raw.R(), cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(rig.T, raw.T, cv::NORM_INF), 1e-9);
  const Rectifier rect(rig);
  EXPECT_FALSE(rect.identity());
  EXPECT_NEAR(rect.calibration().baseline_m, cv::norm(raw.T), 1e-9);
  EXPECT_DOUBLE_EQ(rect.calibration().fx, rig.P1.at<double>(0, 0));
  EXPECT_DOUBLE_EQ(rect.calibration().cy, rig.P1.at<double>(1, 2));
}

TEST_F(CameraInfo, WrongMatrixSizeNamesFileLineAndKey) {
  const RosPair p = ros_pair(RawRig{});
  const std::string right = write("right.yaml", p.right);
  std::string bad_rows = p.left;
  bad_rows.replace(bad_rows.find("rows: 3"), 7, "rows: 4");
  const std::string l1 = write("left.yaml", bad_rows);
  EXPECT_EQ(error_of([&] { read_ros_camera_info(l1, right); }),
            l1 + ":5: camera_matrix.rows: expected 3, got 4");

  std::string short_data = p.left;
  short_data.replace(short_data.find(", 1]"), 4, "]");  // the camera matrix's last element
  const std::string l2 = write("left2.yaml", short_data);
  const std::string e2 = error_of([&] { read_ros_camera_info(l2, right); });
  EXPECT_NE(e2.find(l2 + ":7: camera_matrix.data: expected"), std::string::npos) << e2;
  EXPECT_NE(e2.find("8 items"), std::string::npos) << e2;

  std::string short_projection = p.right;
  short_projection.replace(short_projection.rfind("cols: 4"), 7, "cols: 3");
  const std::string r3 = write("right3.yaml", short_projection);
  EXPECT_EQ(error_of([&] { read_ros_camera_info(write("good_left.yaml", p.left), r3); }),
            r3 + ":19: projection_matrix.cols: expected 4, got 3");
}

TEST_F(CameraInfo, UnknownDistortionModelIsRefused) {
  const RosPair p = ros_pair(RawRig{});
  std::string left = p.left;
  left.replace(left.find("plumb_bob"), 9, "kannala_brandt");
  const std::string l = write("left.yaml", left);
  const std::string e = error_of([&] { read_ros_camera_info(l, write("right.yaml", p.right)); });
  EXPECT_EQ(e, l + ":8: distortion_model: unknown distortion model 'kannala_brandt' "
                   "(known: plumb_bob, rational_polynomial, equidistant)");
  // A known model with the wrong number of coefficients is refused too.
  std::string fisheye5 = p.left;
  fisheye5.replace(fisheye5.find("plumb_bob"), 9, "equidistant");
  const std::string l2 = write("left2.yaml", fisheye5);
  const std::string e2 = error_of([&] { read_ros_camera_info(l2, write("r.yaml", p.right)); });
  EXPECT_NE(e2.find(l2 + ":11: distortion_coefficients.cols: equidistant takes 4"),
            std::string::npos)
      << e2;
}

void write_opencv(const std::string& file, const RawRig& raw, bool with_size_key,
                  bool with_t = true, double t_scale = 1.0) {
  cv::FileStorage out(file, cv::FileStorage::WRITE);
  if (with_size_key) {
    out << "size" << raw.size;
  } else {
    out << "image_width" << raw.size.width << "image_height" << raw.size.height;
  }
  out << "M1" << raw.K1 << "D1" << raw.D1 << "M2" << raw.K2 << "D2" << raw.D2 << "R" << raw.R();
  if (with_t) out << "T" << raw.T * t_scale;
}

TEST_F(CameraInfo, OpenCvFileStorageRig) {
  const RawRig raw;
  write_opencv(path("stereo.yml"), raw, false);
  const StereoRig rig = read_opencv_stereo(path("stereo.yml"));
  EXPECT_EQ(rig.size, raw.size);
  EXPECT_LT(cv::norm(rig.K2, raw.K2), 1e-12);
  EXPECT_LT(cv::norm(rig.D1, raw.D1), 1e-12);
  EXPECT_LT(cv::norm(rig.R, raw.R()), 1e-12);
  EXPECT_LT(cv::norm(rig.T, raw.T), 1e-12);
  EXPECT_TRUE(rig.P1.empty());  // rectified by cv::stereoRectify
  EXPECT_NEAR(Rectifier(rig).calibration().baseline_m, cv::norm(raw.T), 1e-9);

  // stereo_calib.cpp's split: intrinsics in one file, extrinsics + rectification in another,
  // and the size as `size: [w, h]`.
  write_opencv(path("intrinsics.yml"), raw, true, false);
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(raw.K1, raw.D1, raw.K2, raw.D2, raw.size, raw.R(), raw.T, R1, R2, P1, P2, Q,
                    cv::CALIB_ZERO_DISPARITY, 0.0);
  {
    cv::FileStorage ext(path("extrinsics.yml"), cv::FileStorage::WRITE);
    ext << "R" << raw.R() << "T" << raw.T << "R1" << R1 << "R2" << R2 << "P1" << P1 << "P2" << P2
        << "Q" << Q;
  }
  const StereoRig split = read_opencv_stereo(path("intrinsics.yml"), path("extrinsics.yml"));
  EXPECT_EQ(split.size, raw.size);
  EXPECT_LT(cv::norm(split.T, raw.T), 1e-12);
  EXPECT_LT(cv::norm(split.P2, P2), 1e-12);
}

TEST_F(CameraInfo, OpenCvFileStorageErrorsNameFileAndKey) {
  const RawRig raw;
  write_opencv(path("no_t.yml"), raw, false, false);
  EXPECT_EQ(error_of([&] { read_opencv_stereo(path("no_t.yml")); }),
            path("no_t.yml") + ": key 'T': missing");
  write_opencv(path("mm.yml"), raw, false, true, 1000.0);
  EXPECT_NE(error_of([&] { read_opencv_stereo(path("mm.yml")); }).find("mm"), std::string::npos);
  {
    cv::FileStorage out(path("bad_m1.yml"), cv::FileStorage::WRITE);
    out << "image_width" << 640 << "image_height" << 480 << "M1" << cv::Mat::eye(2, 3, CV_64F);
  }
  EXPECT_EQ(error_of([&] { read_opencv_stereo(path("bad_m1.yml")); }),
            path("bad_m1.yml") + ": key 'M1': expected 3x3, got 2x3");
  write("nosize.yml", "%YAML:1.0\n---\nM1: [1, 2]\n");
  EXPECT_NE(error_of([&] { read_opencv_stereo(path("nosize.yml")); }).find("key 'image_width'"),
            std::string::npos);
  EXPECT_NE(error_of([&] { read_opencv_stereo(path("absent.yml")); }).find("absent.yml"),
            std::string::npos);
}

TEST_F(CameraInfo, MissingOrUnparsableFilesAreRefusedByName) {
  const std::string absent = path("absent.yaml");
  const std::string why = absent + ": cannot open for reading (No such file or directory)";
  EXPECT_EQ(error_of([&] { read_stereo_calibration(absent); }), why);
  EXPECT_EQ(error_of([&] { read_calibration(absent); }), why);
  EXPECT_EQ(error_of([&] { read_opencv_stereo(absent); }), why);
  // A directory opens as a stream on Linux: it must be refused as what it is.
  const std::string dir = dir_.string();
  const std::string dir_why = dir + ": cannot open for reading (Is a directory)";
  EXPECT_EQ(error_of([&] { read_calibration(dir); }), dir_why);
  EXPECT_EQ(error_of([&] { read_stereo_calibration(dir); }), dir_why);
  const std::string garbage = write("garbage.yaml", "foo: [1, 2\n  bar: }\n");
  const std::string e = error_of([&] { read_stereo_calibration(garbage); });
  EXPECT_EQ(e.rfind(garbage + ": not an OpenCV FileStorage file: ", 0), 0u) << e;
}

TEST_F(CameraInfo, NearfarCalibrationIsIdentity) {
  StereoCalibration c;
  c.width = 320;
  c.height = 240;
  c.fx = c.fy = 246.4;
  c.cx = 159.5;
  c.cy = 119.5;
  c.baseline_m = 0.12;
  c.camera_pitch_deg = 12;
  c.mount_x_m = 0.3;
  write_calibration(c, path("calib.yaml"));
  const StereoRig rig = read_rectified_calibration(path("calib.yaml"));
  EXPECT_TRUE(rig.rectified);
  Rectifier rect(rig);
  EXPECT_TRUE(rect.identity());
  EXPECT_DOUBLE_EQ(rect.calibration().fx, c.fx);
  EXPECT_DOUBLE_EQ(rect.calibration().baseline_m, c.baseline_m);
  EXPECT_DOUBLE_EQ(rect.calibration().camera_pitch_deg, 12.0);
  cv::Mat l(240, 320, CV_8UC3), r(240, 320, CV_8UC3), lo, ro;
  cv::randu(l, 0, 255);
  cv::randu(r, 0, 255);
  rect.rectify(l, r, lo, ro);
  EXPECT_EQ(cv::norm(lo, l, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(ro, r, cv::NORM_INF), 0.0);
  // Downscaled pass-through: the calibration follows the pixel grid.
  Rectifier half(c, 160);
  EXPECT_EQ(half.output_size(), cv::Size(160, 120));
  EXPECT_DOUBLE_EQ(half.calibration().fx, c.fx / 2);
  EXPECT_DOUBLE_EQ(half.calibration().cx, 79.5);
  half.rectify(l, r, lo, ro);
  ASSERT_EQ(lo.size(), cv::Size(160, 120));
  cv::Mat area;  // the integer-factor downscale is OpenCV's INTER_AREA, bar rounding
  cv::resize(r, area, {160, 120}, 0, 0, cv::INTER_AREA);
  EXPECT_LE(cv::norm(ro, area, cv::NORM_INF), 1.0);
  EXPECT_THROW(Rectifier(c, 400), std::invalid_argument);
  EXPECT_THROW(rect.rectify(lo, ro, l, r), std::invalid_argument);  // wrong input size
}

// A Gaussian spot where each camera sees `point`; returns both images.
void spot_pair(const RawRig& raw, bool fisheye, const cv::Point3d& point, cv::Mat& left,
               cv::Mat& right, const cv::Mat& D1, const cv::Mat& D2) {
  const std::vector<cv::Point3d> pts{point};
  std::vector<cv::Point2d> pl, pr;
  const cv::Mat zero = cv::Mat::zeros(3, 1, CV_64F);
  if (fisheye) {
    cv::fisheye::projectPoints(pts, pl, zero, zero, raw.K1, D1);
    cv::fisheye::projectPoints(pts, pr, raw.rvec, raw.T, raw.K2, D2);
  } else {
    cv::projectPoints(pts, zero, zero, raw.K1, D1, pl);
    cv::projectPoints(pts, raw.rvec, raw.T, raw.K2, D2, pr);
  }
  auto draw = [&](cv::Mat& img, cv::Point2d c) {
    img = cv::Mat::zeros(raw.size, CV_8UC1);
    for (int v = 0; v < img.rows; ++v)
      for (int u = 0; u < img.cols; ++u) {
        const double r2 = (u - c.x) * (u - c.x) + (v - c.y) * (v - c.y);
        if (r2 < 100) img.at<uchar>(v, u) = cv::saturate_cast<uchar>(250 * std::exp(-r2 / 8.0));
      }
  };
  draw(left, pl[0]);
  draw(right, pr[0]);
}

cv::Point2d centroid(const cv::Mat& img) {
  const cv::Moments m = cv::moments(img);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

TEST_F(CameraInfo, RectifiedRigPutsAPointOnOneRow) {
  for (bool fisheye : {false, true}) {
    SCOPED_TRACE(fisheye ? "equidistant" : "plumb_bob");
    const RawRig raw;
    StereoRig rig;
    rig.size = raw.size;
    rig.K1 = raw.K1;
    rig.K2 = raw.K2;
    rig.D1 = fisheye ? (cv::Mat_<double>(1, 4) << 0.05, -0.01, 0.002, 0.0) : raw.D1;
    rig.D2 = fisheye ? (cv::Mat_<double>(1, 4) << 0.04, -0.008, 0.001, 0.0) : raw.D2;
    rig.R = raw.R();
    rig.T = raw.T;
    rig.model = fisheye ? DistortionModel::equidistant : DistortionModel::plumb_bob;
    rig.source = "synthetic rig";
    Rectifier rect(rig);
    const StereoCalibration& c = rect.calibration();
    // The rectified left frame, to know each point's rectified depth.
    cv::Mat R1, R2, P1, P2, Q;
    if (fisheye) {
      cv::fisheye::stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, rig.size, rig.R, rig.T, R1, R2, P1,
                                 P2, Q, cv::CALIB_ZERO_DISPARITY, rig.size, 0.0, 1.0);
    } else {
      cv::stereoRectify(rig.K1, rig.D1, rig.K2, rig.D2, rig.size, rig.R, rig.T, R1, R2, P1, P2, Q,
                        cv::CALIB_ZERO_DISPARITY, 0.0);
    }
    int checked = 0;
    for (const cv::Point3d& p :
         {cv::Point3d(-0.9, -0.6, 3), cv::Point3d(1.0, 0.7, 4), cv::Point3d(0, 0, 6),
          cv::Point3d(-0.5, 0.6, 2.5), cv::Point3d(1.2, -0.8, 5)}) {
      cv::Mat l, r, lo, ro;
      spot_pair(raw, fisheye, p, l, r, rig.D1, rig.D2);
      rect.rectify(l, r, lo, ro);
      ASSERT_GT(cv::sum(lo)[0], 1000) << "left spot left the rectified image";
      ASSERT_GT(cv::sum(ro)[0], 1000) << "right spot left the rectified image";
      const cv::Point2d a = centroid(lo), b = centroid(ro);
      EXPECT_NEAR(a.y, b.y, 0.5) << "point " << p;
      const cv::Mat x = R1 * (cv::Mat_<double>(3, 1) << p.x, p.y, p.z);
      EXPECT_NEAR(a.x - b.x, c.fx * c.baseline_m / x.at<double>(2), 0.5) << "point " << p;
      ++checked;
    }
    EXPECT_EQ(checked, 5);
  }
}

}  // namespace
