#include "nav/map/map_export.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace nearfar {
namespace {

const cv::Vec3f kUnknown(128, 128, 128);  // BGR

// Free (light, a hint of green) -> yellow -> red -> dark obstacle.
cv::Vec3f ramp(float cost) {
  static const cv::Vec3f stops[] = {{225, 245, 235}, {90, 220, 250}, {40, 40, 220}, {20, 10, 40}};
  const float t = std::clamp(cost, 0.f, 1.f) * 3.f;
  const int k = std::min(2, static_cast<int>(t));
  const float f = t - k;
  return stops[k] * (1.f - f) + stops[k + 1] * f;
}

std::string base_name(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

}  // namespace

void write_map_png(const GlobalMap& map, const std::vector<Vec2>& path, const std::string& file,
                   const MapPngOptions& options) {
  const int k = options.pixels_per_cell;
  if (k < 1 || k > 16)
    throw std::invalid_argument("write_map_png '" + file + "': pixels_per_cell must be 1..16");
  const int w = map.width(), h = map.height();
  cv::Mat cells(h, w, CV_8UC3);
  for (int iy = 0; iy < h; ++iy) {
    cv::Vec3b* row = cells.ptr<cv::Vec3b>(h - 1 - iy);
    for (int ix = 0; ix < w; ++ix) {
      float cost = 0.f, conf = 0.f;
      cv::Vec3f c = kUnknown;
      if (map.shown(ix, iy, cost, conf)) {
        // Low-confidence evidence is drawn faded towards unknown grey.
        const float f = 0.35f + 0.65f * std::min(conf, 1.f);
        c = kUnknown * (1.f - f) + ramp(cost) * f;
      }
      row[ix] = cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]),
                          cv::saturate_cast<uchar>(c[2]));
    }
  }
  cv::Mat img;
  cv::resize(cells, img, cv::Size(w * k, h * k), 0, 0, cv::INTER_NEAREST);

  const double res = map.resolution(), ox = map.params().origin_x, oy = map.params().origin_y;
  const auto pixel = [&](const Vec2& p) {
    return cv::Point(static_cast<int>(std::lround((p.x - ox) / res * k)),
                     static_cast<int>(std::lround(h * k - (p.y - oy) / res * k)));
  };
  if (path.size() >= 2) {
    std::vector<cv::Point> pts;
    pts.reserve(path.size());
    for (const Vec2& p : path) pts.push_back(pixel(p));
    cv::polylines(img, pts, false, cv::Scalar(0, 0, 0), std::max(1, k / 2 + 1), cv::LINE_AA);
  }
  const int radius = std::max(3, 3 * k);
  if (options.start) cv::circle(img, pixel(*options.start), radius, cv::Scalar(0, 160, 0), -1);
  if (options.goal)
    cv::circle(img, pixel(*options.goal), radius, cv::Scalar(200, 60, 0), std::max(1, k));

  bool ok = false;
  try {
    ok = cv::imwrite(file, img);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("write_map_png: cannot write '" + file + "': " + e.what());
  }
  if (!ok) throw std::runtime_error("write_map_png: cannot write '" + file + "'");
}

void write_ros_map(const GlobalMap& map, const std::string& base_path,
                   const RosMapOptions& options) {
  const double occ = options.occupied_thresh, fr = options.free_thresh;
  if (!(fr >= 0 && fr < occ && occ <= 1))
    throw std::invalid_argument("write_ros_map '" + base_path +
                                "': need 0 <= free_thresh < occupied_thresh <= 1");
  const std::string pgm = base_path + ".pgm", yaml = base_path + ".yaml";
  const int w = map.width(), h = map.height();
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(w) * h);
  for (int iy = 0; iy < h; ++iy) {
    std::uint8_t* row = pixels.data() + static_cast<std::size_t>(h - 1 - iy) * w;
    for (int ix = 0; ix < w; ++ix) {
      float cost = 0.f, conf = 0.f;
      std::uint8_t v = 205;
      if (map.shown(ix, iy, cost, conf)) {
        if (cost >= occ)
          v = 0;
        else if (cost <= fr)
          v = 254;
        else
          v = static_cast<std::uint8_t>(std::lround(255.0 * (1.0 - cost)));
      }
      row[ix] = v;
    }
  }
  {
    std::ofstream out(pgm, std::ios::binary);
    if (!out) throw std::runtime_error("write_ros_map: cannot open '" + pgm + "' for writing");
    out << "P5\n# nearfar global map, resolution " << map.resolution() << " m\n"
        << w << " " << h << "\n255\n";
    out.write(reinterpret_cast<const char*>(pixels.data()),
              static_cast<std::streamsize>(pixels.size()));
    if (!out) throw std::runtime_error("write_ros_map: error writing '" + pgm + "'");
  }
  std::ofstream out(yaml);
  if (!out) throw std::runtime_error("write_ros_map: cannot open '" + yaml + "' for writing");
  out.precision(10);
  out << "image: " << base_name(pgm) << "\n"
      << "resolution: " << map.resolution() << "\n"
      << "origin: [" << map.params().origin_x << ", " << map.params().origin_y << ", 0.0]\n"
      << "negate: 0\n"
      << "occupied_thresh: " << occ << "\n"
      << "free_thresh: " << fr << "\n"
      << "mode: trinary\n";
  if (!out) throw std::runtime_error("write_ros_map: error writing '" + yaml + "'");
}

}  // namespace nearfar
