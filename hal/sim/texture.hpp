#pragma once
// Procedural, world-anchored textures. Anchored in the world (not the image) so that both
// cameras of the pair see the same surface detail, which is what lets stereo match; band-limited
// to the pixel footprint so that distant ground is smooth rather than aliased into noise that
// would differ between the two views.
#include <cstdint>

#include "hal/sim/vec3.hpp"
#include "hal/sim/world.hpp"

namespace nearfar::sim {

// Smooth value noise in [0, 1).
float value_noise2(float x, float y, std::uint32_t seed);
float value_noise3(float x, float y, float z, std::uint32_t seed);

// Sum of octaves from wavelength `scale` down, halving each time, stopping (with a fade) once
// the wavelength falls below two pixel footprints. Result in [0, 1), mean ~0.5.
float fractal2(float x, float y, float scale, float footprint, std::uint32_t seed);
float fractal3(V3 p, float scale, float footprint, std::uint32_t seed);

// Albedo (linear RGB) of `m` at world point p with normal n; `footprint` is the size of one
// pixel at that point, in metres. `ground` selects the planar (x, y) parameterisation.
V3 material_albedo(const Material& m, V3 p, V3 n, float footprint, bool ground);

}  // namespace nearfar::sim
