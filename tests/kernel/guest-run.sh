#!/bin/bash
# tests/kernel/guest-run.sh — runs INSIDE the QEMU guest, not on the host.
#
# build-image.sh copies it into the image as /usr/local/sbin/nearfar-guest-run, the ExecStart of
# the oneshot nearfar-guest.service (part of the image cache key: editing it rebuilds the image).
# Everything it needs comes from the kernel command line that tests/kernel/run.sh writes:
#   nearfar.mode=test|shell   test: run the list, then power off; shell: set up, leave a login
#   nearfar.ctl=TAG           9p tag of the control folder: tests.txt, env, results/
#   nearfar.share=TAG:PATH    a host folder, mounted at the same absolute PATH (repeatable), so
#                             paths compiled into the test binaries (NEARFAR_SOURCE_DIR) work
#   nearfar.source=PATH nearfar.build=PATH nearfar.timeout=SECONDS
# Without nearfar.mode (a manual boot of the image) it does nothing.
#
# Setup: modprobe vcan can-raw can-dev, vcan0 up; modprobe vivid n_devs=2 (video capture nodes
# only), capture nodes found with v4l2-ctl. Then each line of tests.txt runs as `bash -c LINE` in the build folder with
# NEARFAR_VCAN, NEARFAR_V4L2_DEVICE (and NEARFAR_V4L2_DEVICES, all capture nodes),
# NEARFAR_SOURCE_DIR and NEARFAR_BINARY_DIR set, under `timeout`. Results, per test NNN:
# results/NNN.cmd, NNN.log (stdout+stderr), NNN.rc (written last), NNN.seconds; results/setup.log
# and setup.rc; results/guest-env; results/booted and results/done hold /proc/uptime.
set -u
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
mode="" ctl_tag="" source_dir="" build_dir="" timeout_s=300
shares=()
read -r -a cmdline </proc/cmdline
for arg in "${cmdline[@]}"; do
  case $arg in
    nearfar.mode=*) mode=${arg#*=} ;;
    nearfar.ctl=*) ctl_tag=${arg#*=} ;;
    nearfar.share=*) shares+=("${arg#*=}") ;;
    nearfar.source=*) source_dir=${arg#*=} ;;
    nearfar.build=*) build_dir=${arg#*=} ;;
    nearfar.timeout=*) timeout_s=${arg#*=} ;;
  esac
done
[ -n "$mode" ] || exit 0

say() { echo "nearfar-guest: $*" >/dev/console; }
uptime_s() { cut -d' ' -f1 /proc/uptime; }

power_off() {
  sync
  umount -a -t 9p 2>/dev/null
  say "powering off"
  # The root disk is a throwaway snapshot and the results are already on the host: no need for
  # an orderly shutdown, which costs several seconds under TCG.
  systemctl poweroff -ff || echo o >/proc/sysrq-trigger
}
[ "$mode" = test ] && trap power_off EXIT

ctl=/run/nearfar
modprobe -a 9pnet_virtio 9p || say "modprobe 9p failed"
mkdir -p "$ctl"
if ! mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 "$ctl_tag" "$ctl"; then
  say "cannot mount the control share '$ctl_tag'; nothing to report to"
  exit 1
fi
res=$ctl/results
mkdir -p "$res"
uptime_s >"$res/booted"

setup_failed=0
step() { # step DESCRIPTION CMD...: runs CMD, logs it, remembers a failure
  local desc=$1
  shift
  echo "+ [$(uptime_s) s] $*"
  if ! "$@"; then
    echo "SETUP FAILED: $desc"
    setup_failed=1
    return 1
  fi
}

setup() {
  local entry tag path
  # Shortest path first, so a share nested inside another is mounted on top of it.
  for entry in $(printf '%s\n' "${shares[@]}" | awk -F: '{ print length($0) " " $0 }' |
    sort -n | cut -d' ' -f2-); do
    tag=${entry%%:*}
    path=${entry#*:}
    mkdir -p "$path"
    step "mount host folder $path" \
      mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144,cache=loose "$tag" "$path"
  done

  step "CAN modules" modprobe -a can-dev can-raw vcan
  step "create vcan0" ip link add vcan0 type vcan
  step "vcan0 queue" ip link set vcan0 txqueuelen 1000
  step "vcan0 up" ip link set vcan0 up
  ip -details link show vcan0

  # Two instances, for stereo; video capture nodes only (node_types bit 0; the default 0xe1d3d
  # adds output, VBI, radio, SDR, metadata and touch nodes, ~2 s more under TCG).
  step "vivid module" modprobe vivid n_devs=2 node_types=0x1,0x1
  step "udev settled" udevadm settle --timeout=30
  local dev caps single=() multi=()
  for dev in /dev/video*; do
    [ -c "$dev" ] || continue
    # The block after "Device Caps" lists this node's own capabilities, one per line.
    caps=$(v4l2-ctl -d "$dev" --info 2>/dev/null |
      awk '/Device Caps/ { f = 1; next } f && /^\t\t/ { sub(/^\t+/, ""); print; next } { f = 0 }')
    echo "$dev: $(echo "$caps" | paste -sd, -)"
    if grep -qx 'Video Capture' <<<"$caps"; then
      single+=("$dev")
    elif grep -qx 'Video Capture Multiplanar' <<<"$caps"; then
      multi+=("$dev")
    fi
  done
  echo "+ [$(uptime_s) s] capture nodes found"
  local capture=("${single[@]}" "${multi[@]}")
  if [ ${#capture[@]} -eq 0 ]; then
    echo "SETUP FAILED: no V4L2 capture node among: $(echo /dev/video*)"
    setup_failed=1
  else
    export NEARFAR_V4L2_DEVICE=${capture[0]}
    export NEARFAR_V4L2_DEVICES="${capture[*]}"
  fi
  export NEARFAR_VCAN=vcan0
  export NEARFAR_SOURCE_DIR=$source_dir NEARFAR_BINARY_DIR=$build_dir
  export HOME=/root LANG=C.UTF-8
  # Sanitizer and gtest settings forwarded from the host by run.sh.
  if [ -f "$ctl/env" ]; then
    # shellcheck disable=SC1091
    . "$ctl/env"
  fi
}

setup >"$res/setup.log" 2>&1
echo "$setup_failed" >"$res/setup.rc"
{
  echo "kernel: $(uname -r)"
  env | grep -E '^(NEARFAR|ASAN|UBSAN|LSAN|GTEST)_' | sort
} >"$res/guest-env"
say "setup done at $(uptime_s) s (setup.rc=$setup_failed): $(grep -E '^NEARFAR_(VCAN|V4L2)' "$res/guest-env" | paste -sd' ' -)"

if [ "$mode" = shell ]; then
  # For the autologin shell on the serial console.
  grep -E '^[A-Z0-9_]+=' "$res/guest-env" | sed 's/^\([A-Z0-9_]*\)=\(.*\)/export \1="\2"/' \
    >/etc/profile.d/nearfar.sh
  echo "cd \"$build_dir\"" >>/etc/profile.d/nearfar.sh
  say "shell mode: root is logged in on this console; 'poweroff -f' ends the guest at once"
  exit 0
fi

n=0
while IFS= read -r line || [ -n "$line" ]; do
  [ -n "$line" ] || continue
  n=$((n + 1))
  id=$(printf '%03d' "$n")
  printf '%s\n' "$line" >"$res/$id.cmd"
  say "[$id] start: $line"
  start=$(date +%s%N)
  (cd "$build_dir" && exec timeout -k 10 "$timeout_s" bash -c "$line") >"$res/$id.log" 2>&1 \
    </dev/null
  rc=$?
  end=$(date +%s%N)
  seconds=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", (b - a) / 1e9 }')
  echo "$seconds" >"$res/$id.seconds"
  echo "$rc" >"$res/$id.rc"
  say "[$id] exit $rc after $seconds s"
done <"$ctl/tests.txt"
uptime_s >"$res/done"
