#!/bin/bash
# Guest-side check: $NEARFAR_V4L2_DEVICE is a vivid capture node that streams frames through
# mmap buffers, and each captured frame has the size the driver reports for its format.
set -euo pipefail
dev=${NEARFAR_V4L2_DEVICE:?NEARFAR_V4L2_DEVICE is not set (run this through tests/kernel/run.sh)}
v4l2-ctl -d "$dev" --info | grep -q 'Driver name *: vivid' || { echo "$dev is not vivid"; exit 1; }
v4l2-ctl -d "$dev" --get-fmt-video
size=$(v4l2-ctl -d "$dev" --get-fmt-video | awk -F: '/Size Image/ { gsub(/ /, "", $2); print $2 }')
[ -n "$size" ] && [ "$size" -gt 0 ] || { echo "no image size for $dev"; exit 1; }
out=$(mktemp)
trap 'rm -f "$out"' EXIT
count=5
v4l2-ctl -d "$dev" --stream-mmap --stream-count=$count --stream-to="$out"
got=$(stat -c %s "$out")
echo "captured $got bytes, expected $count x $size"
[ "$got" -eq $((count * size)) ]
