#!/bin/bash
# Guest-side check: nearfard --hal linux, the real robot's composition, on real kernel
# facilities: the stereo pair from one vivid capture node read side by side through libv4l2,
# the URG-04LX emulator program on a pty, and two CiA 402 drive emulator programs on vcan.
# It runs for a while and is stopped by SIGINT as systemd would; every device must have come
# up through its driver (scans, TPDOs, loop cycles) and the robot must have been stopped.
# Run in BUILD_DIR (tests/kernel/run.sh does).
set -euo pipefail
can=${NEARFAR_VCAN:?NEARFAR_VCAN is not set (run this through tests/kernel/run.sh)}
video=${NEARFAR_V4L2_DEVICE:?NEARFAR_V4L2_DEVICE is not set}
dir=$(mktemp -d)
pids=()
trap 'kill "${pids[@]}" 2>/dev/null || true; rm -rf "$dir"' EXIT
# vivid's default 640x360 frame, split into two 320x360 eyes; a rectified pinhole calibration.
cat >"$dir/calib.yaml" <<YAML
%YAML:1.0
---
image_width: 320
image_height: 360
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 300., 0., 159.5, 0., 300., 179.5, 0., 0., 1. ]
baseline_m: 0.12
camera_height_m: 1.
camera_pitch_deg: 12.
mount_x_m: 0.3
mount_y_m: 0.06
YAML
cat >"$dir/robot.yaml" <<YAML
loop: {supervisor_timeout_ms: 2000, budget_ms: 3000, camera_max_age_ms: 3000}
devices:
  camera: {left: $video, right: "", width: 320, height: 360, fps: 15, calibration: $dir/calib.yaml}
  laser: {path: $dir/ttyACM-urg}
  # An ASan build on an emulated CPU (TCG) schedules in tens of ms: supervise accordingly.
  drive: {interface: $can, heartbeat_ms: 100, heartbeat_timeout_ms: 1000, sdo_timeout_ms: 500}
YAML
tools/nearfar-urg-emulator --link "$dir/ttyACM-urg" --scip11 --vv-quirk >"$dir/urg.log" 2>&1 &
pids+=($!)
tools/nearfar-drive-emulator --can "$can" --node 2 --node 3 >"$dir/drives.log" 2>&1 &
pids+=($!)
sleep 2
status=0
timeout -s INT 40 firmware/nearfard --hal linux --config "$dir/robot.yaml" --goal 1000,0 \
  --mode fused >"$dir/out.txt" 2>&1 || status=$?
cat "$dir/out.txt"
# timeout's 124 is the expected end (SIGINT, then a clean exit).
[ "$status" -eq 0 ] || [ "$status" -eq 124 ] || { echo "nearfard exited $status"; exit 1; }
grep -q "stopped by signal after [1-9]" "$dir/out.txt" || { echo "no loop cycles"; exit 1; }
grep -Eq "laser driver: [1-9][0-9]* scans" "$dir/out.txt" || { echo "no scans"; exit 1; }
grep -Eq "drive master: [a-z_]+, [1-9][0-9]* cycles, [1-9][0-9]* TPDOs" "$dir/out.txt" ||
  { echo "the drives never answered"; exit 1; }
echo "nearfard --hal linux ran on vivid, a pty and vcan"
