#pragma once
// Small worlds built in code for the simulator's tests.
#include <string>

#include "hal/sim/world.hpp"

namespace nearfar::sim::worlds_for_tests {

// A flat textured field 60 x 40 m with a box and a tree ahead, start at the origin facing +x.
inline World textured_field() {
  return parse_world(R"(
name: test_field
seed: 3
terrain: {origin: [-10, -20], size: [60, 40], resolution: 0.5, material: grass,
          roughness: {amplitude: 0.03, wavelength: 4}}
surfaces:
  - {material: gravel, path: [[0, 0], [40, 0]], width: 3}
obstacles:
  - {type: box, at: [8, 2.5], size: [2, 1.5, 1.5], material: concrete}
  - {type: tree, at: [12, -3], trunk_radius: 0.3, height: 6, crown_radius: 2}
  - {type: bush, at: [6, -2.5], radius: 0.8, height: 1.2, density: 0.4}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [40, 0], radius: 2}
route: [[0, 0], [40, 0]]
)",
                     "test_field.yaml");
}

}  // namespace nearfar::sim::worlds_for_tests
