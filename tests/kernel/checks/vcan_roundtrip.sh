#!/bin/bash
# Guest-side check: a frame sent on $NEARFAR_VCAN with cansend comes back through candump,
# identical, so AF_CAN raw sockets and the vcan loopback work in the guest kernel.
set -euo pipefail
dev=${NEARFAR_VCAN:?NEARFAR_VCAN is not set (run this through tests/kernel/run.sh)}
ip -details link show "$dev" | grep -q vcan || { echo "$dev is not a vcan link"; exit 1; }
out=$(mktemp)
trap 'rm -f "$out"' EXIT
# Standard and extended identifiers, and a zero-length frame: the cases a CANopen stack uses.
frames=("123#DEADBEEF" "1F334455#1122334455667788" "7FF#")
candump -L -n ${#frames[@]} -T 10000 "$dev" >"$out" &
dump=$!
sleep 1 # candump has bound its socket once it is scheduled; TCG is slow to get there
for f in "${frames[@]}"; do cansend "$dev" "$f"; done
wait "$dump"
# candump -L prints "(timestamp) dev ID#DATA"; compare the ID#DATA fields in order.
got=$(awk '{ print $3 }' "$out" | paste -sd' ' -)
want="${frames[*]}"
echo "sent:     $want"
echo "received: $got"
[ "$got" = "$want" ]
