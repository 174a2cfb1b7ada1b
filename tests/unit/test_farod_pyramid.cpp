// FAR-OD's distance-normalized pyramid. Scenes (textured ground, a textured box, a painted
// stripe) are ray cast through the 320x240 camera with 3x3 samples per pixel, the ground plane
// is the analytic one of the camera's height, pitch and roll.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "nav/core/geometry.hpp"
#include "nav/farod/pyramid.hpp"
#include "tests/unit/farod_test_camera.hpp"

using namespace nearfar;

#include "alloc_probe.hpp"

namespace {

StereoCalibration calib() {
  return test::farod_test_calibration();
}

using V = Eigen::Vector3d;

// The camera: test::test_camera (farod_test_camera.hpp).
using Camera = test::TestCamera;
constexpr auto camera = test::test_camera;

// d = fx B / Z of the ground z = 0 for that camera: up . P = -h in camera axes.
GroundPlane plane_for(const StereoCalibration& c, double roll_deg) {
  const Camera cam = camera(c, roll_deg);
  const V up(0, 0, 1);
  const V n(up.dot(cam.x), up.dot(cam.y), up.dot(cam.z));
  const double k = c.fx * c.baseline_m / c.camera_height_m;
  GroundPlane g;
  g.valid = true;
  g.disparity = {-k * n.x() / c.fx, -k * n.y() / c.fy,
                 -k * (n.z() - n.x() * c.cx / c.fx - n.y() * c.cy / c.fy)};
  return g;
}

struct Box {  // axis-aligned, robot frame
  V lo, hi;
};
struct Scene {
  double roll_deg = 0.0;
  std::vector<Box> boxes;
  double stripe_x = -1.0;  // a dark band across the ground at this forward x (1 m wide)
};

double hash01(int i, int j) {
  std::uint32_t h =
      static_cast<std::uint32_t>(i) * 73856093u ^ static_cast<std::uint32_t>(j) * 19349663u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return (h & 0xffffu) / 65535.0;
}
// Value noise on a 0.4 m lattice: ground texture of fixed metric size.
double noise(double x, double y) {
  const double gx = x / 0.4, gy = y / 0.4;
  const int i = static_cast<int>(std::floor(gx)), j = static_cast<int>(std::floor(gy));
  const double fx = gx - i, fy = gy - j;
  return (1 - fy) * ((1 - fx) * hash01(i, j) + fx * hash01(i + 1, j)) +
         fy * ((1 - fx) * hash01(i, j + 1) + fx * hash01(i + 1, j + 1));
}

V shade(const Scene& s, const V& o, const V& d) {
  double best = 1e9;
  V colour(235, 206, 135);  // sky (BGR)
  if (d.z() < 0) {
    best = -o.z() / d.z();
    const V p = o + best * d;
    const double t = noise(p.x(), p.y());
    colour = V(60 + 30 * t, 95 + 40 * t, 120 + 50 * t);
    if (s.stripe_x > 0 && std::abs(p.x() - s.stripe_x) < 0.5) colour = V(20, 20, 20);
  }
  for (const Box& b : s.boxes) {
    double lo = 0, hi = 1e9;
    int axis = -1;
    for (int a = 0; a < 3; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        if (o[a] < b.lo[a] || o[a] > b.hi[a]) hi = -1;
        continue;
      }
      double t0 = (b.lo[a] - o[a]) / d[a], t1 = (b.hi[a] - o[a]) / d[a];
      if (t0 > t1) std::swap(t0, t1);
      if (t0 > lo) {
        lo = t0;
        axis = a;
      }
      hi = std::min(hi, t1);
    }
    if (lo > hi || lo >= best || axis < 0) continue;
    best = lo;
    const V p = o + lo * d;
    // A 0.25 m checker on the face the ray entered.
    const double s0 = axis == 0 ? p.y() : p.x(), s1 = axis == 2 ? p.y() : p.z();
    const bool odd =
        (static_cast<int>(std::floor(s0 / 0.25)) + static_cast<int>(std::floor(s1 / 0.25))) & 1;
    colour = odd ? V(40, 200, 230) : V(40, 150, 40);
  }
  return colour;
}

cv::Mat render(const StereoCalibration& c, const Scene& s) {
  const Camera cam = camera(c, s.roll_deg);
  cv::Mat img(c.height, c.width, CV_8UC3);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      V sum = V::Zero();
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          const double su = u + (i - 1) / 3.0, sv = v + (j - 1) / 3.0;
          const V d = cam.x * ((su - c.cx) / c.fx) + cam.y * ((sv - c.cy) / c.fy) + cam.z;
          sum += shade(s, cam.o, d);
        }
      }
      for (int ch = 0; ch < 3; ++ch)
        img.at<cv::Vec3b>(v, u)[ch] = cv::saturate_cast<std::uint8_t>(sum[ch] / 9.0);
    }
  }
  return img;
}

// The robot-frame x whose ground point straight ahead is at depth z (flat ground, no roll).
double x_at_depth(const StereoCalibration& c, double z) {
  const double p = deg2rad(c.camera_pitch_deg);
  return c.mount_x_m + (z - c.camera_height_m * std::sin(p)) / std::cos(p);
}

// The pixel of a robot-frame point.
cv::Point2d project(const StereoCalibration& c, double roll_deg, const V& p) {
  const Camera cam = camera(c, roll_deg);
  const V q = p - cam.o;
  const double z = q.dot(cam.z);
  return {c.cx + c.fx * q.dot(cam.x) / z, c.cy + c.fy * q.dot(cam.y) / z};
}

// Normalized cross-correlation of two same-size images, over all channels.
double ncc(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat fa, fb;
  a.convertTo(fa, CV_64F);
  b.convertTo(fb, CV_64F);
  fa = fa.reshape(1, 1) - cv::mean(fa.reshape(1, 1))[0];
  fb = fb.reshape(1, 1) - cv::mean(fb.reshape(1, 1))[0];
  return fa.dot(fb) / std::sqrt(fa.dot(fa) * fb.dot(fb));
}

// The window-sized patch of `band` centred on the original-image pixel p.
cv::Mat patch_at(const DistancePyramid& pyr, int band, cv::Point2d p) {
  const cv::Point2d q = pyr.to_band(band, p.x, p.y);
  const int w = pyr.params().window_w, h = pyr.params().window_h;
  const int x = static_cast<int>(std::lround(q.x - 0.5 * (w - 1)));
  const int y = (pyr.params().band_rows - h) / 2;
  return pyr.bands()[static_cast<std::size_t>(band)].image(cv::Rect(x, y, w, h)).clone();
}

int nearest_band(const DistancePyramid& pyr, double z) {
  const PyramidParams& p = pyr.params();
  return static_cast<int>(std::lround(std::log(z / p.nearest_m) / std::log(p.band_ratio)));
}

}  // namespace

TEST(FarodPyramid, BandsAreMetricallyUniformAndFootPointsAreAtTheBandDepth) {
  const StereoCalibration c = calib();
  const PyramidParams p;
  DistancePyramid pyr(p, c);
  pyr.build(cv::Mat(c.height, c.width, CV_8UC3, cv::Scalar(90, 120, 140)), plane_for(c, 0.0));
  ASSERT_EQ(pyr.bands().size(), 24u);
  const double pixel_m = p.band_height_m / p.band_rows;  // one band pixel, in metres
  int valid = 0;
  for (std::size_t k = 0; k < pyr.bands().size(); ++k) {
    const PyramidBand& b = pyr.bands()[k];
    EXPECT_NEAR(b.distance_m, p.nearest_m * std::pow(2.0, k / 4.0), 1e-9);
    EXPECT_EQ(b.image.rows, p.band_rows);
    EXPECT_NEAR(b.image.cols, c.width * b.scale, 1.0);
    EXPECT_EQ(b.valid, footline_at_distance(plane_for(c, 0.0), c, b.distance_m).valid) << k;
    valid += b.valid;
  }
  // The ground is visible from ~1.46 m to the horizon: bands 0-2 (1.0-1.41 m) are not.
  EXPECT_FALSE(pyr.bands()[2].valid);
  EXPECT_TRUE(pyr.bands()[3].valid);
  EXPECT_EQ(valid, 21);
  ASSERT_FALSE(pyr.windows().empty());
  for (std::size_t i = 0; i < pyr.windows().size(); ++i) {
    const PyramidWindow& w = pyr.windows()[i];
    const PyramidBand& b = pyr.bands()[static_cast<std::size_t>(w.band)];
    ASSERT_TRUE(b.valid);
    const auto f = pyr.foot_camera(w);
    ASSERT_TRUE(f.has_value());
    EXPECT_NEAR(f->z(), b.distance_m, 1e-6 * b.distance_m);
    EXPECT_NEAR(pyr.foot_robot(w)->z(), 0.0, 1e-6);  // on the ground z = 0
    EXPECT_LT(w.u_begin, w.u);
    EXPECT_LT(w.u, w.u_end);
    // The next window of the band is window_stride band pixels, the same metres everywhere.
    if (i + 1 < pyr.windows().size() && pyr.windows()[i + 1].band == w.band) {
      const auto g = pyr.foot_camera(pyr.windows()[i + 1]);
      EXPECT_NEAR(g->x() - f->x(), p.window_stride * pixel_m, 0.05 * p.window_stride * pixel_m);
    }
    // A window covers window_w band pixels of width on the ground.
    const auto left = ground_point_camera(plane_for(c, 0.0), c, w.u_begin, w.v);
    const auto right = ground_point_camera(plane_for(c, 0.0), c, w.u_end, w.v);
    EXPECT_NEAR(right->x() - left->x(), p.window_w * pixel_m, 0.05 * p.window_w * pixel_m);
  }
  const cv::Mat all = pyr.render();
  EXPECT_EQ(all.rows, 24 * p.band_rows + 23);
  EXPECT_EQ(all.cols, pyr.bands().back().image.cols);
}

TEST(FarodPyramid, AnObjectLooksTheSameAtTwiceTheDistanceFourBandsFarther) {
  const StereoCalibration c = calib();
  DistancePyramid pyr(PyramidParams{}, c);
  const GroundPlane g = plane_for(c, 0.0);
  // A 1.5 x 0.4 x 0.8 m box whose front face stands on the ground at depth 10 m, then 20 m.
  std::vector<cv::Mat> matched, shifted;
  int bands[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    const double z = 10.0 * (1 << i), x = x_at_depth(c, z);
    Scene s;
    s.boxes.push_back({V(x, -0.75, 0.0), V(x + 0.4, 0.75, 0.8)});
    pyr.build(render(c, s), g);
    bands[i] = nearest_band(pyr, z);
    const cv::Point2d foot = project(c, 0.0, V(x, 0.0, 0.0));
    matched.push_back(patch_at(pyr, bands[i], foot));
    // The band two steps (a factor sqrt(2)) nearer than the object's own.
    shifted.push_back(patch_at(pyr, bands[i] - 2, foot));
  }
  EXPECT_EQ(bands[1] - bands[0], 4);
  const double same = ncc(matched[0], matched[1]);
  const double other = ncc(matched[0], shifted[1]);
  EXPECT_GT(same, 0.8);
  // Off by a factor sqrt(2), the box is smaller and its foot off the window's middle row.
  EXPECT_LT(other, 0.8);
  EXPECT_GT(same - other, 0.2) << "same " << same << ", other " << other;
}

TEST(FarodPyramid, LevelingMakesTheFootlinesOfARolledCameraHorizontal) {
  const StereoCalibration c = calib();
  DistancePyramid pyr(PyramidParams{}, c);
  const double roll = 8.0;
  const GroundPlane g = plane_for(c, roll);
  const int k = 12;  // 8 m
  const double z = pyr.bands()[k].distance_m, x = x_at_depth(c, z);
  Scene s;
  s.roll_deg = roll;
  s.stripe_x = x;
  const cv::Mat img = render(c, s);
  pyr.build(img, g);
  EXPECT_NEAR(pyr.roll_rad(), deg2rad(roll), 1e-9);
  const PyramidBand& b = pyr.bands()[k];
  ASSERT_TRUE(b.valid);
  // Ground points at the band's depth, across the view, all map to one band row: the footline,
  // in the middle of the band.
  const double mid = 0.5 * (b.image.rows - 1);
  int inside = 0;
  for (double y = -6.0; y <= 6.0; y += 0.5) {
    const cv::Point2d px = project(c, roll, V(x, y, 0.0));
    if (px.x < 0 || px.x > c.width - 1 || px.y < 0 || px.y > c.height - 1) continue;
    ++inside;
    EXPECT_NEAR(pyr.to_band(k, px.x, px.y).y, mid, 0.5) << y;
  }
  EXPECT_GT(inside, 10);
  // The painted stripe, tilted by ~W tan(8 deg) = 45 rows in the image, is one row in the band:
  // its darkness centroid is the same in every column where it is seen.
  cv::Mat grey;
  cv::extractChannel(b.image, grey, 1);
  std::vector<double> rows;
  for (int col = 0; col < grey.cols; ++col) {
    const cv::Point2d o = pyr.to_original(k, col, mid);
    if (o.x < 2 || o.x > c.width - 3 || o.y < 2 || o.y > c.height - 3) continue;
    double sw = 0, sy = 0;
    for (int r = 0; r < grey.rows; ++r) {
      const double dark = std::max(0.0, 90.0 - grey.at<std::uint8_t>(r, col));
      sw += dark;
      sy += dark * r;
    }
    if (sw > 0) rows.push_back(sy / sw);
  }
  ASSERT_GT(rows.size(), 20u);
  const auto [lo, hi] = std::minmax_element(rows.begin(), rows.end());
  EXPECT_LT(*hi - *lo, 1.0);
  EXPECT_NEAR(0.5 * (*hi + *lo), mid, 1.0);
  const cv::Point2d l = project(c, roll, V(x, 2.0, 0.0)), r = project(c, roll, V(x, -2.0, 0.0));
  EXPECT_GT(std::abs(l.y - r.y), 10.0);  // what leveling removed
}

TEST(FarodPyramid, RebuildKeepsEveryBufferAndDoesNotAllocate) {
  const StereoCalibration c = calib();
  DistancePyramid pyr(PyramidParams{}, c);
  const cv::Mat a = render(c, Scene{}), b = render(c, Scene{5.0, {}, 6.0});
  pyr.build(a, plane_for(c, 0.0));
  std::vector<const std::uint8_t*> data;
  for (const PyramidBand& band : pyr.bands()) data.push_back(band.image.data);
  const std::uint8_t* canvas = pyr.leveled().data;
  const auto* windows = pyr.windows().data();
  const Allocations n = count_allocations([&] { pyr.build(b, plane_for(c, 5.0)); });
  EXPECT_EQ(n.news, 0);
  if (n.mallocs >= 0) {
    EXPECT_EQ(n.mallocs, 0);
  }
  for (std::size_t k = 0; k < data.size(); ++k) EXPECT_EQ(pyr.bands()[k].image.data, data[k]);
  EXPECT_EQ(pyr.leveled().data, canvas);
  EXPECT_EQ(pyr.windows().data(), windows);
  EXPECT_NEAR(pyr.roll_rad(), deg2rad(5.0), 1e-9);
  EXPECT_EQ(probe_news(), 2);  // the counter counts
}

TEST(FarodPyramid, InvalidPlaneLeavesEveryBandInvalidAndEmpty) {
  const StereoCalibration c = calib();
  DistancePyramid pyr(PyramidParams{}, c);
  const cv::Mat img = render(c, Scene{});
  pyr.build(img, plane_for(c, 0.0));
  ASSERT_FALSE(pyr.windows().empty());
  GroundPlane g = plane_for(c, 0.0);
  g.valid = false;
  pyr.build(img, g);
  EXPECT_TRUE(pyr.windows().empty());
  for (const PyramidBand& b : pyr.bands()) {
    EXPECT_FALSE(b.valid);
    EXPECT_EQ(cv::countNonZero(b.image.reshape(1)), 0);
  }
  EXPECT_THROW(pyr.build(cv::Mat(120, 160, CV_8UC3), plane_for(c, 0.0)), std::invalid_argument);
  EXPECT_THROW(pyr.build(cv::Mat(240, 320, CV_8UC1), plane_for(c, 0.0)), std::invalid_argument);
}

TEST(FarodPyramid, BadParametersThrowNamingTheParameter) {
  const StereoCalibration c = calib();
  const auto message = [&](PyramidParams p) {
    try {
      DistancePyramid pyr(p, c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  PyramidParams p;
  p.nearest_m = 0.0;
  EXPECT_NE(message(p).find("nearest_m"), std::string::npos);
  p = {};
  p.window_h = 12;
  EXPECT_NE(message(p).find("window_h"), std::string::npos);
  p = {};
  p.band_ratio = 1.0;
  EXPECT_NE(message(p).find("band_ratio"), std::string::npos);
  p = {};
  p.window_stride = 0;
  EXPECT_NE(message(p).find("window_stride"), std::string::npos);
  p = {};
  p.band_height_m = 0.001;  // far bands thousands of times upsampled
  EXPECT_NE(message(p).find("max_band_width"), std::string::npos);
  StereoCalibration bad = c;
  bad.fx = 0;
  EXPECT_THROW(DistancePyramid(PyramidParams{}, bad), std::invalid_argument);
}
