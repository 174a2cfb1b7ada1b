#include "hal/sim/overview.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/imgproc.hpp>

namespace nearfar::sim {
namespace {

cv::Scalar bgr(V3 c, double k = 1.0) {
  auto ch = [&](float v) {
    return std::clamp(255.0 * std::pow(std::max(0.f, v) * k, 1 / 2.2), 0.0, 255.0);
  };
  return {ch(c.z), ch(c.y), ch(c.x)};
}

}  // namespace

cv::Mat render_overview(const World& world, const std::vector<Vec2>& path, double px_per_m,
                        int max_px) {
  const HeightField& tf = world.terrain;
  const double sx = (tf.nx - 1) * tf.resolution, sy = (tf.ny - 1) * tf.resolution;
  // Small worlds (the lab) are drawn larger so that a 1 m robot is more than a few pixels.
  px_per_m = std::min(std::max(px_per_m, 600.0 / std::max(sx, sy)), max_px / std::max(sx, sy));
  const int w = std::max(1, static_cast<int>(sx * px_per_m)),
            h = std::max(1, static_cast<int>(sy * px_per_m));
  cv::Mat img(h, w, CV_8UC3);
  auto to_px = [&](double x, double y) {
    return cv::Point(static_cast<int>((x - tf.origin_x) * px_per_m),
                     static_cast<int>(h - 1 - (y - tf.origin_y) * px_per_m));
  };
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const double x = tf.origin_x + (c + 0.5) / px_per_m,
                   y = tf.origin_y + (h - 1 - r + 0.5) / px_per_m;
      const Material& m = world.materials[world.ground.at(x, y)];
      const Vec2 g = tf.gradient(x, y);
      const double shade =
          std::clamp(1.0 - 2.0 * (g.x - g.y), 0.6, 1.3);  // light from the north-west
      const cv::Scalar s = bgr(m.albedo, shade);
      img.at<cv::Vec3b>(r, c) =
          cv::Vec3b(static_cast<uchar>(s[0]), static_cast<uchar>(s[1]), static_cast<uchar>(s[2]));
    }
  }
  // Obstacles, lowest first so crowns cover trunks.
  std::vector<int> order(world.primitives.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return world.primitives[a].c.z + world.primitives[a].h.z <
           world.primitives[b].c.z + world.primitives[b].h.z;
  });
  for (int i : order) {
    const Primitive& p = world.primitives[static_cast<std::size_t>(i)];
    const cv::Scalar col =
        bgr(world.materials[p.material].albedo, p.shape == Shape::bush ? 0.8 : 0.7);
    if (p.shape == Shape::box) {
      std::vector<cv::Point> pts;
      for (auto [a, b] : {std::pair{1, 1}, {-1, 1}, {-1, -1}, {1, -1}}) {
        const double lx = a * p.h.x, ly = b * p.h.y;
        pts.push_back(to_px(p.c.x + p.cos_yaw * lx - p.sin_yaw * ly,
                            p.c.y + p.sin_yaw * lx + p.cos_yaw * ly));
      }
      cv::fillConvexPoly(img, pts, col, cv::LINE_AA);
      cv::polylines(img, pts, true, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
    } else {
      const int rad = std::max(1, static_cast<int>(std::max(p.h.x, p.h.y) * px_per_m));
      cv::circle(img, to_px(p.c.x, p.c.y), rad, col, cv::FILLED, cv::LINE_AA);
      if (p.shape == Shape::bush)
        cv::circle(img, to_px(p.c.x, p.c.y), rad, cv::Scalar(20, 60, 20), 1, cv::LINE_AA);
    }
  }
  for (const Region& r : world.regions) {
    const cv::Scalar col = r.name == "dead_end" ? cv::Scalar(40, 40, 220)
                           : r.name == "finish" ? cv::Scalar(255, 255, 255)
                           : r.name == "goal"   ? cv::Scalar(0, 215, 255)
                                                : cv::Scalar(255, 200, 80);
    std::vector<cv::Point> pts;
    for (const Vec2& v : r.points) pts.push_back(to_px(v.x, v.y));
    if (r.type == Region::Type::circle && !pts.empty()) {
      cv::circle(img, pts[0], std::max(2, static_cast<int>(r.radius * px_per_m)), col, 2,
                 cv::LINE_AA);
    } else if (!pts.empty()) {
      cv::polylines(img, pts, r.type == Region::Type::polygon, col, 2, cv::LINE_AA);
    }
    if (!pts.empty())
      cv::putText(img, r.name, pts[0] + cv::Point(4, -4), cv::FONT_HERSHEY_SIMPLEX, 0.45, col, 1,
                  cv::LINE_AA);
  }
  // The reference route, dashed, under the driven path.
  for (std::size_t i = 0; i + 1 < world.route.size(); ++i) {
    const Vec2 a = world.route[i], b = world.route[i + 1];
    const double len = std::hypot(b.x - a.x, b.y - a.y);
    for (double s0 = 0; s0 < len; s0 += 1.0) {
      const double s1 = std::min(len, s0 + 0.5);
      cv::line(img, to_px(a.x + (b.x - a.x) * s0 / len, a.y + (b.y - a.y) * s0 / len),
               to_px(a.x + (b.x - a.x) * s1 / len, a.y + (b.y - a.y) * s1 / len),
               cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    }
  }
  if (path.size() >= 2) {
    std::vector<cv::Point> pts;
    for (const Vec2& v : path) pts.push_back(to_px(v.x, v.y));
    cv::polylines(img, pts, false, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
  }
  const cv::Point s = to_px(world.start.x, world.start.y);
  const cv::Point e = to_px(world.start.x + 3.0 * std::cos(world.start.yaw),
                            world.start.y + 3.0 * std::sin(world.start.yaw));
  cv::arrowedLine(img, s, e, cv::Scalar(255, 0, 255), 2, cv::LINE_AA, 0, 0.35);
  cv::putText(img, world.name, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 2,
              cv::LINE_AA);
  return img;
}

}  // namespace nearfar::sim
