# A short test course for the whole firmware: 20 m of flat grass to a goal, with a shed and a
# tree across the straight line, so the robot has to see them and steer round. Small, so that
# the sanitised HIL tests drive it in seconds of wall time.
name: yard
seed: 7
terrain:
  origin: [-5, -12]
  size: [35, 24]
  resolution: 0.5
  roughness: {amplitude: 0.03, wavelength: 5}
  material: grass
surfaces:
  - {material: dirt, circle: [0, 0], radius: 1.5}
obstacles:
  - {type: box, name: shed, at: [7, 0.6], size: [1.5, 2.5, 1.8], yaw_deg: 10, material: wood}
  - {type: tree, name: oak, at: [13, -1.2], trunk_radius: 0.3, height: 6, crown_radius: 2}
  - {type: bush, at: [10, 3.5], radius: 0.8, height: 1.1, density: 0.5}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [19, 0], radius: 1.5}
route: [[0, 0], [4, -1.9], [9, -2.1], [11.5, 0.6], [14, 1.3], [17, 0.5], [19, 0]]
