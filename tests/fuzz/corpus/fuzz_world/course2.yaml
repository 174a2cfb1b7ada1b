# Course 2 of Hadsell et al., "A multi-range vision strategy for autonomous offroad navigation"
# (sec. 7, Fig. 8): an L-shaped path that follows an irregular border of sparse scrub. The robot
# starts facing +x along a worn-grass trail: 31 m straight, a left turn of radius 4 m around
# (31, 4), then 22 m north to the goal.
# The scrub lines the INSIDE of the L, i.e. the side of the straight line from the start to the
# goal, so a planner heading for the goal is always tempted to cut through it. The bushes are
# sparse (density 0.3-0.4) with coarse 0.18-0.2 m leaves, and spaced so that neighbours barely
# touch: stereo sees openings between and through them (a ray crosses only ~7 voxels of a
# bush; with 0.08 m leaves the same density would be opaque), yet they are solid to the robot
# (a bush collides over its whole ellipsoid). Behind the border a second, denser row and some
# trees fill the inside of the L, so there is no short cut. The outside of the L is open grass
# with a few trees.
# `route` is the trail's centre line; every collidable edge is >= 1.8 m from it (border rows:
# centre offset >= 2.9 m minus radius minus jitter * sqrt 2).
name: course2
seed: 22
terrain:
  origin: [-12, -18]
  size: [62, 60]           # x -12..50, y -18..42
  resolution: 0.5
  hills:                   # low, so that the ground stays below the camera (1 m)
    - {at: [15, -12], radius: 8, height: 0.8}
    - {at: [12, 20], radius: 10, height: 0.7}
    - {at: [44, 14], radius: 7, height: 0.5}
  roughness: {amplitude: 0.05, wavelength: 4}
  material: grass
materials:
  trail: {albedo: [0.34, 0.36, 0.17], contrast: 0.4, scale: 0.3}   # worn, trampled grass
surfaces:
  - material: trail
    width: 3.0
    path: [[-2, 0], [31, 0], [32.04, 0.14], [33, 0.54], [33.83, 1.17], [34.46, 2], [34.86, 2.96],
           [35, 4], [35, 30]]
obstacles:
  # --- the border along the inside of the first leg (y > 0): irregular, 2.9..4.4 m off ---
  - type: scrub
    name: border_a
    path: [[0, 3.6], [4, 3.1], [8, 4.2], [12, 3.3], [16, 3.0]]
    spacing: 1.4
    jitter: 0.3
    radius: 0.7
    height: 1.2
    density: 0.35
    leaf: 0.2
  - type: scrub
    name: border_a2
    path: [[16.8, 3.2], [20, 4.4], [24, 3.6], [27.5, 3.2], [30, 4.2]]
    spacing: 1.5
    jitter: 0.3
    radius: 0.8
    height: 1.6
    density: 0.4
    leaf: 0.18
  # --- around the corner (the route's arc is 4 m from (31, 4)) and up the second leg ---
  - type: scrub
    name: border_b
    path: [[31.3, 6], [31.9, 9], [31.0, 12.5], [30.9, 15.5], [32.0, 18.5], [31.4, 21.5],
           [30.6, 24.5], [31.5, 28]]
    spacing: 1.5
    jitter: 0.3
    radius: 0.75
    height: 1.5
    density: 0.3
    leaf: 0.2
  # Single bushes poking out of the border (1.8 m from the centre line at the closest).
  - {type: bush, at: [14, 2.5], radius: 0.6, height: 1.0, density: 0.35, leaf: 0.15}
  - {type: bush, at: [25.5, 2.6], radius: 0.55, height: 0.9, density: 0.4, leaf: 0.15}
  - {type: bush, at: [32.5, 14], radius: 0.6, height: 1.1, density: 0.35, leaf: 0.15}
  - {type: bush, at: [32.6, 22.5], radius: 0.55, height: 1.0, density: 0.4, leaf: 0.15}
  # --- the shrubbery behind the border: taller, denser, closes the inside of the L ---
  - type: scrub
    name: shrubbery
    path: [[0, 6.5], [10, 7.2], [20, 6.4], [27, 7], [28.5, 12], [28, 20], [28.6, 30]]
    spacing: 1.5
    jitter: 0.4
    radius: 0.9
    height: 1.7
    density: 0.5
    leaf: 0.12
  - type: tree_row
    name: inside_trees
    path: [[3, 11], [15, 12.5], [24, 14], [24.5, 28]]
    spacing: 6
    jitter: 1.0
    trunk_radius: 0.25
    height: 7
    crown_radius: 2.2
    crown_height: 3.5
  # --- the open outside of the L: a few trees well off the trail ---
  - {type: tree, at: [8, -9], trunk_radius: 0.3, height: 8, crown_radius: 2.8, crown_height: 4}
  - {type: tree, at: [21, -12], trunk_radius: 0.25, height: 6, crown_radius: 2.2, crown_height: 3}
  - {type: tree, at: [33, -9], trunk_radius: 0.3, height: 7, crown_radius: 2.5, crown_height: 3.5}
  - {type: tree, at: [44, 6], trunk_radius: 0.25, height: 7, crown_radius: 2.4, crown_height: 3.5}
  - {type: tree, at: [43, 21], trunk_radius: 0.3, height: 8, crown_radius: 2.8, crown_height: 4}
  # Beyond the goal: a line of trees so the view up the second leg ends in woods.
  - type: tree_row
    name: far_trees
    path: [[26, 36], [46, 37]]
    spacing: 5
    jitter: 1.0
    trunk_radius: 0.3
    height: 9
    crown_radius: 2.8
    crown_height: 4.5
regions:
  start: {pose: [0, 0, 0]}
  goal: {at: [35, 26], radius: 2}
  finish: {line: [[32.5, 24.5], [37.5, 24.5]]}   # across the trail at the end of the L
# The trail's centre line: 5 m steps on the straights, 15 deg steps round the corner.
route: [[0, 0], [5, 0], [10, 0], [15, 0], [20, 0], [25, 0], [29, 0], [31, 0], [32.04, 0.14],
        [33, 0.54], [33.83, 1.17], [34.46, 2], [34.86, 2.96], [35, 4], [35, 6], [35, 10],
        [35, 15], [35, 20], [35, 24], [35, 26]]
