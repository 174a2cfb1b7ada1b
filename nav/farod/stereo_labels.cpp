#include "nav/farod/stereo_labels.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

void require(bool ok, const char* name, const std::string& what, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("stereo label params: ") + name + " must be " + what +
                                ", got " + std::to_string(got));
}

bool finite_in(double v, double lo, double hi) {
  return std::isfinite(v) && v >= lo && v <= hi;
}

}  // namespace

void validate(const StereoLabelParams& p) {
  require(finite_in(p.ground_tolerance_m, 0.0, 1e3), "ground_tolerance_m", "finite and >= 0",
          p.ground_tolerance_m);
  // Equal is allowed: ground is |h| <= tolerance, obstacle h > min height; they never overlap.
  require(std::isfinite(p.obstacle_min_height_m) && p.obstacle_min_height_m >= p.ground_tolerance_m,
          "obstacle_min_height_m",
          "finite and >= ground_tolerance_m (" + std::to_string(p.ground_tolerance_m) + ")",
          p.obstacle_min_height_m);
  require(std::isfinite(p.robot_height_m) && p.robot_height_m > p.obstacle_min_height_m,
          "robot_height_m",
          "finite and > obstacle_min_height_m (" + std::to_string(p.obstacle_min_height_m) + ")",
          p.robot_height_m);
  require(std::isfinite(p.max_label_distance_m) && p.max_label_distance_m > 0.0,
          "max_label_distance_m", "finite and > 0", p.max_label_distance_m);
  require(
      std::isfinite(p.depth_band_steps) && p.depth_band_steps > 0.0 && p.depth_band_steps <= 8.0,
      "depth_band_steps", "in (0, 8]", p.depth_band_steps);
  require(std::isfinite(p.blocked_margin) && p.blocked_margin > 0.0 && p.blocked_margin < 1.0,
          "blocked_margin", "in (0, 1)", p.blocked_margin);
  require(p.min_points >= 1, "min_points", ">= 1", p.min_points);
  require(finite_in(p.blocked_fraction, 0.0, 1.0) && p.blocked_fraction < 1.0, "blocked_fraction",
          "in [0, 1)", p.blocked_fraction);
  require(p.obstacle_min_points >= 1, "obstacle_min_points", ">= 1", p.obstacle_min_points);
  require(finite_in(p.obstacle_fraction, 0.0, 1.0) && p.obstacle_fraction > 0.0,
          "obstacle_fraction", "in (0, 1]", p.obstacle_fraction);
  require(
      finite_in(p.ground_max_obstacle_fraction, 0.0, 1.0) && p.ground_max_obstacle_fraction < 1.0,
      "ground_max_obstacle_fraction", "in [0, 1)", p.ground_max_obstacle_fraction);
  require(p.confident_points >= 1, "confident_points", ">= 1", p.confident_points);
}

StereoLabeler::StereoLabeler(const StereoLabelParams& params, const PyramidParams& pyramid,
                             const StereoCalibration& cal)
    : p_(params), pp_(pyramid), fb_(cal.fx * cal.baseline_m) {
  validate(p_);
  // The band widths come from a pyramid of that geometry rather than a copy of its sizing
  // rule, so the counters cannot fall out of step with it. Construction only.
  const DistancePyramid probe(pyramid, cal);
  bands_ = static_cast<int>(probe.bands().size());
  maps_.assign(probe.bands().size(), BandMap{});
  std::size_t windows = 0;
  for (std::size_t k = 0; k < probe.bands().size(); ++k) {
    const int cols = probe.bands()[k].image.cols;
    maps_[k].cols = cols;
    if (cols >= pp_.window_w)
      windows += static_cast<std::size_t>((cols - pp_.window_w) / pp_.window_stride + 1);
  }
  counts_.assign(windows, Counts{});
}

void StereoLabeler::prepare(const DistancePyramid& pyr) {
  const auto& bands = pyr.bands();
  const auto& windows = pyr.windows();
  if (static_cast<int>(bands.size()) != bands_ || windows.size() > counts_.size())
    throw std::invalid_argument(
        "StereoLabeler: the pyramid does not have the geometry given at construction");
  const double rho = std::pow(pyr.params().band_ratio, p_.depth_band_steps);
  for (std::size_t k = 0; k < bands.size(); ++k) {
    const PyramidBand& band = bands[k];
    BandMap& m = maps_[k];
    if (band.image.cols != m.cols)
      throw std::invalid_argument("StereoLabeler: band " + std::to_string(k) +
                                  " is not as wide as at construction");
    m.active = band.valid && band.distance_m <= p_.max_label_distance_m;
    m.first = -1;
    m.count = 0;
    if (!m.active) continue;
    // to_band is a rotation and a scale: three samples give the whole map.
    const cv::Point2d o = pyr.to_band(static_cast<int>(k), 0.0, 0.0);
    const cv::Point2d eu = pyr.to_band(static_cast<int>(k), 1.0, 0.0);
    const cv::Point2d ev = pyr.to_band(static_cast<int>(k), 0.0, 1.0);
    m.bx0 = o.x;
    m.bxu = eu.x - o.x;
    m.bxv = ev.x - o.x;
    m.by0 = o.y;
    m.byu = eu.y - o.y;
    m.byv = ev.y - o.y;
    m.z_lo = band.distance_m / rho;
    m.z_hi = band.distance_m * rho;
    m.z_block = band.distance_m * (1.0 - p_.blocked_margin);
  }
  // The pyramid lists a band's windows together, left to right, window_stride apart.
  for (std::size_t i = 0; i < windows.size(); ++i) {
    BandMap& m = maps_[static_cast<std::size_t>(windows[i].band)];
    if (m.first < 0) m.first = static_cast<std::int32_t>(i);
    ++m.count;
  }
  std::fill(counts_.begin(), counts_.begin() + static_cast<std::ptrdiff_t>(windows.size()),
            Counts{});
}

// The windows of band b whose columns [j stride, j stride + window_w) hold band column bx.
void StereoLabeler::add(const BandMap& b, double bx, std::int32_t Counts::*field) {
  const int col = static_cast<int>(std::floor(bx + 0.5));
  if (col < 0 || col >= b.cols || b.count <= 0) return;
  const int stride = pp_.window_stride;
  const int hi = std::min(col / stride, b.count - 1);
  const int reach = col - pp_.window_w + 1;  // leftmost window start that still covers col
  const int lo = reach <= 0 ? 0 : (reach + stride - 1) / stride;
  for (int j = lo; j <= hi; ++j) ++(counts_[static_cast<std::size_t>(b.first + j)].*field);
}

WindowLabel StereoLabeler::decide(const Counts& c) const {
  WindowLabel w;
  w.ground = c.ground;
  w.obstacle = c.obstacle;
  w.blockers = c.blockers;
  const int n = c.ground + c.obstacle + c.blockers, seen = c.ground + c.obstacle;
  if (n < p_.min_points) return w;
  int deciding = 0;
  if (c.blockers > p_.blocked_fraction * n) {
    w.label = FarOdLabel::kBlocked;
    deciding = c.blockers;
  } else if (c.obstacle >= p_.obstacle_min_points && c.obstacle >= p_.obstacle_fraction * seen) {
    w.label = FarOdLabel::kObstacle;
    deciding = c.obstacle;
  } else if (c.ground >= p_.min_points && c.obstacle <= p_.ground_max_obstacle_fraction * seen) {
    w.label = FarOdLabel::kGround;
    deciding = c.ground;
  } else {
    return w;
  }
  w.labeled = true;
  w.confidence =
      std::min(1.f, static_cast<float>(deciding) / static_cast<float>(p_.confident_points));
  return w;
}

int StereoLabeler::label(const DistancePyramid& pyr, const PointCloud& cloud, double cloud_scale,
                         const GroundPlane& g, std::span<WindowLabel> out) {
  if (!(std::isfinite(cloud_scale) && cloud_scale > 0.0))
    throw std::invalid_argument("StereoLabeler::label: cloud_scale must be finite and > 0, got " +
                                std::to_string(cloud_scale));
  const std::size_t nw = pyr.windows().size();
  if (out.size() < nw)
    throw std::invalid_argument("StereoLabeler::label: out holds " + std::to_string(out.size()) +
                                " labels, the pyramid has " + std::to_string(nw) + " windows");
  prepare(pyr);
  const int row0 = pyr.params().band_rows - pyr.params().window_h;  // twice the top row
  const int top = row0 / 2, bottom = top + pyr.params().window_h;   // window rows [top, bottom)
  // The cloud's disparity is in its own pixels: cloud_scale times smaller.
  const double fb = fb_ / cloud_scale;
  if (g.valid) {
    for (const CloudPoint& pt : cloud) {
      if (!(pt.d > 0.f)) continue;
      const double z = fb / pt.d;
      const double h = g.height_of(pt.x, pt.y, pt.z);
      const bool ground = std::abs(h) <= p_.ground_tolerance_m;
      const bool above = h > p_.obstacle_min_height_m;
      if (!ground && !above) continue;
      const bool obstacle = above && h <= p_.robot_height_m;
      const double u = (pt.u + 0.5) * cloud_scale - 0.5, v = (pt.v + 0.5) * cloud_scale - 0.5;
      for (const BandMap& b : maps_) {
        if (!b.active) continue;
        std::int32_t Counts::*field = nullptr;
        if ((ground || obstacle) && z >= b.z_lo && z <= b.z_hi)
          field = ground ? &Counts::ground : &Counts::obstacle;
        else if (above && z < b.z_block)
          field = &Counts::blockers;
        else
          continue;
        const double by = b.by0 + b.byu * u + b.byv * v;
        const int row = static_cast<int>(std::floor(by + 0.5));
        if (row < top || row >= bottom) continue;
        add(b, b.bx0 + b.bxu * u + b.bxv * v, field);
      }
    }
  }
  int labeled = 0;
  for (std::size_t i = 0; i < nw; ++i) {
    out[i] = decide(counts_[i]);
    labeled += out[i].labeled;
  }
  return labeled;
}

int StereoLabeler::accumulate(const DistancePyramid& pyr, std::span<const WindowLabel> labels,
                              const Pose2& robot_in_world, std::int64_t stamp_ns,
                              LabelQuadTree& tree) const {
  const auto& windows = pyr.windows();
  if (labels.size() < windows.size())
    throw std::invalid_argument("StereoLabeler::accumulate: fewer labels than windows");
  int inserted = 0;
  for (std::size_t i = 0; i < windows.size(); ++i) {
    const WindowLabel& l = labels[i];
    if (!l.labeled || l.label == FarOdLabel::kBlocked) continue;
    const auto foot = pyr.foot_robot(windows[i]);
    if (!foot) continue;
    const Pose2 world = robot_in_world.compose({foot->x(), foot->y(), 0.0});
    inserted += tree.insert(world.x, world.y, l.label, l.confidence, stamp_ns);
  }
  return inserted;
}

int StereoLabeler::lookup(const DistancePyramid& pyr, std::span<const WindowLabel> labels,
                          const Pose2& robot_in_world, std::int64_t now_ns,
                          const LabelQuadTree& tree, std::span<LabelCell> out) const {
  const auto& windows = pyr.windows();
  if (labels.size() < windows.size() || out.size() < windows.size())
    throw std::invalid_argument("StereoLabeler::lookup: labels and out must hold every window");
  int trainable = 0;
  for (std::size_t i = 0; i < windows.size(); ++i) {
    const WindowLabel& l = labels[i];
    LabelCell cell;
    if (l.labeled && l.label == FarOdLabel::kBlocked) {
      cell.blocked = l.confidence;
      cell.decision = LabelDecision::kBlocked;
      cell.confidence = l.confidence;
    } else if (l.blockers == 0 || l.blockers < l.ground + l.obstacle) {
      if (const auto foot = pyr.foot_robot(windows[i])) {
        const Pose2 world = robot_in_world.compose({foot->x(), foot->y(), 0.0});
        cell = tree.query(world.x, world.y, now_ns);
      }
    }
    out[i] = cell;
    FarOdLabel unused;
    trainable += to_label(cell.decision, unused);
  }
  return trainable;
}

}  // namespace nearfar
