#!/usr/bin/env bash
# tests/kernel/build-image.sh OUT_DIR
#
# Builds (or reuses) the Debian 12 guest that tests/kernel/run.sh boots under QEMU, because this
# host kernel has neither vcan nor vivid: OUT_DIR/<key>/{vmlinuz,initrd.img,rootfs.ext4}.
# <key> hashes this script, packages.txt and guest-run.sh (copied into the image as the
# nearfar-guest.service ExecStart), so editing any of them builds a new image; a complete
# OUT_DIR/<key>/ is reused as is ("cached"). Debian point releases are not part of the key: delete
# OUT_DIR to pick them up. The image is built in a temporary directory and renamed into place
# only when complete, so an interrupted build never looks cached; a new image replaces the
# older ones in OUT_DIR. OUT_DIR/debs keeps the last build's packages for the next rebuild.
#
# Progress goes to stderr; the image directory is the only line on stdout.
# Exit status: 0 image ready; 77 it cannot be built here (mmdebstrap or mkfs.ext4 missing, or the
# Debian mirror is unreachable); 1 any other failure.
# Environment: NEARFAR_DEBIAN_MIRROR, NEARFAR_DEBIAN_SECURITY override the mirrors.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

# Kernel module folders the guest keeps; everything else under kernel/ is dropped at unpack time
# (they are most of the kernel package, and unpacking them all makes the build much slower). Keep in sync with what guest-run.sh
# loads; the build checks with modprobe --show-depends that every one of these resolves.
keep_modules=(
  drivers/net/can net/can                                # vcan, can-dev, can-raw
  drivers/media/test-drivers/vivid drivers/media/v4l2-core drivers/media/common drivers/media/mc
  drivers/media/cec drivers/media/rc/rc-core.ko          # vivid and what it links against
  fs/9p net/9p fs/netfs fs/fscache                       # the host share
  drivers/virtio drivers/block/virtio_blk.ko             # the disk and the 9p transport
  fs/ext4 fs/jbd2 fs/mbcache.ko lib crypto               # the root file system (crc16, crc32c)
)
required_modules=(virtio_pci virtio_blk ext4 crc32c_generic 9p 9pnet_virtio vcan can-dev can-raw
  vivid)
initrd_modules=(virtio_pci virtio_blk ext4 crc32c_generic)

log() { printf '[%4ds] build-image: %s\n' "$SECONDS" "$*" >&2; }

# Runs inside mmdebstrap as the customize hook: $1 is the finished chroot, $2 the output folder.
customize() {
  local root=$1 dest=$2
  install -D -m 755 "$here/guest-run.sh" "$root/usr/local/sbin/nearfar-guest-run"
  cat >"$root/etc/systemd/system/nearfar-guest.service" <<'EOF'
[Unit]
Description=nearfar guest test runner (tests/kernel/guest-run.sh)
# Not after basic.target: the runner needs only udev and a writable root, and waiting for the
# rest of the boot costs ~5 s under TCG.
DefaultDependencies=no
After=systemd-udevd.service systemd-udev-trigger.service systemd-remount-fs.service
After=systemd-tmpfiles-setup.service local-fs.target
Wants=systemd-udevd.service
Conflicts=shutdown.target
Before=shutdown.target
# The console login comes only after the runner: in test mode the guest powers off first, in
# shell mode (run.sh --interactive) the setup is done by the time the prompt appears.
Before=getty.target serial-getty@ttyS0.service

[Service]
Type=oneshot
ExecStart=/usr/local/sbin/nearfar-guest-run
StandardOutput=journal+console
StandardError=journal+console
TimeoutStartSec=infinity

[Install]
WantedBy=multi-user.target
EOF
  mkdir -p "$root/etc/systemd/system/multi-user.target.wants"
  ln -sf /etc/systemd/system/nearfar-guest.service \
    "$root/etc/systemd/system/multi-user.target.wants/nearfar-guest.service"
  # A throwaway test VM: root without password, logged in automatically on the serial console.
  sed -i 's/^root:[^:]*:/root::/' "$root/etc/shadow"
  mkdir -p "$root/etc/systemd/system/serial-getty@ttyS0.service.d"
  cat >"$root/etc/systemd/system/serial-getty@ttyS0.service.d/autologin.conf" <<'EOF'
[Service]
ExecStart=
ExecStart=-/sbin/agetty --autologin root --noclear --keep-baud 115200,57600,38400,9600 %I $TERM
EOF
  rm -f "$root/etc/systemd/system/getty.target.wants/getty@tty1.service"
  for unit in apt-daily.timer apt-daily-upgrade.timer e2scrub_all.timer e2scrub_reap.service \
    fstrim.timer dpkg-db-backup.timer systemd-tmpfiles-clean.timer getty-static.service \
    systemd-timesyncd.service systemd-firstboot.service; do
    ln -sf /dev/null "$root/etc/systemd/system/$unit"
  done
  mkdir -p "$root/etc/systemd/journald.conf.d"
  printf '[Journal]\nStorage=volatile\n' >"$root/etc/systemd/journald.conf.d/nearfar.conf"
  echo nearfar-guest >"$root/etc/hostname"
  printf '127.0.0.1 localhost\n127.0.1.1 nearfar-guest\n' >"$root/etc/hosts"
  # A fixed machine id: otherwise every boot is a "first boot" that runs extra setup units.
  echo 6e6561726661726775657374696d6167 >"$root/etc/machine-id"
  echo '/dev/vda / ext4 rw,noatime 0 0' >"$root/etc/fstab"

  local kernels=("$root"/boot/vmlinuz-*) initrds=("$root"/boot/initrd.img-*)
  [ ${#kernels[@]} -eq 1 ] && [ -f "${kernels[0]}" ] || { echo "expected one kernel" >&2; return 1; }
  [ ${#initrds[@]} -eq 1 ] && [ -f "${initrds[0]}" ] || { echo "expected one initrd" >&2; return 1; }
  local kver=${kernels[0]##*/vmlinuz-}
  chroot "$root" modprobe -S "$kver" --show-depends -a "${required_modules[@]}" >/dev/null
  cp "${kernels[0]}" "$dest/vmlinuz"
  cp "${initrds[0]}" "$dest/initrd.img"
  echo "$kver" >"$dest/kernel-version"
  rm -rf "${root:?}"/boot/* "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/* \
    "$root"/var/log/*.log "$root"/usr/share/{doc,man,info,locale,lintian,bug}/* \
    "$root/etc/dpkg/dpkg.cfg.d/nearfar-slim"

  # mmdebstrap still has /proc, /sys and /dev mounted in the chroot; a plain (non-recursive) bind
  # mount shows the root file system without them.
  local stage="$dest/stage" used_mb size_mb status=0
  mkdir "$stage"
  mount --bind "$root" "$stage"
  # Free space for what the tests write (/tmp is on the root file system); the disk is booted
  # with snapshot=on, so nothing written in the guest survives.
  used_mb=$(du -sm "$stage" | cut -f1)
  size_mb=$((used_mb * 5 / 4 + 256))
  mkfs.ext4 -q -F -m 0 -L nearfar -d "$stage" "$dest/rootfs.ext4" "${size_mb}M" || status=$?
  umount "$stage"
  rmdir "$stage"
  echo "rootfs: ${used_mb} MB used, ${size_mb} MB image" >&2
  return $status
}

if [ "${1:-}" = "--customize" ]; then
  shift
  customize "$@"
  exit
fi

[ $# -eq 1 ] || { echo "usage: $0 OUT_DIR" >&2; exit 2; }
out=$1

key=$(cat "$here/build-image.sh" "$here/packages.txt" "$here/guest-run.sh" | sha256sum | cut -c1-16)
image="$out/$key"
complete() {
  [ -f "$image/complete" ] && [ -s "$image/vmlinuz" ] && [ -s "$image/initrd.img" ] &&
    [ -s "$image/rootfs.ext4" ]
}
if complete; then
  log "cached: $image"
  echo "$image"
  exit 0
fi

export PATH="$PATH:/usr/sbin:/sbin"
for tool in mmdebstrap mkfs.ext4; do
  command -v "$tool" >/dev/null || {
    log "$tool not found (scripts/setup-deps installs it)"
    exit 77
  }
done
mkdir -p "$out"
[ ! -e "$image" ] || rm -rf "$image" # incomplete leftover
tmp=$(mktemp -d "$out/.build-$key.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
mirror=${NEARFAR_DEBIAN_MIRROR:-http://deb.debian.org/debian}
security=${NEARFAR_DEBIAN_SECURITY:-http://deb.debian.org/debian-security}
packages=$(sed -e 's/#.*//' "$here/packages.txt" | awk 'NF { print $1 }' | paste -sd, -)

# Dropped at unpack time. Quoted: these are dpkg globs, not the host's files.
excludes=('/usr/share/doc/*' '/usr/share/man/*' '/usr/share/info/*' '/usr/share/locale/*'
  '/usr/share/lintian/*' '/usr/share/bug/*' '/usr/share/gdal/*' '/usr/share/proj/*'
  '/usr/share/poppler/*' '/lib/firmware/*' '/usr/lib/firmware/*'
  # OpenCV's core pulls in Mesa through libglx0; the tests never open a GL context.
  # LLVM (and its z3) are there only for Mesa's drivers.
  '/usr/lib/x86_64-linux-gnu/dri/*' '/usr/lib/x86_64-linux-gnu/libLLVM-15.so*'
  '/usr/lib/x86_64-linux-gnu/libz3.so*')
# The filters go into the chroot's dpkg configuration only after the Essential packages are in:
# given as --dpkgopt, mmdebstrap would also pipe every Essential package through its Python
# tar filter, which took 2.5 minutes here. The customize hook removes those packages' docs.
slim="$tmp/nearfar-slim" # no dot: dpkg ignores such names in dpkg.cfg.d
{
  for p in "${excludes[@]}"; do echo "path-exclude=$p"; done
  for prefix in /lib/modules /usr/lib/modules; do
    echo "path-exclude=$prefix/*/kernel/*"
    for m in "${keep_modules[@]}"; do
      case $m in
        *.ko) echo "path-include=$prefix/*/kernel/$m" ;;
        *) echo "path-include=$prefix/*/kernel/$m/*" ;;
      esac
    done
  done
} >"$slim"

# Only the modules the initrd needs to mount /dev/vda; MODULES=most makes it 6x larger.
setup_hook="mkdir -p \"\$1/etc/initramfs-tools/conf.d\" \"\$1/usr/share/initramfs-tools/modules.d\"
echo MODULES=list >\"\$1/etc/initramfs-tools/conf.d/nearfar\"
printf '%s\n' ${initrd_modules[*]} >\"\$1/usr/share/initramfs-tools/modules.d/nearfar\""
customize_hook="$(printf '%q' "$here/build-image.sh") --customize \"\$1\" $(printf '%q' "$tmp")"
# The .debs of the last build, so that a rebuild after editing these scripts downloads only what
# changed; replaced (not merged) each time, so it holds one image's worth.
debs="$out/debs"
mkdir -p "$debs"

log "building $image (bookworm from $mirror; takes 2-4 minutes)"
mkdir -p "$tmp/debs"
mmdebstrap_log="$tmp/mmdebstrap.log"
status=0
# force-unsafe-io: no fsync per file (3x faster here); a failed build is thrown away anyway.
mmdebstrap --variant=minbase --include="$packages" --dpkgopt=force-unsafe-io \
  --skip=download/empty --skip=essential/unlink \
  --setup-hook='mkdir -p "$1/var/cache/apt/archives"' \
  --setup-hook="sync-in $(printf '%q' "$debs") /var/cache/apt/archives/" \
  --setup-hook="$setup_hook" \
  --essential-hook="copy-in $(printf '%q' "$slim") /etc/dpkg/dpkg.cfg.d/" \
  --customize-hook="sync-out /var/cache/apt/archives $(printf '%q' "$tmp/debs")" \
  --customize-hook="$customize_hook" \
  bookworm /dev/null "deb $mirror bookworm main" "deb $mirror bookworm-updates main" \
  "deb $security bookworm-security main" 2>&1 </dev/null |
  tee "$mmdebstrap_log" |
  while IFS= read -r line; do
    case $line in
      I:* | W:* | E:* | rootfs:*) log "${line}" ;;
    esac
  done || status=$?
if [ "$status" -ne 0 ]; then
  if grep -qE 'Temporary failure resolving|Could not resolve|Failed to fetch|Unable to connect|Network is unreachable|Could not connect|Connection timed out' "$mmdebstrap_log"; then
    log "cannot reach the Debian mirror $mirror; last lines of the mmdebstrap log:"
    tail -5 "$mmdebstrap_log" >&2
    exit 77
  fi
  cp "$mmdebstrap_log" "$out/failed-build.log"
  log "mmdebstrap failed (exit $status); last lines of its log (all of it: $out/failed-build.log):"
  tail -30 "$mmdebstrap_log" >&2
  exit 1
fi

rm -rf "$debs"
mv "$tmp/debs" "$debs"
date -u +%FT%TZ >"$tmp/complete"
if ! mv -T "$tmp" "$image" 2>/dev/null; then
  # Another build of the same key finished first; use that one (the trap drops ours).
  complete || { log "cannot move the image into $image"; exit 1; }
else
  trap - EXIT
fi
# One image is enough; older keys are from earlier versions of these scripts. (A qemu still
# running from one keeps its open files.)
for old in "$out"/*; do
  name=${old##*/}
  if [[ $name =~ ^[0-9a-f]{16}$ ]] && [ "$name" != "$key" ] && [ -d "$old" ]; then
    log "removing the previous image $old"
    rm -rf "$old"
  fi
done
log "done: $image ($(du -sh "$image" | cut -f1) on disk, kernel $(cat "$image/kernel-version"))"
echo "$image"
