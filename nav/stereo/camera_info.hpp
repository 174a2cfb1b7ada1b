#pragma once
// The calibration of a raw (unrectified) stereo rig, read from the files people actually have:
// a ROS camera_info YAML pair (camera_calibration's output), an OpenCV FileStorage file written
// after cv::stereoCalibrate / cv::stereoRectify, or nearfar's own calib.yaml for a pair that is
// already rectified (the simulated camera). nav/stereo/rectifier.hpp turns a rig into maps.
//
// Conventions are OpenCV's: camera axes x right, y down, z forward; R, T take a point from the
// left camera's frame to the right camera's (x_r = R x_l + T), in metres.
#include <string>

#include <opencv2/core.hpp>

#include "nav/core/calibration.hpp"

namespace nearfar {

enum class DistortionModel {
  plumb_bob,            // OpenCV's standard model, k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]
  rational_polynomial,  // the same model with 8 coefficients, as ROS names it
  equidistant,          // fisheye: k1 k2 k3 k4 (cv::fisheye)
};
const char* to_string(DistortionModel m);

struct StereoRig {
  cv::Size size;           // raw image size, both cameras
  cv::Mat K1, D1, K2, D2;  // CV_64F: 3x3 intrinsics, 1xN distortion
  cv::Mat R, T;            // CV_64F 3x3 and 3x1: left camera frame -> right
  cv::Mat R1, P1, R2, P2;  // optional (all or none): the file's own rectification
  DistortionModel model = DistortionModel::plumb_bob;
  bool rectified = false;  // input already rectified: identity maps
  // Mount fields (mount_*, camera_*) passed through to the rectified calibration; the robot
  // config normally overrides them. Only nearfar's calib.yaml carries them.
  StereoCalibration mount;
  std::string source;  // file name(s), for error messages
};

// A ROS camera_info pair. Errors name "FILE:LINE: KEY: what" (nav/core/yaml.hpp), e.g. a
// camera_matrix that is not 3x3 or an unknown distortion_model. R and T are recovered from the
// two rectification and projection matrices.
StereoRig read_ros_camera_info(const std::string& left_yaml, const std::string& right_yaml);

// OpenCV FileStorage (YAML/XML/JSON): M1 D1 M2 D2 R T, optionally R1 R2 P1 P2 (Q ignored), and
// the image size as image_width + image_height or as size / image_size / imageSize: [w, h];
// optional distortion_model (plumb_bob, rational_polynomial, equidistant / fisheye). The
// sample stereo_calib.cpp writes intrinsics and extrinsics to two files: pass both, each key
// is taken from the first file that has it. Errors name the file(s) and the key.
StereoRig read_opencv_stereo(const std::string& path, const std::string& extrinsics_path = {});

// nearfar's calib.yaml (nav/core/calibration.hpp) or a calibration already in memory: a
// rectified pair, so the rig rectifies with identity maps.
StereoRig read_rectified_calibration(const std::string& path);
StereoRig rig_from_rectified(const StereoCalibration& calib);

// Whichever of the above `path` holds: with `right_path`, a ROS camera_info pair; otherwise
// nearfar's calib.yaml (it has baseline_m) or an OpenCV stereoCalibrate file (M1 ... T).
StereoRig read_stereo_calibration(const std::string& path, const std::string& right_path = {});

}  // namespace nearfar
