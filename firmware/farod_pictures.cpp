#include "firmware/farod_pictures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace nearfar::firmware {
namespace {

// Ground, obstacle, blocked: the colours the labels and the map share (BGR).
const cv::Scalar kClassColour[kFarOdClasses] = {{0, 200, 0}, {0, 0, 255}, {255, 80, 0}};

void caption(cv::Mat& img, const char* text, int x, int y) {
  cv::putText(img, text, {x, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {255, 255, 255}, 1, cv::LINE_AA);
}

// Top-down: the robot at the bottom centre looking up, max_m to the top edge, the same scale
// across. Unknown cells grey; known ones from green (cost 0) to red (cost 1), faded towards
// grey by their confidence, so that a weak guess does not look like a measurement.
cv::Mat map_panel(const VehicleMap& m, cv::Size size, double max_m) {
  cv::Mat out(size, CV_8UC3, cv::Scalar(90, 90, 90));
  const double px_m = max_m / size.height;
  for (int row = 0; row < size.height; ++row) {
    auto* p = out.ptr<cv::Vec3b>(row);
    const double x = (size.height - row - 0.5) * px_m;
    for (int col = 0; col < size.width; ++col) {
      const double y = (size.width / 2.0 - col - 0.5) * px_m;
      int a = 0, r = 0;
      if (!m.cell_of(x, y, a, r)) {
        p[col] = {40, 40, 40};
        continue;
      }
      const float conf = m.confidence(a, r);
      if (!(conf > 0.f)) continue;
      const float c = m.cost(a, r);
      const cv::Vec3f known(0.f, 220.f * (1.f - c), 255.f * c);
      const cv::Vec3f grey(90.f, 90.f, 90.f);
      const cv::Vec3f v = grey + (known - grey) * std::min(1.f, conf);
      p[col] = {cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]),
                cv::saturate_cast<uchar>(v[2])};
    }
  }
  // Range rings every 5 m: FAST-OD's reach is the first.
  const cv::Point robot(size.width / 2, size.height - 1);
  for (int k = 5; k <= static_cast<int>(max_m); k += 5)
    cv::circle(out, robot, static_cast<int>(k / px_m),
               k == 5 ? cv::Scalar(255, 255, 255) : cv::Scalar(160, 160, 160), 1, cv::LINE_AA);
  cv::circle(out, robot, 3, {255, 255, 0}, cv::FILLED);
  return out;
}

}  // namespace

cv::Mat farod_figure(const FarodSnapshot& s) {
  const int w = s.left.cols, h = s.left.rows, top = 18;
  cv::Mat out(h + top, 3 * w, CV_8UC3, cv::Scalar(0, 0, 0));
  s.left.copyTo(out(cv::Rect(0, top, w, h)));
  cv::Mat labels = out(cv::Rect(w, top, w, h));
  s.left.copyTo(labels);
  cv::Mat overlay = labels.clone();
  // Each labelled window as the piece of footline under it, thick enough to read at 320 px;
  // held-out windows drawn thinner (they are what the error rate is measured on).
  for (std::size_t i = 0; i < s.count; ++i) {
    const FarodSnapshot::Window& win = s.windows[i];
    if (win.stereo < 0) continue;
    const int thick = win.role == static_cast<std::uint8_t>(FarOdWindowRole::kHeldOut) ? 1 : 3;
    cv::line(overlay, {static_cast<int>(win.u_begin), static_cast<int>(win.v)},
             {static_cast<int>(win.u_end), static_cast<int>(win.v)}, kClassColour[win.stereo],
             thick);
  }
  cv::addWeighted(overlay, 0.7, labels, 0.3, 0.0, labels);
  map_panel(s.map, {w, h}, 35.0).copyTo(out(cv::Rect(2 * w, top, w, h)));
  char text[96];
  std::snprintf(text, sizeof text, "input (FAR-OD frame %llu)",
                static_cast<unsigned long long>(s.frame));
  caption(out, text, 4, 13);
  caption(out, "stereo labels: ground obstacle blocked", w + 4, 13);
  if (std::isfinite(s.error_rate))
    std::snprintf(text, sizeof text, "long-range map 5-35 m, error %.0f%%", 100.0 * s.error_rate);
  else
    std::snprintf(text, sizeof text, "long-range map 5-35 m");
  caption(out, text, 2 * w + 4, 13);
  return out;
}

cv::Mat farod_error_plot(std::span<const std::vector<double>> runs, int max_frames) {
  const int width = 640, height = 360, left = 50, right = 15, top = 25, bottom = 40;
  cv::Mat out(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  std::size_t frames = 2;
  for (const auto& r : runs) frames = std::max(frames, r.size());
  if (max_frames > 0) frames = std::min(frames, static_cast<std::size_t>(std::max(2, max_frames)));
  // The paper's plot tops out at 40%: half is enough unless a run errs more.
  double y_max = 0.5;
  for (const auto& r : runs)
    for (const double e : r)
      if (std::isfinite(e) && e > y_max) y_max = 1.0;
  const int pw = width - left - right, ph = height - top - bottom;
  auto at = [&](double frame, double err) {
    const double e = std::clamp(err, 0.0, y_max);
    return cv::Point(left + static_cast<int>(pw * frame / static_cast<double>(frames - 1)),
                     top + static_cast<int>(ph * (1.0 - e / y_max)));
  };
  char text[64];
  for (int k = 0; k <= 5; ++k) {
    const double e = y_max * k / 5.0;
    cv::line(out, at(0, e), at(static_cast<double>(frames - 1), e), {220, 220, 220});
    std::snprintf(text, sizeof text, "%.0f%%", 100 * e);
    cv::putText(out, text, at(0, e) + cv::Point(-42, 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0},
                1, cv::LINE_AA);
  }
  cv::rectangle(out, at(0, y_max), at(static_cast<double>(frames - 1), 0), {0, 0, 0});
  const cv::Scalar colours[] = {
      {200, 0, 0}, {0, 140, 0}, {0, 0, 220}, {0, 160, 220}, {160, 0, 160}};
  // A frame without held-out windows breaks the curve: there is nothing to join across.
  for (std::size_t r = 0; r < runs.size(); ++r) {
    std::vector<cv::Point> line;
    auto flush = [&] {
      if (line.size() >= 2)
        cv::polylines(out, line, false, colours[r % 5], 1, cv::LINE_AA);
      else if (line.size() == 1)
        cv::circle(out, line[0], 2, colours[r % 5], cv::FILLED);
      line.clear();
    };
    for (std::size_t f = 0; f < runs[r].size() && f < frames; ++f) {
      if (!std::isfinite(runs[r][f])) {
        flush();
        continue;
      }
      line.push_back(at(static_cast<double>(f), runs[r][f]));
    }
    flush();
  }
  cv::putText(out, "FAR-OD held-out error rate per frame", {left, 17}, cv::FONT_HERSHEY_SIMPLEX,
              0.5, {0, 0, 0}, 1, cv::LINE_AA);
  std::snprintf(text, sizeof text, "frame (0 .. %zu)", frames - 1);
  cv::putText(out, text, {left + pw / 2 - 50, height - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              {0, 0, 0}, 1, cv::LINE_AA);
  return out;
}

}  // namespace nearfar::firmware
