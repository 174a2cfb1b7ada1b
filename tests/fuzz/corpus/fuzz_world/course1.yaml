# Course 1 of Hadsell et al., "A multi-range vision strategy for autonomous offroad navigation"
# (sec. 7, Figs. 4-7): a Y-shaped path with a dead end. The robot starts on a dirt track facing
# a goal 100 m away. After ~14 m the track forks:
#   - LEFT: the dirt track carries on almost straight (+6 deg), the way the straight line to the
#     goal points, but 24 m past the fork it ends at the west face of a large building (25 x 15
#     x 8 m) that fills the line of sight. Dense scrub and trees close both of its sides for the
#     last 15 m, so the only way out is back to the fork (region `dead_end`).
#   - RIGHT: a narrow (2.5 m) gravel road bends right (to y ~ -10.5) around the building and its
#     woods, then curves back towards the goal. The runs end at the `finish` line across it,
#     30 m along the route from the start (16 m past the fork): the paper's trained runs
#     covered 23.4 m, FAST-OD-only runs 42.8 m including a trip into the dead end and back.
# A wooded wedge (trees + scrub) separates the branches from the fork to the building. The other
# borders are grass with rows of trees and scrub patches, so the robot can leave the path there.
# `route` is the gravel road's centre line to 4 m past the finish: every collidable obstacle
# edge is >= 2.2 m from it (rows: centre offset minus radius minus jitter * sqrt 2).
name: course1
seed: 11
terrain:
  origin: [-15, -40]
  size: [125, 75]          # x -15..110, y -40..35: goal at x=100 with margin
  resolution: 0.5
  # Gentle rises, mostly off the road, kept <= ~1.2 m: ground higher than the camera (1 m)
  # makes the renderer march near-horizontal rays over the whole grid (2.5 m hills: +45 % time).
  hills:
    - {at: [30, -24], radius: 10, height: 1.0}    # south of the right bend
    - {at: [58, 20], radius: 14, height: 1.2}    # behind (north of) the building
    - {at: [85, -20], radius: 12, height: 1.0}
    - {at: [8, 14], radius: 8, height: 0.7}
    - {at: [70, -3], radius: 10, height: 0.6}    # the road climbs a little towards the goal
  roughness: {amplitude: 0.06, wavelength: 5}
  material: grass
surfaces:
  # The gravel road from the start to the goal (painted first: the dirt track covers the
  # common trunk and the fork, so gravel shows only where the right branch leaves it).
  - material: gravel
    width: 2.5
    path: [[0, 0], [4.5, 0], [9.1, 0], [13.8, -0.3], [18.1, -2.2], [21.9, -4.7], [25.8, -7.3],
           [29.9, -9.1], [34.5, -10.1], [39, -10.5], [43.6, -10.6], [48.3, -10.5], [53, -10.1],
           [57.6, -9.3], [62.2, -8.4], [66.8, -7.3], [71.3, -6], [75.8, -4.9], [80.2, -3.7],
           [84.6, -2.6], [89, -1.6], [93.6, -0.9], [98.1, -0.3], [100, 0]]
  # The dirt trunk, continuing as the left branch into the dead end.
  - {material: dirt, path: [[-3, 0], [8, 0], [13.5, 0]], width: 3.5}
  - material: dirt
    width: 3.2
    path: [[8, 0], [11.1, 0.1], [14.2, 0.3], [17.4, 0.8], [20.5, 1.4], [23.5, 1.8], [26.5, 2.3],
           [29.5, 2.6], [32.5, 2.9], [35.6, 3.1], [38, 3.2]]
  - {material: gravel, circle: [0, 0], radius: 2.5}                # the start pad
  - {material: concrete, polygon: [[34, -0.5], [37.7, -0.5], [37.7, 6.5], [34, 6.5]]}  # apron
obstacles:
  # The building that blocks the left branch; its west face (x = 37.6) closes the dirt track.
  - {type: building, name: building, at: [50.1, 4], size: [25, 15, 8], material: concrete}
  # --- the dead end: both sides of the last ~15 m of the left branch are closed ---
  # South side: dense scrub (overlapping bushes) from the wedge's tip to the building corner.
  - type: scrub
    name: dead_end_scrub_s
    path: [[22.4, -1.4], [25.5, -0.9], [28.6, -0.5], [31.9, -0.1], [35, 0.1], [37.4, 0.2]]
    spacing: 1.2
    jitter: 0.2
    radius: 0.8
    height: 1.4
    density: 0.55
  # North side: the same, with a row of trees behind it (which also lines the trunk).
  - type: scrub
    name: dead_end_scrub_n
    path: [[17.4, 3.9], [20.5, 4.4], [23.6, 4.9], [26.6, 5.3], [29.7, 5.7], [32.9, 5.9],
           [37.4, 6.2]]
    spacing: 1.2
    jitter: 0.2
    radius: 0.8
    height: 1.4
    density: 0.55
  - type: tree_row
    name: north_edge
    path: [[-4, 5.5], [6, 5.3], [14, 5.6], [20, 7.0], [26, 7.9], [32, 8.6], [37, 9.0]]
    spacing: 5.5
    jitter: 0.5
    trunk_radius: 0.25
    height: 7
    crown_radius: 2.3
    crown_height: 3.5
  # --- the wooded wedge between the branches (fork to building) ---
  - type: tree_row
    name: wedge_trees
    path: [[24.5, -3.2], [29, -4.0], [34, -4.6], [37, -5.6], [46, -6.5], [54, -6.3], [62, -5.2]]
    spacing: 5.5
    jitter: 0.4
    trunk_radius: 0.3
    height: 8
    crown_radius: 2.6
    crown_height: 4
  - type: scrub                       # the wedge's edge along the road: thinner, with gaps
    name: wedge_scrub
    path: [[26, -3.6], [28, -4.8], [30.9, -6.1], [34, -6.8], [37.1, -7.2], [40.3, -7.4]]
    spacing: 1.6
    jitter: 0.3
    radius: 0.7
    height: 1.2
    density: 0.45
  - {type: bush, at: [31, -2.2], radius: 1.0, height: 1.5, density: 0.5}   # wedge fill
  - {type: bush, at: [27, -1.9], radius: 0.9, height: 1.3, density: 0.5}
  # --- south / west side of the road: a loose row of trees and two scrub patches ---
  - type: tree_row
    name: south_edge
    path: [[-4, -5], [8.5, -4.8], [12.5, -5], [16.1, -6.6], [19.5, -8.9], [22.9, -11.1],
           [26.7, -13.1], [30.8, -14.3], [34.9, -15], [39.1, -15.4], [47.2, -15.3],
           [55.4, -14.6], [63.5, -13], [71.6, -11], [79.5, -8.8], [87.3, -6.8], [95.7, -5.4]]
    spacing: 9
    jitter: 0.5
    trunk_radius: 0.25
    height: 6.5
    crown_radius: 2.1
    crown_height: 3.2
  - {type: scrub, name: scrub_bend, path: [[18.3, -6.2], [20.7, -7.9], [23.2, -9.6]], spacing: 1.5,
     radius: 0.7, height: 1.1, density: 0.4}
  - {type: scrub, name: scrub_after_finish, path: [[32, -13.1], [35.1, -13.6], [38.1, -13.9],
     [41.1, -14.0]], spacing: 1.5, radius: 0.7, height: 1.1, density: 0.4}
  # --- north side of the road beyond the building, and a few trees behind the goal ---
  - type: tree_row
    name: far_north_edge
    path: [[66, -2.2], [72.6, -0.5], [80.5, 1.5], [88.5, 3.4], [96.7, 4.6]]
    spacing: 9
    trunk_radius: 0.25
    height: 7
    crown_radius: 2.3
    crown_height: 3.5
  - {type: tree, at: [105, -4], trunk_radius: 0.3, height: 9, crown_radius: 3, crown_height: 4.5}
  - {type: tree, at: [106, 4], trunk_radius: 0.3, height: 10, crown_radius: 3, crown_height: 5}
  - {type: tree, at: [104, 10], trunk_radius: 0.25, height: 8, crown_radius: 2.5, crown_height: 4}
  # --- background woods (scenery for the long-range camera) ---
  - type: tree_row
    name: woods_north
    path: [[0, 12], [15, 13], [35, 15], [65, 12], [80, 10], [98, 9]]
    spacing: 16
    jitter: 1.5
    trunk_radius: 0.3
    height: 10
    crown_radius: 3
    crown_height: 5
  - type: tree_row
    name: woods_south
    path: [[0, -14], [20, -21], [45, -22], [70, -20], [95, -14]]
    spacing: 16
    jitter: 1.5
    trunk_radius: 0.3
    height: 9
    crown_radius: 3
    crown_height: 4.5
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [100, 0], radius: 3}
  # The last ~15 m of the left branch, between its scrub walls, up to the building.
  dead_end: {polygon: [[22.5, -1.0], [37.6, 0.0], [37.6, 6.4], [22.5, 4.6]]}
  # Across the gravel road 30 m along the route (16 m past the fork), square to the road.
  finish: {line: [[26.7, -10.6], [28.9, -6.0]]}
# The right branch's centre line, 2.5 m spacing, to 4 m past the finish line.
route: [[0, 0], [2.5, 0], [5.1, 0], [7.8, 0], [10.4, 0], [13.1, -0.2], [15.7, -0.9], [18.1, -2.2],
        [20.2, -3.5], [22.3, -5.1], [24.5, -6.5], [26.7, -7.8], [29, -8.8], [31.6, -9.6]]
