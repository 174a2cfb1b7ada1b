# Boot test only: the simulated robot, small enough for a TCG guest, where this code runs
# 100-200x slower than on the host. Every other key keeps its default
# (firmware/config/nearfar.yaml documents them).
# With --realtime, the simulation thread renders the camera (ray-cast, both eyes) and the laser
# as the wall clock advances; when it cannot keep up it falls behind, and at SIGTERM it works off
# its whole backlog before it stops (hal/sim/sim_robot.cpp, advance_to): with 5 fps and 5 ms
# steps that took 8 to 93 s in the VM. The camera dominates (38400 rays a frame at 160x120 vs
# 682 a laser scan), so it gets the lowest rate allowed, and physics the longest step.
camera:
  width: 160
  height: 120
  fps: 1
sim:
  physics_dt_s: 0.05
