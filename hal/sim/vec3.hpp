#pragma once
// A float 3-vector for the simulator's inner loops (ray casting runs ~10^6 times per frame,
// where a plain aggregate is easier on the optimiser and on Debug builds than Eigen).
#include <cmath>

namespace nearfar::sim {

struct V3 {
  float x = 0.f, y = 0.f, z = 0.f;
};
inline V3 operator+(V3 a, V3 b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
inline V3 operator-(V3 a, V3 b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
inline V3 operator*(V3 a, float s) {
  return {a.x * s, a.y * s, a.z * s};
}
inline V3 operator*(float s, V3 a) {
  return a * s;
}
inline float dot(V3 a, V3 b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
inline V3 cross(V3 a, V3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float norm(V3 a) {
  return std::sqrt(dot(a, a));
}
inline V3 normalized(V3 a) {
  const float n = norm(a);
  return n > 0.f ? a * (1.f / n) : a;
}

}  // namespace nearfar::sim
