#pragma once
// The stereo point cloud, in the robot frame (REP-103: x forward, y left, z up, origin on the
// ground under the axle centre), with the image coordinates each point came from so that
// disparity-space stages (ground plane in [u, v, d], FAR-OD footlines) can use the same points.
// Capacity is fixed at construction: filling it on the real-time path never allocates.
#include <cstddef>
#include <vector>

namespace nearfar {

struct CloudPoint {
  float x = 0.f, y = 0.f, z = 0.f;  // robot frame, metres
  float u = 0.f, v = 0.f;           // left-image column and row (pixels)
  float d = 0.f;                    // disparity (pixels, > 0)
};

class PointCloud {
 public:
  PointCloud() = default;
  explicit PointCloud(std::size_t capacity) { points_.reserve(capacity); }
  void reserve(std::size_t capacity) { points_.reserve(capacity); }
  void clear() { points_.clear(); }
  // False (and nothing stored) when full: callers size the cloud for a whole image.
  bool push(const CloudPoint& p) {
    if (points_.size() == points_.capacity()) return false;
    points_.push_back(p);
    return true;
  }
  std::size_t size() const { return points_.size(); }
  std::size_t capacity() const { return points_.capacity(); }
  bool empty() const { return points_.empty(); }
  const CloudPoint& operator[](std::size_t i) const { return points_[i]; }
  const CloudPoint* begin() const { return points_.data(); }
  const CloudPoint* end() const { return points_.data() + points_.size(); }

 private:
  std::vector<CloudPoint> points_;
};

}  // namespace nearfar
