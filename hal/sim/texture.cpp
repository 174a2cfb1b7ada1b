#include "hal/sim/texture.hpp"

#include <algorithm>
#include <cmath>

namespace nearfar::sim {
namespace {

inline std::uint32_t hash(std::uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}
inline std::uint32_t hash2(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  return hash(static_cast<std::uint32_t>(x) * 0x8da6b343u ^
              static_cast<std::uint32_t>(y) * 0xd8163841u ^ seed);
}
inline std::uint32_t hash3(std::int32_t x, std::int32_t y, std::int32_t z, std::uint32_t seed) {
  return hash(static_cast<std::uint32_t>(x) * 0x8da6b343u ^
              static_cast<std::uint32_t>(y) * 0xd8163841u ^
              static_cast<std::uint32_t>(z) * 0xcb1ab31fu ^ seed);
}
inline float unit(std::uint32_t h) {
  return static_cast<float>(h >> 8) * (1.f / 16777216.f);
}
inline float smooth(float t) {
  return t * t * (3.f - 2.f * t);
}
inline float lerp(float a, float b, float t) {
  return a + (b - a) * t;
}

}  // namespace

float value_noise2(float x, float y, std::uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int32_t>(fx), iy = static_cast<std::int32_t>(fy);
  const float tx = smooth(x - fx), ty = smooth(y - fy);
  const float a = unit(hash2(ix, iy, seed)), b = unit(hash2(ix + 1, iy, seed));
  const float c = unit(hash2(ix, iy + 1, seed)), d = unit(hash2(ix + 1, iy + 1, seed));
  return lerp(lerp(a, b, tx), lerp(c, d, tx), ty);
}

float value_noise3(float x, float y, float z, std::uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const auto ix = static_cast<std::int32_t>(fx), iy = static_cast<std::int32_t>(fy),
             iz = static_cast<std::int32_t>(fz);
  const float tx = smooth(x - fx), ty = smooth(y - fy), tz = smooth(z - fz);
  float v[2];
  for (int k = 0; k < 2; ++k) {
    const float a = unit(hash3(ix, iy, iz + k, seed)), b = unit(hash3(ix + 1, iy, iz + k, seed));
    const float c = unit(hash3(ix, iy + 1, iz + k, seed));
    const float d = unit(hash3(ix + 1, iy + 1, iz + k, seed));
    v[k] = lerp(lerp(a, b, tx), lerp(c, d, tx), ty);
  }
  return lerp(v[0], v[1], tz);
}

float fractal2(float x, float y, float scale, float footprint, std::uint32_t seed) {
  float sum = 0.f, norm = 0.f, amp = 1.f, wl = scale;
  for (int o = 0; o < 7; ++o) {
    // Full weight while the octave spans >= 4 pixels, fading to zero at 2 pixels.
    const float w = std::clamp(wl / footprint * 0.5f - 1.f, 0.f, 1.f);
    if (w <= 0.f) break;
    const float inv = 1.f / wl;
    sum += amp * w * (value_noise2(x * inv, y * inv, seed + 101u * o) - 0.5f);
    norm += amp;
    amp *= 0.85f;  // close to 1/f: detail at every scale, so stereo finds texture at any range
    wl *= 0.5f;
  }
  return norm > 0.f ? 0.5f + sum / norm : 0.5f;
}

float fractal3(V3 p, float scale, float footprint, std::uint32_t seed) {
  float sum = 0.f, norm = 0.f, amp = 1.f, wl = scale;
  for (int o = 0; o < 5; ++o) {
    const float w = std::clamp(wl / footprint * 0.5f - 1.f, 0.f, 1.f);
    if (w <= 0.f) break;
    const float inv = 1.f / wl;
    sum += amp * w * (value_noise3(p.x * inv, p.y * inv, p.z * inv, seed + 131u * o) - 0.5f);
    norm += amp;
    amp *= 0.7f;
    wl *= 0.5f;
  }
  return norm > 0.f ? 0.5f + sum / norm : 0.5f;
}

V3 material_albedo(const Material& m, V3 p, V3 /*n*/, float footprint, bool ground) {
  const std::uint32_t seed = static_cast<std::uint32_t>(m.pattern) * 7919u + 17u;
  float v = 0.5f;
  // Large, gentle variation in tone so surfaces are not uniform at a distance either.
  const float patch = ground ? value_noise2(p.x * 0.15f, p.y * 0.15f, seed ^ 0x55u) : 0.5f;
  switch (m.pattern) {
    case Pattern::noise:
      v = ground ? fractal2(p.x, p.y, m.scale_m, footprint, seed)
                 : fractal3(p, m.scale_m, footprint, seed);
      break;
    case Pattern::gravel: {
      // Stones: constant brightness per (domain-warped) cell, plus fine grain inside.
      const float warp = 0.45f * m.scale_m;
      const float wx = p.x + warp * (value_noise2(p.x * 9.f, p.y * 9.f, seed) - 0.5f);
      const float wy = p.y + warp * (value_noise2(p.x * 9.f, p.y * 9.f, seed + 3u) - 0.5f);
      const float inv = 1.f / m.scale_m;
      const float stone = unit(hash2(static_cast<std::int32_t>(std::floor(wx * inv)),
                                     static_cast<std::int32_t>(std::floor(wy * inv)), seed));
      // Patches of differently coloured stone at larger scales, so that gravel keeps texture
      // once single stones are smaller than a pixel.
      const float mottle = fractal2(p.x, p.y, 16.f * m.scale_m, footprint, seed + 9u);
      // Stones average out once they are smaller than a pixel.
      const float w = std::clamp(m.scale_m / footprint * 0.5f - 1.f, 0.f, 1.f);
      v = 0.5f + 0.6f * w * (stone - 0.5f) + 0.8f * (mottle - 0.5f);
      break;
    }
    case Pattern::grain: {
      // Streaks along z: stretch the noise vertically.
      const float u = ground ? p.x : (p.x + p.y);
      v = fractal2(u * 1.0f, p.z * 0.15f, m.scale_m, footprint, seed);
      break;
    }
    case Pattern::leaves: {
      const float f = fractal3(p, m.scale_m, footprint, seed);
      v = 0.5f + 1.6f * (f - 0.5f);
      break;
    }
  }
  const float k = 1.f + 2.f * m.contrast * (v - 0.5f) + 0.25f * m.contrast * (patch - 0.5f);
  const float kk = std::max(k, 0.05f);
  return m.albedo * kk;
}

}  // namespace nearfar::sim
