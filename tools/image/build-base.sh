#!/usr/bin/env bash
# tools/image/build-base.sh DEST DEBS_CACHE [PACKAGE...]
#
# The slow half of the robot image, cached apart from the nearfar package so that a new .deb
# costs a copy and a dpkg -i rather than a Debian install: DEST/tree, a Debian 12 tree made by
# mmdebstrap (--variant=minbase) with tools/image/packages.txt plus PACKAGE... (scripts/image
# passes the nearfar package's dependencies), the kernel and its initrd (MODULES=most), slimmed
# by tools/image/dpkg-slim, without docs, apt lists or downloaded packages. DEST must not exist;
# it is complete when DEST/complete exists. DEBS_CACHE keeps the downloaded packages for the
# next build. tools/image/build.sh turns a copy of the tree into the image.
# Progress on stderr. Exit status: 0 built; 77 the Debian mirror is unreachable; 1 failed.
# Environment: NEARFAR_DEBIAN_MIRROR, NEARFAR_DEBIAN_SECURITY override the mirrors.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log() { printf '[%4ds] image base: %s\n' "$SECONDS" "$*" >&2; }
dest=${1:?usage: build-base.sh DEST DEBS_CACHE [PACKAGE...]}
debs=${2:?usage: build-base.sh DEST DEBS_CACHE [PACKAGE...]}
shift 2
[ ! -e "$dest" ] || { log "$dest exists already"; exit 1; }
mkdir -p "$dest/debs" "$debs"

mirror=${NEARFAR_DEBIAN_MIRROR:-http://deb.debian.org/debian}
security=${NEARFAR_DEBIAN_SECURITY:-http://deb.debian.org/debian-security}
packages=$({ sed -e 's/#.*//' "$here/packages.txt" | awk 'NF { print $1 }'; printf '%s\n' "$@"; } |
  awk 'NF && !seen[$0]++' | paste -sd, -)
q() { printf '%q' "$1"; }
# The dpkg filters and the initramfs configuration go in after the Essential packages: as
# --dpkgopt, mmdebstrap would pipe every Essential package through its (slow) tar filter; and
# the kernel's postinst builds the initrd, so MODULES=most must be there before it runs.
essential_hook="cp $(q "$here/dpkg-slim") \"\$1/etc/dpkg/dpkg.cfg.d/nearfar-slim\" &&
  mkdir -p \"\$1/etc/initramfs-tools/conf.d\" &&
  cp $(q "$here/rootfs/etc/initramfs-tools/conf.d/nearfar") \"\$1/etc/initramfs-tools/conf.d/\""
# What the Essential packages unpacked before the filters were in place, and what apt leaves.
cleanup_hook='root=$1
  find "$root/usr/share/doc" -mindepth 2 ! -name copyright \( -type f -o -type l \) -delete
  rm -rf "$root"/usr/share/man/* "$root"/usr/share/info/* "$root"/usr/share/locale/* \
    "$root"/usr/share/lintian/* "$root"/usr/share/bug/* "$root"/boot/*.dpkg-bak \
    "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*.bin "$root"/var/cache/apt/archives/*.deb \
    "$root"/var/log/*.log "$root"/var/log/apt/* "$root"/tmp/*'

log "mmdebstrap: bookworm from $mirror ($(tr ',' '\n' <<<"$packages" | grep -c .) packages asked for; 3-12 minutes, most of it the initrd)"
status=0
# force-unsafe-io: no fsync per file (3x faster); a failed build is thrown away anyway.
mmdebstrap --variant=minbase --include="$packages" --dpkgopt=force-unsafe-io \
  --aptopt='Acquire::Retries "3"' \
  --skip=download/empty --skip=essential/unlink \
  --setup-hook='mkdir -p "$1/var/cache/apt/archives"' \
  --setup-hook="sync-in $(q "$debs") /var/cache/apt/archives/" \
  --essential-hook="$essential_hook" \
  --customize-hook="sync-out /var/cache/apt/archives $(q "$dest/debs")" \
  --customize-hook="$cleanup_hook" \
  bookworm "$dest/tree" "deb $mirror bookworm main" "deb $mirror bookworm-updates main" \
  "deb $security bookworm-security main" </dev/null 2>&1 |
  tee "$dest/mmdebstrap.log" |
  while IFS= read -r line; do
    case $line in
      I:* | W:* | E:*) printf '[%4ds] image base: %s\n' "$SECONDS" "$line" >&2 ;;
    esac
  done || status=$?
if [ "$status" -ne 0 ]; then
  if grep -qE 'Temporary failure resolving|Could not resolve|Failed to fetch|Unable to connect|Network is unreachable|Could not connect|Connection timed out' "$dest/mmdebstrap.log"; then
    log "cannot reach the Debian mirror $mirror; last lines of the mmdebstrap log:"
    tail -5 "$dest/mmdebstrap.log" >&2
    exit 77
  fi
  log "mmdebstrap failed (exit $status); last lines of $dest/mmdebstrap.log:"
  tail -30 "$dest/mmdebstrap.log" >&2
  exit 1
fi
# This build's packages replace the cache: it holds one image's worth.
rm -rf "$debs"
mv "$dest/debs" "$debs"
kernels=("$dest"/tree/boot/vmlinuz-*)
[ -f "${kernels[0]}" ] || { log "no kernel in the tree"; exit 1; }
log "base tree: $(du -sm "$dest/tree" | cut -f1) MB, kernel ${kernels[0]##*/vmlinuz-}, initrd $(du -h "$dest"/tree/boot/initrd.img-* | cut -f1)"
date -u +%FT%TZ >"$dest/complete"
