#pragma once
// Calibration of a rectified stereo pair and its mounting on the robot.
#include <string>

namespace nearfar {

struct StereoCalibration {
  int width = 0, height = 0;
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;  // rectified pinhole (both cameras)
  double baseline_m = 0.12;                       // left camera to right camera
  // Mount of the left camera's optical centre on the robot (robot frame, REP-103).
  double mount_x_m = 0.0, mount_y_m = 0.06;
  double camera_height_m = 1.0;   // above the ground under the robot
  double camera_pitch_deg = 0.0;  // positive = looking down

  double disparity_px(double depth_m) const { return fx * baseline_m / depth_m; }
};

// The rectified pinhole's fields of view, degrees.
double hfov_deg(const StereoCalibration& calib);
double vfov_deg(const StereoCalibration& calib);
// Where a view ray depressed `depression_rad` below the horizon meets flat ground `height_m`
// below the camera, metres ahead of it: 0 at or past straight down, infinity at or above the
// horizon. With the bottom image row's depression, where the camera's view of the ground begins.
double ground_line_m(double height_m, double depression_rad);

// Writes OpenCV FileStorage YAML: K (3x3), image_width, image_height, baseline_m,
// camera_height_m, camera_pitch_deg, mount_x_m, mount_y_m. Throws std::runtime_error naming
// the file if it cannot be written.
void write_calibration(const StereoCalibration& calib, const std::string& path);
// Reads what write_calibration writes; errors name the file and the key.
StereoCalibration read_calibration(const std::string& path);
// Throws std::runtime_error "[WHAT ]PATH: cannot open for reading (REASON)" unless the file
// opens; a directory is refused too (an ifstream opens one). Readers call it before
// cv::FileStorage, which would log its own failure to stderr first.
void require_readable(const std::string& path, const std::string& what = {});

}  // namespace nearfar
