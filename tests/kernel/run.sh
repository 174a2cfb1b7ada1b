#!/usr/bin/env bash
# tests/kernel/run.sh BUILD_DIR TESTLIST [--timeout S] [--share DIR]... [--results DIR] [--verbose]
# tests/kernel/run.sh BUILD_DIR --interactive [--share DIR]...
#
# Runs test commands inside a real Debian 12 kernel under QEMU (TCG, no KVM needed), for the
# kernel facilities this host lacks: vcan (SocketCAN) and vivid (V4L2). build-image.sh builds or
# reuses the guest (cache: ${NEARFAR_CACHE:-$HOME/.cache/nearfar}/qemu). The repository root and
# BUILD_DIR (if outside it) are shared into the guest over 9p at the same absolute paths, so the
# host-built binaries and the paths compiled into them work unchanged; guest-run.sh (inside the
# image) sets up vcan0 and vivid and runs each TESTLIST line in BUILD_DIR with NEARFAR_VCAN and
# NEARFAR_V4L2_DEVICE set. Each command's output is printed with a PASS/FAIL line.
#
# TESTLIST: one shell command per line, relative to BUILD_DIR; blank lines and lines starting
# with '#' are skipped. --timeout S limits each command (default 300 s); qemu as a whole gets
# 180 s plus S+15 s per command (NEARFAR_QEMU_TIMEOUT overrides), then it is killed.
# Results (NNN.cmd/.log/.rc, setup.log, console.log) go to --results DIR, default
# BUILD_DIR/kernel-results. ASAN_*, UBSAN_*, LSAN_* and GTEST_* variables are forwarded.
# --interactive boots the same guest with the same setup and leaves a root shell on the console
# (Ctrl-a x quits qemu). NEARFAR_QEMU_MEM sets the guest memory in MB (default 2048: ASan);
# NEARFAR_QEMU_APPEND adds kernel arguments (e.g. "systemd.log_level=debug", or drop "quiet"
# with "loglevel=7").
#
# Exit status, following CTest's SKIP_RETURN_CODE convention (set SKIP_RETURN_CODE 77):
#   0  every command passed
#   1  a command failed or timed out, the guest setup failed, the guest never reported, results
#      are missing, qemu overran its time, or the image build failed for a reason other than
#      the network
#   2  usage error
#   77 SKIP: qemu-system-x86_64 or mmdebstrap is missing, or the image cannot be built (no
#      network to the Debian mirror); a "SKIP: ..." line says which
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
start_s=$(date +%s.%N)

usage() {
  sed -n '2,3p' "$0" | sed 's/^# //' >&2
  exit 2
}
skip() {
  echo "SKIP: $*"
  exit 77
}
fail() {
  echo "FAIL: $*"
  exit 1
}
elapsed() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }

build="" list="" timeout_s=300 results="" interactive=0 verbose=0
extra_shares=()
while [ $# -gt 0 ]; do
  case $1 in
    --timeout) timeout_s=${2:?--timeout needs seconds}; shift 2 ;;
    --share) extra_shares+=("${2:?--share needs a folder}"); shift 2 ;;
    --results) results=${2:?--results needs a folder}; shift 2 ;;
    --interactive) interactive=1; shift ;;
    --verbose) verbose=1; shift ;;
    -h | --help) usage ;;
    -*) echo "unknown option $1" >&2; usage ;;
    *)
      if [ -z "$build" ]; then build=$1
      elif [ -z "$list" ]; then list=$1
      else usage
      fi
      shift ;;
  esac
done
[ -n "$build" ] || usage
[ "$interactive" -eq 1 ] || [ -n "$list" ] || usage
[[ $timeout_s =~ ^[0-9]+$ ]] && [ "$timeout_s" -gt 0 ] || { echo "--timeout: whole seconds > 0" >&2; exit 2; }
[ -d "$build" ] || { echo "BUILD_DIR $build is not a folder" >&2; exit 2; }
build=$(cd "$build" && pwd -P)
if [ -n "$list" ]; then
  [ -f "$list" ] || { echo "TESTLIST $list not found" >&2; exit 2; }
fi

command -v qemu-system-x86_64 >/dev/null ||
  skip "qemu-system-x86_64 not found (scripts/setup-deps installs qemu-system-x86)"
# mmdebstrap is needed only to build the image: build-image.sh says SKIP (77) if it must and can't.

# Paths travel on the kernel command line and in qemu's comma-separated options.
shares=("$root")
[[ $build == "$root" || $build == "$root"/* ]] || shares+=("$build")
for d in "${extra_shares[@]}"; do
  [ -d "$d" ] || { echo "--share $d is not a folder" >&2; exit 2; }
  shares+=("$(cd "$d" && pwd -P)")
done
for d in "${shares[@]}"; do
  [[ $d =~ ^/[A-Za-z0-9._/+@-]*$ ]] ||
    fail "cannot share '$d' into the guest: only letters, digits and ._/+@- are allowed"
done

results=${results:-$build/kernel-results}
marker=.nearfar-kernel-results
if [ -d "$results" ] && [ -n "$(ls -A "$results")" ] && [ ! -e "$results/$marker" ]; then
  echo "--results $results is not empty and not a previous results folder; not clearing it" >&2
  exit 2
fi
rm -rf "$results"
mkdir -p "$results/results"
results=$(cd "$results" && pwd -P)
[[ $results =~ ^/[A-Za-z0-9._/+@-]*$ ]] || fail "results folder '$results': unusual characters"
touch "$results/$marker"
res=$results/results
console=$results/console.log

# The image (progress on stderr, its folder on stdout).
cache=${NEARFAR_CACHE:-$HOME/.cache/nearfar}/qemu
image_start=$(date +%s.%N)
status=0
image=$("$here/build-image.sh" "$cache") || status=$?
case $status in
  0) ;;
  77) skip "cannot build the QEMU guest image here: mmdebstrap or mkfs.ext4 missing, or no network to the Debian mirror (build-image messages above)" ;;
  *) fail "building the QEMU guest image failed (exit $status, messages above)" ;;
esac
image_s=$(elapsed "$image_start")

tests=()
if [ -n "$list" ]; then
  while IFS= read -r line || [ -n "$line" ]; do
    line=${line%$'\r'}
    [[ $line =~ ^[[:space:]]*(#|$) ]] && continue
    tests+=("$line")
  done <"$list"
  [ ${#tests[@]} -gt 0 ] || fail "$list lists no commands"
  printf '%s\n' "${tests[@]}" >"$results/tests.txt"
fi
: >"$results/env"
while IFS= read -r var; do
  printf 'export %s=%q\n' "$var" "${!var}" >>"$results/env"
done < <(compgen -e | grep -E '^(ASAN|UBSAN|LSAN|GTEST)_' || true)

mode="test"
[ "$interactive" -eq 1 ] && mode="shell"
append="root=/dev/vda rw console=ttyS0 panic=-1 quiet fsck.mode=skip"
append+=" nearfar.mode=$mode nearfar.ctl=ctl nearfar.source=$root nearfar.build=$build"
append+=" nearfar.timeout=$timeout_s ${NEARFAR_QEMU_APPEND:-}"
# shellcheck disable=SC2054 # the commas are qemu's
# -cpu max: the build targets x86-64-v2 (SSE4.2, POPCNT), which TCG's default qemu64 lacks.
args=(-accel tcg,thread=multi -cpu max -m "${NEARFAR_QEMU_MEM:-2048}" -smp 2 -nographic -no-reboot
  -nic none -kernel "$image/vmlinuz" -initrd "$image/initrd.img"
  -drive "file=$image/rootfs.ext4,format=raw,if=virtio,snapshot=on"
  -virtfs "local,path=$results,mount_tag=ctl,security_model=none")
for i in "${!shares[@]}"; do
  args+=(-virtfs "local,path=${shares[$i]},mount_tag=host$i,security_model=none")
  append+=" nearfar.share=host$i:${shares[$i]}"
done
args+=(-append "$append")

if [ "$interactive" -eq 1 ]; then
  echo "Booting the guest with: ${shares[*]} shared. It logs in as root on this console once"
  echo "vcan0 and vivid are set up (see $res/setup.log); 'poweroff' or Ctrl-a x ends it."
  exec qemu-system-x86_64 "${args[@]}"
fi

outer=${NEARFAR_QEMU_TIMEOUT:-$((180 + ${#tests[@]} * (timeout_s + 15)))}
echo "kernel tests: ${#tests[@]} commands in $(basename "$image") (image ready in ${image_s} s)," \
  "per-command timeout ${timeout_s} s, qemu limit ${outer} s; results in $results"
qemu_start=$(date +%s.%N)
timeout -k 10 "$outer" qemu-system-x86_64 "${args[@]}" </dev/null >"$console" 2>&1 &
qpid=$!
tail_pid=""
if [ "$verbose" -eq 1 ]; then
  tail -n +1 -f --pid="$qpid" "$console" &
  tail_pid=$!
fi

passed=0 failed=0 next=1 booted_seen=0
report() { # report N: prints the finished command N
  local id cmd rc seconds skipped verdict
  id=$(printf '%03d' "$1")
  cmd=$(cat "$res/$id.cmd")
  rc=$(cat "$res/$id.rc")
  seconds=$(cat "$res/$id.seconds" 2>/dev/null || echo "?")
  echo "=== [$id] $cmd"
  cat "$res/$id.log"
  skipped=$(grep -oE '^\[  SKIPPED \] [0-9]+ tests?, listed below' "$res/$id.log" |
    grep -oE '[0-9]+' | head -1 || true)
  if [ "$rc" = 0 ]; then
    verdict="PASS"
    passed=$((passed + 1))
  else
    verdict="FAIL"
    failed=$((failed + 1))
  fi
  local why="exit $rc"
  if [ "$rc" = 124 ] || [ "$rc" = 137 ]; then why="timed out after ${timeout_s} s"; fi
  echo "$verdict [$id] $cmd ($why, $seconds s${skipped:+, $skipped gtest tests skipped})"
}
poll() {
  if [ "$booted_seen" -eq 0 ] && [ -f "$res/booted" ]; then
    booted_seen=1
    echo "guest: results share mounted at $(cat "$res/booted") s of guest uptime"
  fi
  while [ "$next" -le ${#tests[@]} ] && [ -f "$res/$(printf '%03d' "$next").rc" ]; do
    report "$next"
    next=$((next + 1))
  done
}
while kill -0 "$qpid" 2>/dev/null; do
  poll
  sleep 1
done
qrc=0
wait "$qpid" || qrc=$?
[ -z "$tail_pid" ] || wait "$tail_pid" 2>/dev/null || true
qemu_s=$(elapsed "$qemu_start")
poll

problems=()
if [ "$qrc" -eq 124 ] || [ "$qrc" -eq 137 ]; then
  problems+=("qemu did not finish within ${outer} s and was killed")
elif [ "$qrc" -ne 0 ]; then
  problems+=("qemu exited with status $qrc")
fi
if [ ! -f "$res/booted" ]; then
  problems+=("the guest never reported (no $res/booted)")
elif [ "$(cat "$res/setup.rc" 2>/dev/null || echo missing)" != 0 ]; then
  echo "--- guest setup log ($res/setup.log):"
  cat "$res/setup.log" 2>/dev/null || true
  problems+=("the guest setup failed (vcan0, vivid or a share; log above)")
fi
while [ "$next" -le ${#tests[@]} ]; do
  echo "FAIL [$(printf '%03d' "$next")] ${tests[$((next - 1))]} (no result: the guest stopped first)"
  failed=$((failed + 1))
  next=$((next + 1))
done
if [ ! -f "$res/done" ] && [ -f "$res/booted" ]; then
  problems+=("the guest did not finish the list (no $res/done)")
fi
[ -f "$res/guest-env" ] && echo "guest: $(paste -sd' ' "$res/guest-env")"
if [ ${#problems[@]} -gt 0 ]; then
  echo "--- last lines of the guest console ($console):"
  tail -n 40 "$console"
fi
timing="qemu ran ${qemu_s} s"
[ -f "$res/done" ] && timing+=", all results at $(cat "$res/done") s of guest uptime"
echo "kernel tests: $passed passed, $failed failed of ${#tests[@]}; $timing;" \
  "total $(elapsed "$start_s") s"
for p in "${problems[@]}"; do echo "FAIL: $p"; done
[ "$failed" -eq 0 ] && [ ${#problems[@]} -eq 0 ]
