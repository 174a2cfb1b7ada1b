# Open ground: a gently rolling grass field with a few trees and a dirt track.
# The world to check stereo, odometry and the drive on before anything gets in the way.
name: field
seed: 4
terrain:
  origin: [-20, -40]
  size: [100, 80]
  resolution: 0.5
  hills:
    - {at: [30, 15], radius: 12, height: 1.2}
    - {at: [45, -20], radius: 10, height: 0.8}
  roughness: {amplitude: 0.08, wavelength: 6}
  material: grass
surfaces:
  - {material: dirt, path: [[0, 0], [20, 0], [40, -5], [60, -5]], width: 2.5}
  - {material: gravel, circle: [0, 0], radius: 2.5}
obstacles:
  - {type: tree, at: [18, 8], trunk_radius: 0.25, height: 7, crown_radius: 2.5}
  - {type: tree, at: [26, -9], trunk_radius: 0.2, height: 6, crown_radius: 2}
  - {type: tree, at: [50, 6], trunk_radius: 0.3, height: 8, crown_radius: 3}
  - {type: bush, at: [12, -4], radius: 0.9, height: 1.2, density: 0.45}
  - {type: box, name: shed, at: [40, 12], size: [4, 3, 2.5], yaw_deg: 20}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [60, -5], radius: 2}
route: [[0, 0], [20, 0], [40, -5], [60, -5]]
