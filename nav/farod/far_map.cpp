#include "nav/farod/far_map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace nearfar {
namespace {

// const char* rather than std::string: validate() runs on every call of the per-frame
// functions, and a temporary string longer than the small-string buffer would allocate.
void require(bool ok, const char* name, const char* rule, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("far map params: ") + name + " must be " + rule +
                                ", got " + std::to_string(got));
}

// The vehicle map's binning, from its public geometry (VehicleMap keeps its own private).
struct Bins {
  int na, nr;
  double half_fov, astep, rstep;
};
Bins bins_of(const VehicleMap& m) {
  const double fov = deg2rad(m.params().fov_deg);
  return {m.angles(), m.ranges(), 0.5 * fov, fov / m.angles(), m.params().range_step_m};
}

bool same_geometry(const VehicleMap& a, const VehicleMap& b) {
  const VehicleMapParams &p = a.params(), &q = b.params();
  return a.angles() == b.angles() && a.ranges() == b.ranges() && p.fov_deg == q.fov_deg &&
         p.range_m == q.range_m && p.angle_step_deg == q.angle_step_deg &&
         p.range_step_m == q.range_step_m;
}

int floor_int(double v) {
  return static_cast<int>(std::floor(v));
}

// The first range bin whose centre is at or beyond range_m.
int first_bin_from(double range_m, double rstep) {
  return std::max(0, static_cast<int>(std::ceil(range_m / rstep - 0.5)));
}

}  // namespace

void validate(const FarMapParams& p) {
  require(p.min_range_m >= 0.0 && std::isfinite(p.min_range_m), "min_range_m", ">= 0 and finite",
          p.min_range_m);
  require(p.max_range_m > p.min_range_m && std::isfinite(p.max_range_m), "max_range_m",
          "> min_range_m and finite", p.max_range_m);
  require(p.max_age_s > 0.0, "max_age_s", "> 0 (+inf: never dropped)", p.max_age_s);
  require(p.footprint_scale > 0.0 && p.footprint_scale <= 4.0, "footprint_scale", "in (0, 4]",
          p.footprint_scale);
  require(p.max_confidence > 0.f && p.max_confidence <= 1.f, "max_confidence", "in (0, 1]",
          p.max_confidence);
}

FarEvidence far_evidence(const FarOdProbs& probs, const FarMapParams& p) {
  const float g = probs[index_of(FarOdLabel::kGround)];
  const float o = probs[index_of(FarOdLabel::kObstacle)];
  const float b = probs[index_of(FarOdLabel::kBlocked)];
  if (!(std::isfinite(g) && std::isfinite(o) && std::isfinite(b) && g >= 0.f && o >= 0.f &&
        b >= 0.f))
    return {};
  const float sum = g + o + b, go = g + o;
  if (!(go > 0.f) || !std::isfinite(sum)) return {};
  // (1 - b / sum) * |g - o| / (g + o) simplifies to |g - o| / sum.
  return {o / go, p.max_confidence * std::fabs(g - o) / sum};
}

void project_far_od(const DistancePyramid& pyr, std::span<const FarOdProbs> probs,
                    const FarMapParams& p, std::int64_t stamp_ns, const Pose2& pose,
                    VehicleMap& out) {
  validate(p);
  const std::vector<PyramidWindow>& windows = pyr.windows();
  if (probs.size() != windows.size())
    throw std::invalid_argument("project_far_od: " + std::to_string(probs.size()) +
                                " probabilities for " + std::to_string(windows.size()) +
                                " windows");
  out.clear();
  out.stamp_ns = stamp_ns;
  out.pose = pose;
  const Bins g = bins_of(out);
  const int r_min = first_bin_from(p.min_range_m, g.rstep);
  const int r_max = std::min(g.nr - 1, floor_int(p.max_range_m / g.rstep - 0.5));
  if (r_min > r_max) return;
  const PyramidParams& pp = pyr.params();
  // A band pixel is band_height_m / band_rows metres at every band (pyramid.hpp), so a
  // window stride covers the same width of ground at every distance.
  const double half_width =
      0.5 * p.footprint_scale * pp.window_stride * pp.band_height_m / pp.band_rows;
  // Bands are a factor band_ratio apart in depth; horizontal range is nearly proportional to
  // depth at these distances (the camera's height is small against 5 m).
  const double depth_factor = std::pow(pp.band_ratio, 0.5 * p.footprint_scale);
  for (std::size_t i = 0; i < windows.size(); ++i) {
    const FarEvidence ev = far_evidence(probs[i], p);
    if (!(ev.confidence > 0.f)) continue;
    const auto foot = pyr.foot_robot(windows[i]);
    if (!foot) continue;
    const double x = foot->x(), y = foot->y();
    const double range = std::hypot(x, y);
    // Footprints reaching into the range count, not only feet inside it: a band is an arc of
    // constant depth, so at the sides its feet lie farther than ahead, and a feet-only rule
    // would leave the map's ends up to a band step short there.
    if (!(range * depth_factor >= p.min_range_m && range / depth_factor <= p.max_range_m)) continue;
    const double bearing = std::atan2(y, x), half_angle = std::atan2(half_width, range);
    // Every cell the footprint touches (not only those whose centre it holds): neighbouring
    // footprints then meet without a ring of missed cells where range and depth disagree.
    const int a0 = std::max(0, floor_int((bearing - half_angle + g.half_fov) / g.astep));
    const int a1 = std::min(g.na - 1, floor_int((bearing + half_angle + g.half_fov) / g.astep));
    const int r0 = std::max(r_min, floor_int(range / depth_factor / g.rstep));
    const int r1 = std::min(r_max, floor_int(range * depth_factor / g.rstep));
    for (int a = a0; a <= a1; ++a)
      for (int r = r0; r <= r1; ++r) out.write(a, r, ev.cost, ev.confidence);
  }
}

void move_map(const VehicleMap& older, const Pose2& now_pose, VehicleMap& out) {
  if (&older == &out) throw std::invalid_argument("move_map: out must not be the older map");
  out.clear();
  out.stamp_ns = older.stamp_ns;
  out.pose = now_pose;
  // The robot now, in the older map's frame: a point v of out's frame lies at rel ∘ v there.
  const Pose2 rel = older.pose.relative(now_pose);
  const double reach = older.params().range_m + std::hypot(rel.x, rel.y);
  for (int a = 0; a < out.angles(); ++a) {
    const double heading = out.angle_of(a) + rel.yaw;
    const double ux = std::cos(heading), uy = std::sin(heading);
    for (int r = 0; r < out.ranges(); ++r) {
      const double range = out.range_of(r);
      if (range > reach) break;  // beyond every cell of older, wherever it was
      int ao = 0, ro = 0;
      if (!older.cell_of(rel.x + range * ux, rel.y + range * uy, ao, ro)) continue;
      const float c = older.confidence(ao, ro);
      if (c > 0.f) out.write(a, r, older.cost(ao, ro), c);
    }
  }
}

MergeStats merge_near_far(const VehicleMap& near, const VehicleMap& far_moved, std::int64_t now_ns,
                          const FarMapParams& p, VehicleMap& out) {
  validate(p);
  if (&out == &near || &out == &far_moved)
    throw std::invalid_argument("merge_near_far: out must be a third map");
  if (!same_geometry(near, far_moved) || !same_geometry(near, out))
    throw std::invalid_argument("merge_near_far: near, far and out maps differ in geometry");
  MergeStats st;
  const std::int64_t age_ns = now_ns - far_moved.stamp_ns;
  st.far_age_ms = static_cast<double>(age_ns) * 1e-6;
  st.dropped = static_cast<double>(age_ns) * 1e-9 > p.max_age_s;
  if (!st.dropped) {
    const Pose2 d = near.pose.relative(far_moved.pose);
    if (std::fabs(d.x) > 1e-6 || std::fabs(d.y) > 1e-6 || std::fabs(d.yaw) > 1e-9)
      throw std::invalid_argument(
          "merge_near_far: far_moved.pose must be near.pose (move_map the far map to it)");
  }
  out.clear();
  out.stamp_ns = near.stamp_ns;
  out.pose = near.pose;
  const int split = first_bin_from(p.min_range_m, near.params().range_step_m);
  const int far_from = st.dropped ? near.ranges() : split;
  for (int a = 0; a < near.angles(); ++a) {
    for (int r = 0; r < near.ranges(); ++r) {
      const float nc = near.confidence(a, r);
      const float fc = r >= far_from ? far_moved.confidence(a, r) : 0.f;
      bool take_near = nc > 0.f;
      if (nc > 0.f && fc > 0.f) {
        ++st.cells_contested;
        const float ncost = near.cost(a, r), fcost = far_moved.cost(a, r);
        take_near = ncost > fcost || (ncost == fcost && nc >= fc);
      }
      if (take_near) {
        out.write(a, r, near.cost(a, r), nc);
        ++st.cells_from_near;
      } else if (fc > 0.f) {
        out.write(a, r, far_moved.cost(a, r), fc);
        ++st.cells_from_far;
      }
    }
  }
  return st;
}

}  // namespace nearfar
