#pragma once
// Footlines of Hadsell et al. (sec. 5.1): the image line where the ground plane is at a given
// distance, computed directly from the plane in disparity space, and the horizon (disparity 0)
// with its roll. FAR-OD crops its distance-normalized pyramid around these lines.
//
// Distance means depth along the left optical axis (the Z that stereo measures, d = fx B / Z).
// A plane in (u, v, d) is linear, so the points of the ground at one depth form a straight image
// line a u + b v + c = d; points at one Euclidean range would form a conic instead. The paper
// computes its footlines "directly" from [row, column, disparity, offset] and a disparity, so
// its distances are depths too. Straight ahead on flat ground with the camera h above it and
// pitched down by p, the horizontal range of a footline's point is (Z - h sin p) / cos p.
//
// Image coordinates are pixel centres: column u in [0, width - 1], row v in [0, height - 1].
#include <array>
#include <cmath>
#include <optional>

#include <Eigen/Core>

#include "nav/core/calibration.hpp"
#include "nav/core/ground_plane.hpp"

namespace nearfar {

struct Footline {
  bool valid = false;  // the line crosses the image (and, but for the horizon, disparity > 0)
  // Endpoints, clipped to the image, left to right (x0 <= x1; for a vertical line y0 <= y1).
  double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0;
  double distance_m = 0.0;  // depth; 0 when only the disparity was given
  double disparity = 0.0;
};

// The line where g.disparity has value `disparity`, clipped to a width x height image. Invalid
// when g is not valid, when the plane has no slope in the image (every pixel at one
// disparity), when disparity <= 0 (at or above the horizon there is no ground) or when the line
// misses the image. No heap allocation.
Footline footline_at_disparity(const GroundPlane& g, double disparity, int width, int height);

// The same for a depth, in the calibration's image; fills distance_m. Throws
// std::invalid_argument if distance_m is not > 0. No heap allocation.
Footline footline_at_distance(const GroundPlane& g, const StereoCalibration& cal,
                              double distance_m);

// d = fx B / Z. Throws std::invalid_argument if distance_m is not > 0.
double disparity_at_distance(const StereoCalibration& cal, double distance_m);

// The horizon, where ground disparity reaches 0 (points at infinity). Valid when g is valid,
// sloped and the line crosses the image; it is often above the image when looking down.
Footline horizon_line(const GroundPlane& g, int width, int height);

// The angle (radians) of every footline in the image, atan2(a, b): positive when the lines rise
// towards the right of the image, i.e. when the camera is rolled with its right side down
// relative to the ground (the sign of GroundPlane::roll_deg). For a camera rolled by phi about
// its optical axis and fx == fy it is exactly phi, at any pitch; rotating the image by it about
// any point levels every footline. 0 for an invalid or unsloped plane.
double horizon_roll_rad(const GroundPlane& g);

// The ground point seen at pixel (u, v), from the disparity plane (so a point of a footline has
// exactly that footline's depth): camera frame (OpenCV: x right, y down, z forward), and the
// robot frame through the calibration's nominal mount, as CloudBuilder maps stereo points, so
// that these points and the stereo labels share one frame. Empty where the plane's disparity is
// not > 0 (at or above the horizon) or the plane is not valid. No heap allocation.
std::optional<Eigen::Vector3d> ground_point_camera(const GroundPlane& g,
                                                   const StereoCalibration& cal, double u,
                                                   double v);
std::optional<Eigen::Vector3d> ground_point_robot(const GroundPlane& g,
                                                  const StereoCalibration& cal, double u, double v);
// Camera frame -> robot frame through the nominal mount (no roll, camera_pitch_deg down).
Eigen::Vector3d camera_to_robot(const StereoCalibration& cal, const Eigen::Vector3d& p_camera);

// The paper's 24 band distances: a geometric progression from nearest_m by `ratio`
// (2^(1/4) in the paper). Throws std::invalid_argument unless nearest_m > 0 and ratio > 1.
inline constexpr int kPaperBands = 24;
std::array<double, kPaperBands> band_distances(double nearest_m,
                                               double ratio = std::pow(2.0, 0.25));

}  // namespace nearfar
