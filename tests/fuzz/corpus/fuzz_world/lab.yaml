# The lab scenes of Kumar et al., "Sensor fusion of laser & stereo vision camera for depth
# estimation and obstacle avoidance" (Figs. 3, 7-10): a flat concrete room (20 x 14 m inside
# 2.5 m walls) with three obstacles that each defeat one sensor:
#   - a TABLE right on the line from the start to the goal, 3.5 m ahead, its 1.6 m side across
#     the line: the laser (0.3 m up) sees only four 6 cm legs with a 1.48 m gap between the
#     pairs, wide enough for the 0.7 m robot, so a laser-only robot drives in and hits the top
#     (0.71-0.75 m up; the robot is 1.0 m tall with 0.08 m ground clearance). Stereo sees the top.
#   - a BOX (0.6 x 0.6 x 0.8) 5.8 m ahead, 1.1 m right of the line, just right of the table:
#     its near face is 5.05 m from the laser at the start, beyond the 4 m range (Fig. 7); the
#     camera sees it from the start.
#   - a LOW OBJECT (0.3 x 0.3 x 0.35, the paper's helmet) 1.5 m ahead and 1.2 m to the right:
#     45 deg off the camera axis at the start, outside the 66 deg field of view, but in the
#     laser's 240 deg plane (its top is above the 0.3 m beam) (Figs. 7, 8).
# The goal is 9 m ahead, beyond the table and the box. `route` swings left round the table
# (1.35 m from its edge; pure pursuit cuts in to 1.0 m, still >= 0.65 m beside the robot's
# side) and comes back to the line after the box; the low object stays >= 1.35 m away, the box
# >= 1.8 m.
name: lab
seed: 3
terrain:
  origin: [-4, -8]
  size: [22, 16]           # x -4..18, y -8..8: the room with a margin outside its walls
  resolution: 0.5
  roughness: {amplitude: 0}   # a level floor: no noise, no hills
  material: concrete
materials:
  plaster: {albedo: [0.72, 0.70, 0.66], contrast: 0.12, scale: 0.6}
  cardboard: {albedo: [0.55, 0.42, 0.27], contrast: 0.25, scale: 0.2}
  plastic: {albedo: [0.65, 0.12, 0.08], contrast: 0.08, scale: 0.3}
  linoleum: {albedo: [0.38, 0.40, 0.42], contrast: 0.3, scale: 0.15}
surfaces:
  # A darker floor strip along the middle of the room: texture for stereo near the robot.
  - {material: linoleum, polygon: [[-2.8, -2.5], [16.8, -2.5], [16.8, 2.5], [-2.8, 2.5]]}
obstacles:
  - type: wall
    name: walls
    path: [[-3, -7], [17, -7], [17, 7], [-3, 7], [-3, -7]]
    thickness: 0.2
    height: 2.5
    material: plaster
  # The table that the laser sees only as legs (yaw 90: the 1.6 m length runs along y).
  - {type: table, name: table, at: [3.5, 0], size: [1.6, 0.9, 0.75], yaw_deg: 90, top: 0.04,
     leg: 0.06}
  # The box beyond the laser's range.
  - {type: box, name: far_box, at: [5.8, -1.1], size: [0.6, 0.6, 0.8], material: cardboard}
  # The low object outside the camera's view, seen by the laser only.
  - {type: box, name: low_object, at: [1.5, -1.2], size: [0.3, 0.3, 0.35], material: plastic}
  # Lab furniture along the walls (scenery; all >= 4 m from the route).
  - {type: table, name: bench, at: [6, 6.1], size: [2.0, 0.8, 0.9], leg: 0.05}
  - {type: box, name: cabinet, at: [10.5, 6.55], size: [1.2, 0.5, 1.9], material: wood}
  - {type: box, name: shelf, at: [12.5, -6.6], size: [2.5, 0.4, 1.8], material: wood}
  - {type: box, name: crate, at: [14.5, 3.5], size: [0.8, 0.8, 0.6], material: cardboard}
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [9, 0], radius: 1.0}
lighting:                  # indoors: soft, mostly ambient light; a pale "ceiling" sky
  sun_azimuth_deg: 135
  sun_elevation_deg: 70
  sun: 0.35
  ambient: 0.65
  sky_horizon: [0.78, 0.78, 0.76]
  sky_zenith: [0.7, 0.7, 0.7]
# Round the left of the table (0.7 m steps), then back to the line behind the box.
route: [[0, 0], [0.7, 0.2], [1.2, 0.7], [1.7, 1.2], [2.1, 1.8], [2.7, 2.3], [3.3, 2.6], [4, 2.6],
        [4.7, 2.5], [5.3, 2.1], [6, 1.7], [6.6, 1.3], [7.2, 0.9], [7.8, 0.5], [8.4, 0.2], [9, 0]]
