#!/usr/bin/env bash
# tools/image/boot-test.sh IMAGE_DIR WORK_DIR
# tools/image/boot-test.sh --check-tools
#
# Boots a test variant of the robot image IMAGE_DIR/nearfar.img (built by scripts/image, which
# calls this for --boot-test) under qemu-system-x86_64 and checks nearfar.service in it. The
# variant is a copy with tools/image/boot-test/ written into its root file system by debugfs (no
# loop mounts): a drop-in that runs nearfard on the simulated robot (the VM has no camera, laser
# or drives; the unit's hardening is untouched), a vcan can0, and nearfar-boot-check.service,
# which reports on the console and powers off. The copy is enlarged to 4 GiB, as if flashed onto
# a bigger card, so the first boot grows the root partition.
# The VM: q35, TCG (-accel tcg,thread=multi -cpu max), 1 GiB, 2 CPUs, OVMF (removable-media
# boot path, empty variables), the disk on NVMe, an i6300esb watchdog, no network; the serial
# console (ttyS0) on one pty (logged to WORK_DIR/last/console.log) and the shell UART (ttyS1,
# /dev/nearfar-shell) on a second pty, where shell-probe.py asks for `status`.
# Checks, each PASS/FAIL with the seconds since qemu started:
#   ready     nearfar.service active/running after its start job (Type=notify: READY=1 came)
#   watchdog  WatchdogTimestampMonotonic advances between 7 samples 3 s apart, NRestarts 0
#   user      the main process runs as user nearfar (not root)
#   shell     the diagnostics shell on the second UART answers `status`
#   stop      `systemctl stop nearfar`: exit 0 after SIGTERM, Result=success
#   growfs    the root file system grew to the 4 GiB disk at the first boot
# Logs stay in WORK_DIR/last/. qemu gets NEARFAR_QEMU_TIMEOUT s (default 420), then is killed.
# NEARFAR_BOOT_TEST_VERBOSE=1 streams the console. Exit status: 0 all passed; 1 a check failed
# or the VM never reported; 77 SKIP: qemu, OVMF, debugfs or python3 missing (--check-tools
# checks only that).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
export PATH="$PATH:/usr/sbin:/sbin"
ovmf_code=/usr/share/OVMF/OVMF_CODE_4M.fd
ovmf_vars=/usr/share/OVMF/OVMF_VARS_4M.fd
python=/usr/bin/python3

check_tools() {
  local t
  for t in qemu-system-x86_64:qemu-system-x86 debugfs:e2fsprogs e2fsck:e2fsprogs \
    timeout:coreutils; do
    command -v "${t%%:*}" >/dev/null ||
      { echo "SKIP: boot test: ${t%%:*} not found (Debian package ${t#*:})" >&2; exit 77; }
  done
  for f in "$ovmf_code" "$ovmf_vars"; do
    [ -f "$f" ] || { echo "SKIP: boot test: $f not found (Debian package ovmf)" >&2; exit 77; }
  done
  [ -x "$python" ] || { echo "SKIP: boot test: $python not found (Debian package python3)" >&2; exit 77; }
}
if [ "${1:-}" = --check-tools ]; then
  check_tools
  exit 0
fi
image_dir=${1:?usage: boot-test.sh IMAGE_DIR WORK_DIR}
work=${2:?usage: boot-test.sh IMAGE_DIR WORK_DIR}
check_tools
t_start=$(date +%s.%N)
since() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }
log() { printf '[%6ss] boot-test: %s\n' "$(since "$t_start")" "$*" >&2; }
fail() { echo "FAIL: boot test: $*"; exit 1; }

run="$work/last"
rm -rf "$run"
mkdir -p "$run"
[ -f "$image_dir/nearfar.img" ] || fail "no image in $image_dir"
[ "$(cat "$image_dir/deb" 2>/dev/null)" != none ] || fail "the image has no nearfar package"
img="$run/test.img"
trap '[ "${NEARFAR_BOOT_TEST_KEEP:-0}" = 1 ] || rm -f "$img"' EXIT

# --- The variant.
cp --sparse=always "$image_dir/nearfar.img" "$img"
fs="$img?offset=$(cat "$image_dir/root-offset")"
bt=$here/boot-test
[[ $bt =~ ^/[A-Za-z0-9._/+@-]*$ ]] || fail "'$bt': debugfs takes paths without spaces or quotes"
cat >"$run/debugfs.cmds" <<EOF
mkdir /usr/lib/nearfar-boot-test
cd /usr/lib/nearfar-boot-test
write $bt/check check
sif check mode 0100755
write $bt/robot.yaml robot.yaml
sif robot.yaml mode 0100644
mkdir /etc/systemd/system/nearfar.service.d
cd /etc/systemd/system/nearfar.service.d
write $bt/nearfar-boot-test.conf boot-test.conf
sif boot-test.conf mode 0100644
cd /etc/systemd/system
write $bt/nearfar-boot-check.service nearfar-boot-check.service
sif nearfar-boot-check.service mode 0100644
write $bt/nearfar-boot-test-can.service nearfar-boot-test-can.service
sif nearfar-boot-test-can.service mode 0100644
cd /etc/systemd/system/multi-user.target.wants
symlink nearfar-boot-check.service /etc/systemd/system/nearfar-boot-check.service
cd /etc/systemd/system/sysinit.target.wants
symlink nearfar-boot-test-can.service /etc/systemd/system/nearfar-boot-test-can.service
EOF
for f in check robot.yaml; do echo "sif /usr/lib/nearfar-boot-test/$f uid 0"; echo "sif /usr/lib/nearfar-boot-test/$f gid 0"; done >>"$run/debugfs.cmds"
debugfs -w -f "$run/debugfs.cmds" "$fs" >"$run/debugfs.log" 2>&1 || fail "debugfs failed: $(tail -3 "$run/debugfs.log")"
# debugfs reports a failed command but still exits 0: read every file and link back.
for pair in check:/usr/lib/nearfar-boot-test/check robot.yaml:/usr/lib/nearfar-boot-test/robot.yaml \
  nearfar-boot-test.conf:/etc/systemd/system/nearfar.service.d/boot-test.conf \
  nearfar-boot-check.service:/etc/systemd/system/nearfar-boot-check.service \
  nearfar-boot-test-can.service:/etc/systemd/system/nearfar-boot-test-can.service; do
  debugfs -R "cat ${pair#*:}" "$fs" 2>/dev/null | cmp -s - "$bt/${pair%%:*}" ||
    fail "${pair#*:} did not make it into the test image (debugfs log: $run/debugfs.log)"
done
for link in multi-user.target.wants/nearfar-boot-check.service \
  sysinit.target.wants/nearfar-boot-test-can.service; do
  debugfs -R "stat /etc/systemd/system/$link" "$fs" 2>/dev/null |
    grep -qF "Fast link dest: \"/etc/systemd/system/${link#*/}\"" ||
    fail "the test image has no /etc/systemd/system/$link link (debugfs log: $run/debugfs.log)"
done
e2fsck -fn "$fs" >"$run/e2fsck.log" 2>&1 || fail "the test image's root file system is damaged: $(tail -3 "$run/e2fsck.log")"
truncate -s 4G "$img"
cp "$ovmf_vars" "$run/OVMF_VARS.fd"
log "test variant ready: $img (4 GiB)"

# --- The VM.
outer=${NEARFAR_QEMU_TIMEOUT:-420}
# shellcheck disable=SC2054 # the commas are qemu's
args=(-machine q35 -accel tcg,thread=multi -cpu "${NEARFAR_QEMU_CPU:-max}" -m 1024 -smp 2 -no-reboot -nic none
  -display none -monitor none
  -drive "if=pflash,format=raw,readonly=on,file=$ovmf_code"
  -drive "if=pflash,format=raw,file=$run/OVMF_VARS.fd"
  -drive "if=none,id=disk0,format=raw,file=$img" -device nvme,drive=disk0,serial=nearfar0
  -device i6300esb
  -chardev "pty,id=console0,logfile=$run/console.log,logappend=off" -serial chardev:console0
  -chardev pty,id=shell0 -serial chardev:shell0)
printf '%q ' qemu-system-x86_64 "${args[@]}" >"$run/qemu.cmd"
t_qemu=$(date +%s.%N)
timeout -k 10 "$outer" qemu-system-x86_64 "${args[@]}" </dev/null >"$run/qemu.log" 2>&1 &
qpid=$!
shell_pty=""
for _ in $(seq 1 100); do
  shell_pty=$(sed -n 's|.*char device redirected to \(/dev/pts/[0-9]*\) (label shell0).*|\1|p' "$run/qemu.log")
  [ -n "$shell_pty" ] || ! kill -0 "$qpid" 2>/dev/null || { sleep 0.1; continue; }
  break
done
[ -n "$shell_pty" ] || fail "qemu did not report the shell UART's pty: $(head -5 "$run/qemu.log")"
log "qemu started (pid $qpid, limit ${outer} s); shell UART on $shell_pty; console: $run/console.log"
tail_pid=""
if [ "${NEARFAR_BOOT_TEST_VERBOSE:-0}" = 1 ]; then
  tail -n +1 -F --pid="$qpid" "$run/console.log" 2>/dev/null &
  tail_pid=$!
fi

# The guest's report lines, without the "[ uptime] check[pid]: " that journald's console
# forwarding puts in front, and wherever a login prompt left them on the line.
reports() { tr -d '\r' <"$run/console.log" 2>/dev/null | grep -aoE 'NEARFAR-(CHECK|JOURNAL) .*' || true; }
declare -A seen=()   # event -> seconds since qemu started, when the host first saw it
probe_pid="" probe_rc=""
seen_lines=0
poll() {
  local line key
  [ -f "$run/console.log" ] || return 0
  while IFS= read -r line; do
    seen_lines=$((seen_lines + 1))
    key=$(awk '{ print $2 ($2 == "sample" ? "-" $3 : "") }' <<<"$line")
    [ -n "${seen[$key]:-}" ] || seen[$key]=$(since "$t_qemu")
    echo "${seen[$key]} $line" >>"$run/events.log"
    [ "$key" != ready ] || [ -n "$probe_pid" ] || {
      log "guest: nearfar.service start job done ($(cut -d' ' -f3- <<<"$line")); asking the shell for status"
      seen[probe-start]=$(since "$t_qemu")
      "$python" "$here/shell-probe.py" "$shell_pty" 30 >"$run/shell.log" 2>"$run/shell-probe.log" &
      probe_pid=$!
    }
  done < <(reports | grep -a '^NEARFAR-CHECK ' | tail -n +$((seen_lines + 1)))
  if [ -n "$probe_pid" ] && [ -z "$probe_rc" ] && ! kill -0 "$probe_pid" 2>/dev/null; then
    probe_rc=0
    wait "$probe_pid" || probe_rc=$?
    seen[probe-end]=$(since "$t_qemu")
  fi
}
while kill -0 "$qpid" 2>/dev/null; do
  poll
  sleep 0.5
done
qrc=0
wait "$qpid" || qrc=$?
qemu_s=$(since "$t_qemu")
[ -z "$probe_pid" ] || [ -n "$probe_rc" ] || { probe_rc=0; wait "$probe_pid" || probe_rc=$?; seen[probe-end]=$(since "$t_qemu"); }
poll
[ -z "$tail_pid" ] || wait "$tail_pid" 2>/dev/null || true
log "qemu exited (status $qrc) after $qemu_s s"

# --- The verdicts.
console=$(reports)
checks() { grep -a "^NEARFAR-CHECK $1" <<<"$console" || true; }
val() { grep -oE "(^| )$2=[^ ]*" <<<"$1" | head -1 | cut -d= -f2-; } # val LINE KEY
passed=0 failed=0
verdict() { # verdict NAME OK(0/1) EVENT DETAIL
  local at=${seen[$3]:-$qemu_s}
  if [ "$2" -eq 1 ]; then
    passed=$((passed + 1))
    printf 'PASS %-9s (%6s s) %s\n' "$1" "$at" "$4"
  else
    failed=$((failed + 1))
    printf 'FAIL %-9s (%6s s) %s\n' "$1" "$at" "$4"
  fi
}
ready=$(checks ready)
samples=$(checks sample)
ok=0
[[ $(val "$ready" ActiveState)/$(val "$ready" SubState) == active/running ]] && ok=1
verdict ready "$ok" ready "${ready:-no report from the guest} (host: ${seen[ready]:-?} s)"

n=$(grep -c . <<<"$samples" || true)
ok=1 prev=0 pids="" detail=""
while IFS= read -r s; do
  [ -n "$s" ] || continue
  w=$(val "$s" WatchdogTimestampMonotonic)
  [[ $w =~ ^[0-9]+$ ]] && [ "$w" -gt "$prev" ] || ok=0
  [ "$(val "$s" NRestarts)" = 0 ] || ok=0
  prev=${w:-0}
  pids+="$(val "$s" MainPID) "
  detail+="${w:-?} "
done <<<"$samples"
[ "$n" -ge 5 ] || ok=0
[ "$(tr ' ' '\n' <<<"$pids" | grep . | sort -u | wc -l)" -eq 1 ] || ok=0
verdict watchdog "$ok" sample-n=7 "$n samples, WatchdogTimestampMonotonic: ${detail:-none}; NRestarts: $(grep -oE 'NRestarts=[0-9]+' <<<"$samples" | sort -u | paste -sd, -); MainPID: $(tr ' ' '\n' <<<"$pids" | grep . | sort -u | paste -sd, -)"

ok=1
while IFS= read -r s; do
  [ -n "$s" ] || continue
  [ "$(val "$s" user)" = nearfar ] && [ "$(val "$s" uid)" = "$(val "$s" nearfar_uid)" ] &&
    [ "$(val "$s" uid)" != 0 ] || ok=0
done <<<"$samples"
[ "$n" -ge 1 ] || ok=0
first=$(head -1 <<<"$samples")
verdict user "$ok" sample-n=1 "user=$(val "$first" user) uid=$(val "$first" uid) (nearfar is uid $(val "$first" nearfar_uid))"

ok=0
[ "${probe_rc:-x}" = 0 ] && ok=1
# The shell's line editor clears the line (ESC [ K) before it prints.
sed -i 's/\x1b\[[0-9;]*[A-Za-z]//g' "$run/shell.log" 2>/dev/null || true
verdict shell "$ok" probe-end "$(grep -a -m1 -E '^nearfard ' "$run/shell.log" 2>/dev/null || echo "no status report (probe exit ${probe_rc:-not started}; $run/shell-probe.log)")"

stop=$(checks stop)
ok=0
[ "$(val "$stop" Result)" = success ] && [ "$(val "$stop" ExecMainCode)" = 1 ] &&
  [ "$(val "$stop" ExecMainStatus)" = 0 ] && ok=1
verdict stop "$ok" stop "${stop:-no stop report}"

disk=$(checks info-disk)
ok=0
fs_bytes=$(val "$disk" fs_bytes)
[[ $fs_bytes =~ ^[0-9]+$ ]] && [ "$fs_bytes" -ge $((3 * 1024 * 1024 * 1024)) ] && ok=1
verdict growfs "$ok" info-disk "${disk:-no disk report}"

echo "--- guest reports:"
checks info- | sed 's/^NEARFAR-CHECK /  /'
grep -a '^NEARFAR-JOURNAL' <<<"$console" | sed 's/^NEARFAR-JOURNAL /  journal: /' || true
if [ "$failed" -gt 0 ] || [ -z "$ready" ]; then
  echo "--- last lines of the console ($run/console.log):"
  tr -d '\r' <"$run/console.log" | grep -av 'NEARFAR-' | tail -n 40
fi
done_line=$(checks "done")
problem=""
if [ "$qrc" -eq 124 ] || [ "$qrc" -eq 137 ]; then
  problem="qemu did not power off within ${outer} s and was killed"
elif [ -z "$done_line" ]; then
  problem="the guest never reported done (qemu status $qrc)"
fi
echo "boot test: $passed passed, $failed failed; qemu ran ${qemu_s} s (guest ready at $(val "$ready" up) s of uptime, done at $(val "$done_line" up) s); total $(since "$t_start") s; load average $(cut -d' ' -f1-3 /proc/loadavg)"
[ -z "$problem" ] || echo "FAIL: $problem"
[ "$failed" -eq 0 ] && [ -z "$problem" ]
