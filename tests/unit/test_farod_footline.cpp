// FAR-OD footlines: the ground plane in disparity space is built analytically for a camera at a
// known height, pitch and roll, and every footline is checked against 3-D ground points at its
// depth projected with the pinhole model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "nav/core/geometry.hpp"
#include "nav/farod/footline.hpp"
#include "nav/stereo/point_cloud_builder.hpp"
#include "tests/unit/farod_test_camera.hpp"

using namespace nearfar;

namespace {

StereoCalibration calib() {
  return test::farod_test_calibration(0.06);
}

// The ground's upward unit normal in camera axes (x right, y down, z forward) for a camera
// pitched down by `pitch` and then rolled by `roll` (right side down) about its optical axis.
Eigen::Vector3d up_in_camera(double pitch_deg, double roll_deg) {
  const double p = deg2rad(pitch_deg), r = deg2rad(roll_deg);
  return {-std::sin(r) * std::cos(p), -std::cos(r) * std::cos(p), -std::sin(p)};
}

// Ground points P satisfy up . P = -h; with P = Z ((u - cx)/fx, (v - cy)/fy, 1) and d = fx B / Z
// that is d = -(fx B / h) (n_x (u - cx)/fx + n_y (v - cy)/fy + n_z), linear in u and v.
GroundPlane plane_for(const StereoCalibration& c, double h, double pitch_deg, double roll_deg) {
  const Eigen::Vector3d n = up_in_camera(pitch_deg, roll_deg);
  const double k = c.fx * c.baseline_m / h;
  GroundPlane g;
  g.valid = true;
  g.disparity = {-k * n.x() / c.fx, -k * n.y() / c.fy,
                 -k * (n.z() - n.x() * c.cx / c.fx - n.y() * c.cy / c.fy)};
  return g;
}

// Pixel of the ground point at depth z and lateral camera-frame offset x.
cv::Point2d project_ground(const StereoCalibration& c, double h, double pitch_deg, double roll_deg,
                           double x, double z) {
  const Eigen::Vector3d n = up_in_camera(pitch_deg, roll_deg);
  const double y = (-h - n.x() * x - n.z() * z) / n.y();
  return {c.cx + c.fx * x / z, c.cy + c.fy * y / z};
}

double distance_to_line(const Footline& f, cv::Point2d p) {
  const double dx = f.x1 - f.x0, dy = f.y1 - f.y0;
  return std::abs(dx * (p.y - f.y0) - dy * (p.x - f.x0)) / std::hypot(dx, dy);
}

}  // namespace

TEST(FarodFootline, FlatGroundFootlineIsTheRowWhereGroundAtThatDepthProjects) {
  const StereoCalibration c = calib();
  const GroundPlane g = plane_for(c, 1.0, 12.0, 0.0);
  for (double z : {2.0, 3.5, 5.0, 10.0, 20.0, 35.0}) {
    const Footline f = footline_at_distance(g, c, z);
    ASSERT_TRUE(f.valid) << z;
    EXPECT_DOUBLE_EQ(f.distance_m, z);
    EXPECT_NEAR(f.disparity, c.fx * c.baseline_m / z, 1e-12);
    EXPECT_NEAR(f.x0, 0.0, 1e-9);  // horizontal: spans the whole width
    EXPECT_NEAR(f.x1, c.width - 1.0, 1e-9);
    EXPECT_NEAR(f.y0, f.y1, 1e-9);
    const cv::Point2d p = project_ground(c, 1.0, 12.0, 0.0, 0.0, z);
    EXPECT_NEAR(f.y0, p.y, 0.5) << z;
  }
  // Farther footlines are higher in the image, and all are below the horizon.
  const Footline h = horizon_line(g, c.width, c.height);
  ASSERT_TRUE(h.valid);
  EXPECT_LT(h.y0, footline_at_distance(g, c, 35.0).y0);
  EXPECT_LT(footline_at_distance(g, c, 35.0).y0, footline_at_distance(g, c, 10.0).y0);
  EXPECT_NEAR(h.y0, c.cy - c.fy * std::tan(deg2rad(12.0)), 0.5);
  EXPECT_NEAR(horizon_roll_rad(g), 0.0, 1e-12);
}

TEST(FarodFootline, RollTiltsEveryFootlineAndTheHorizonByTheRoll) {
  const StereoCalibration c = calib();
  for (double roll : {7.0, -4.0}) {
    const GroundPlane g = plane_for(c, 1.0, 12.0, roll);
    EXPECT_NEAR(horizon_roll_rad(g), deg2rad(roll), 1e-9);
    for (double z : {2.5, 6.0, 15.0, 30.0}) {
      const Footline f = footline_at_distance(g, c, z);
      ASSERT_TRUE(f.valid) << roll << " " << z;
      EXPECT_LT(f.x0, f.x1);
      // Image rows grow downwards: a right-side-down camera sees lines rising to the right.
      EXPECT_NEAR(std::atan2(f.y1 - f.y0, f.x1 - f.x0), -deg2rad(roll), 1e-9);
      for (double x : {-3.0, -1.0, 0.0, 1.5}) {
        const cv::Point2d p = project_ground(c, 1.0, 12.0, roll, x * z / 10.0, z);
        EXPECT_LT(distance_to_line(f, p), 0.5) << roll << " " << z << " " << x;
      }
      // Clipped to the image: both ends on its border, inside it.
      for (double e : {f.x0, f.x1}) EXPECT_TRUE(e >= -1e-9 && e <= c.width - 1 + 1e-9);
      for (double e : {f.y0, f.y1}) EXPECT_TRUE(e >= -1e-9 && e <= c.height - 1 + 1e-9);
    }
    const Footline h = horizon_line(g, c.width, c.height);
    ASSERT_TRUE(h.valid);
    EXPECT_LT(distance_to_line(h, project_ground(c, 1.0, 12.0, roll, 50.0, 1e5)), 0.5);
  }
}

TEST(FarodFootline, SteepRollClipsTheFootlineAtTheImageTopAndBottom) {
  const StereoCalibration c = calib();
  const GroundPlane g = plane_for(c, 1.0, 12.0, 60.0);
  const Footline f = footline_at_distance(g, c, 4.0);
  ASSERT_TRUE(f.valid);
  // It passes ~11 px from the principal point (rolling about the optical axis keeps that
  // distance), so at 60 deg it leaves through the top and bottom rows, not the sides.
  EXPECT_NEAR(std::min(f.y0, f.y1), 0.0, 1e-6);
  EXPECT_NEAR(std::max(f.y0, f.y1), c.height - 1.0, 1e-6);
  const double dx = f.x1 - f.x0;
  EXPECT_NEAR(dx, (c.height - 1.0) / std::tan(deg2rad(60.0)), 1e-6);
  EXPECT_NEAR(std::atan2(f.y1 - f.y0, dx), -deg2rad(60.0), 1e-9);
  EXPECT_LT(distance_to_line(f, project_ground(c, 1.0, 12.0, 60.0, 0.0, 4.0)), 0.5);
}

TEST(FarodFootline, FootlinesOutsideTheImageOrAboveTheHorizonAreInvalid) {
  const StereoCalibration c = calib();
  const GroundPlane g = plane_for(c, 1.0, 12.0, 0.0);
  // The bottom row sees the ground at depth h cos(vfov/2) / sin(p + vfov/2).
  const double half = std::atan(c.cy / c.fy);
  const double nearest = std::cos(half) / std::sin(deg2rad(12.0) + half);
  EXPECT_FALSE(footline_at_distance(g, c, 0.95 * nearest).valid);
  EXPECT_TRUE(footline_at_distance(g, c, 1.05 * nearest).valid);
  EXPECT_FALSE(footline_at_disparity(g, 0.0, c.width, c.height).valid);
  EXPECT_FALSE(footline_at_disparity(g, -1.0, c.width, c.height).valid);
  // Looking 40 deg up, the ground is below the image: no footline, no horizon inside it.
  const GroundPlane up = plane_for(c, 1.0, -40.0, 0.0);
  EXPECT_FALSE(footline_at_distance(up, c, 5.0).valid);
  EXPECT_FALSE(horizon_line(up, c.width, c.height).valid);
  GroundPlane invalid = g;
  invalid.valid = false;
  EXPECT_FALSE(footline_at_distance(invalid, c, 5.0).valid);
  EXPECT_FALSE(horizon_line(invalid, c.width, c.height).valid);
  GroundPlane flat = g;  // one disparity everywhere: not a ground seen by this camera
  flat.disparity = {0.0, 0.0, 3.0};
  EXPECT_FALSE(footline_at_disparity(flat, 3.0, c.width, c.height).valid);
  EXPECT_DOUBLE_EQ(horizon_roll_rad(flat), 0.0);
  EXPECT_THROW(footline_at_distance(g, c, 0.0), std::invalid_argument);
}

TEST(FarodFootline, GroundPointsOfAFootlineHaveItsDepthAndLieOnTheGround) {
  const StereoCalibration c = calib();
  const GroundPlane g = plane_for(c, c.camera_height_m, c.camera_pitch_deg, 0.0);
  const Eigen::Vector3d n = up_in_camera(c.camera_pitch_deg, 0.0);
  for (double z : {2.0, 8.0, 25.0}) {
    const Footline f = footline_at_distance(g, c, z);
    ASSERT_TRUE(f.valid);
    for (double t : {0.0, 0.3, 1.0}) {
      const double u = f.x0 + t * (f.x1 - f.x0), v = f.y0 + t * (f.y1 - f.y0);
      const auto pc = ground_point_camera(g, c, u, v);
      ASSERT_TRUE(pc.has_value());
      EXPECT_NEAR(pc->z(), z, 1e-9 * z);
      EXPECT_NEAR(n.dot(*pc), -c.camera_height_m, 1e-9);
      // In the robot frame the ground under the nominal mount is z = 0, range ahead grows.
      const auto pr = ground_point_robot(g, c, u, v);
      ASSERT_TRUE(pr.has_value());
      EXPECT_NEAR(pr->z(), 0.0, 1e-9);
      EXPECT_NEAR(
          pr->x(),
          c.mount_x_m + (z - c.camera_height_m * std::sin(deg2rad(12.0))) / std::cos(deg2rad(12.0)),
          1e-9);
    }
  }
  EXPECT_FALSE(ground_point_camera(g, c, 160.0, 2.0).has_value());  // above the horizon
}

TEST(FarodFootline, RobotFrameFootPointsMatchTheStereoCloud) {
  // The stereo stage's own triangulation of the plane's disparities must give the same points,
  // so that window foot points and stereo labels meet in one frame.
  const StereoCalibration c = calib();
  const GroundPlane g = plane_for(c, c.camera_height_m, c.camera_pitch_deg, 0.0);
  cv::Mat disparity(c.height, c.width, CV_32FC1);
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u)
      disparity.at<float>(v, u) =
          static_cast<float>(g.disparity[0] * u + g.disparity[1] * v + g.disparity[2]);
  const CloudBuilder builder(c, 7);
  PointCloud cloud(builder.max_points(disparity.size()));
  builder.build(disparity, cloud);
  ASSERT_GT(cloud.size(), 100u);
  for (const CloudPoint& p : cloud) {
    const auto q = ground_point_robot(g, c, p.u, p.v);
    ASSERT_TRUE(q.has_value());
    const double tol = 1e-5 * std::max(1.0, q->norm() * q->norm());  // float cloud
    EXPECT_NEAR(q->x(), p.x, tol);
    EXPECT_NEAR(q->y(), p.y, tol);
    EXPECT_NEAR(q->z(), p.z, tol);
  }
}

TEST(FarodFootline, BandDistancesDoubleEveryFourBands) {
  const auto z = band_distances(1.0);
  ASSERT_EQ(z.size(), 24u);
  EXPECT_DOUBLE_EQ(z[0], 1.0);
  for (int k = 0; k + 1 < 24; ++k) EXPECT_NEAR(z[k + 1] / z[k], std::pow(2.0, 0.25), 1e-12);
  for (int k = 0; k + 4 < 24; ++k) EXPECT_NEAR(z[k + 4] / z[k], 2.0, 1e-12);
  EXPECT_NEAR(z[23], std::pow(2.0, 23.0 / 4.0), 1e-9);
  const StereoCalibration c = calib();
  EXPECT_NEAR(disparity_at_distance(c, 10.0) * 10.0, c.fx * c.baseline_m, 1e-12);
  try {
    band_distances(0.0);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("nearest_m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(band_distances(1.0, 1.0), std::invalid_argument);
  EXPECT_THROW(disparity_at_distance(c, -2.0), std::invalid_argument);
}
