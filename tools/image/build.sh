#!/usr/bin/env bash
# tools/image/build.sh DEST BASE [--deb FILE] [--ssh-key FILE]
#
# Builds the nearfar robot image into the folder DEST (which must not exist yet; scripts/image
# calls this with a temporary name and renames it when complete) from a copy of the base tree
# BASE/tree (tools/image/build-base.sh): installs the nearfar package (dpkg -i; its dependencies
# are in the base), configures the tree (customize.sh) and assembles DEST/nearfar.img, a raw GPT
# disk image with
#   partition 1  ESP, 256 MiB FAT32: systemd-boot as EFI/BOOT/BOOTX64.EFI, its loader entry,
#                the kernel and the initrd (kernel-install layout, entry token "nearfar")
#   partition 2  root, ext4 (mkfs.ext4 -d of the tree), type "Linux root x86-64" of the
#                Discoverable Partitions Specification, grown to the card at the first boot
# plus DEST/kernel-version, manifest.txt (packages), partitions (sfdisk dump), root-offset.
# No loop devices and no mounts of the image: mkfs.ext4 -d, mkfs.vfat + mcopy on files, sfdisk
# on the image file, dd into place. (The tree gets /proc and /sys mounted for dpkg.)
# --deb FILE installs the nearfar package (without it: the image without nearfar, for
# developing the image alone). --ssh-key FILE: public keys for /root/.ssh/authorized_keys.
# Progress on stderr. Exit status: 0 built; 1 failed (the message says what).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log() { printf '[%4ds] image: %s\n' "$SECONDS" "$*" >&2; }
die() { log "$*"; exit 1; }

dest=${1:?usage: build.sh DEST BASE [--deb FILE] [--ssh-key FILE]}
base=${2:?usage: build.sh DEST BASE [--deb FILE] [--ssh-key FILE]}
shift 2
deb="" ssh_key=""
while [ $# -gt 0 ]; do
  case $1 in
    --deb) deb=${2:?--deb needs a file}; shift 2 ;;
    --ssh-key) ssh_key=${2:?--ssh-key needs a file}; shift 2 ;;
    *) die "unknown option $1" ;;
  esac
done
[ ! -e "$dest" ] || die "$dest exists already"
[ -f "$base/complete" ] || die "$base is not a complete base tree (tools/image/build-base.sh)"
mkdir -p "$dest"
export PATH="$PATH:/usr/sbin:/sbin"
export MTOOLS_SKIP_CHECK=1

esp_mib=256
uuid() { cat /proc/sys/kernel/random/uuid; }
esp_volid=$(od -An -N4 -tx4 /dev/urandom | tr -d ' \n' | tr a-f A-F)
{
  echo "ROOT_PARTUUID=$(uuid)"
  echo "ROOT_UUID=$(uuid)"
  echo "ESP_PARTUUID=$(uuid)"
  echo "DISK_GUID=$(uuid)"
  echo "ESP_VOLID=$esp_volid"
  echo "ESP_UUID=${esp_volid:0:4}-${esp_volid:4:4}"
  printf 'SSH_KEY=%q\n' "$ssh_key"
  printf 'NEARFAR_DEB=%q\n' "$deb"
} >"$dest/params"
# shellcheck source=/dev/null
. "$dest/params"

# A copy of the base tree, with the package installed (its dependencies are in the base:
# scripts/image put them there) and configured by customize.sh, with /proc and /sys mounted as
# a package's maintainer scripts expect them.
tree="$dest/tree"
log "copying the base tree"
cp -a "$base/tree" "$tree"
mounts=()
unmount_all() {
  local i
  for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do umount "${mounts[$i]}" 2>/dev/null || true; done
  mounts=()
}
trap unmount_all EXIT
mount -t proc proc "$tree/proc" && mounts+=("$tree/proc")
mount -t sysfs sysfs "$tree/sys" && mounts+=("$tree/sys")
# /dev: mmdebstrap made the basic device nodes in the tree; the host's /dev stays out of reach.
[ -c "$tree/dev/null" ] || die "$tree/dev/null is not a device node"
if [ -n "$deb" ]; then
  log "installing $(basename "$deb")"
  cp "$deb" "$tree/tmp/nearfar.deb"
  chroot "$tree" dpkg --force-unsafe-io -i /tmp/nearfar.deb >"$dest/dpkg.log" 2>&1 ||
    die "dpkg -i $(basename "$deb") failed in the image: $(tail -5 "$dest/dpkg.log")"
  rm "$tree/tmp/nearfar.deb"
fi
"$here/customize.sh" "$tree" "$dest" || die "customize.sh failed"
unmount_all
trap - EXIT
rm -rf "$tree"
[ -s "$dest/root.ext4" ] && [ -d "$dest/esp" ] || die "customize.sh left no root.ext4/esp"

log "ESP: ${esp_mib} MiB FAT32 with $(du -sh "$dest/esp" | cut -f1) of boot files"
mkfs.vfat -F 32 -n ESP -i "$ESP_VOLID" -C "$dest/esp.img" $((esp_mib * 1024)) >/dev/null
mcopy -s -p -m -i "$dest/esp.img" "$dest/esp"/* ::/
mdir -i "$dest/esp.img" -/ ::/ >"$dest/esp-files.txt"

root_mib=$(cat "$dest/root-size-mb")
esp_start=2048                                  # 1 MiB, sectors of 512 bytes
esp_sectors=$((esp_mib * 2048))
root_start=$((esp_start + esp_sectors))
root_sectors=$((root_mib * 2048))
# 1 MiB at the end for the backup GPT.
total_mib=$((1 + esp_mib + root_mib + 1))
img="$dest/nearfar.img"
truncate -s "${total_mib}M" "$img"
sfdisk --quiet --no-reread --no-tell-kernel "$img" <<EOF
label: gpt
label-id: $DISK_GUID
unit: sectors
first-lba: 2048
start=$esp_start, size=$esp_sectors, type=C12A7328-F81F-11D2-BA4B-00A0C93EC93B, uuid=$ESP_PARTUUID, name="ESP"
start=$root_start, size=$root_sectors, type=4F68BCE3-E8CD-4DB1-96E7-FBCAF984B709, uuid=$ROOT_PARTUUID, name="root-x86-64"
EOF
# conv=sparse keeps the file systems' unused blocks as holes: the image takes on disk (and
# bmaptool writes) only what is used.
dd if="$dest/esp.img" of="$img" bs=1M seek=1 conv=notrunc,sparse status=none
dd if="$dest/root.ext4" of="$img" bs=1M seek=$((1 + esp_mib)) conv=notrunc,sparse status=none
rm -rf "$dest/esp.img" "$dest/root.ext4" "$dest/esp"
sfdisk --dump "$img" >"$dest/partitions"
echo "$((root_start * 512))" >"$dest/root-offset"

# The assembled image, read back: both file systems where the partition table says.
e2fsck -fn "$img?offset=$((root_start * 512))" >"$dest/e2fsck.log" 2>&1 ||
  die "e2fsck of the root partition failed: $(tail -3 "$dest/e2fsck.log")"
mdir -i "$img@@$((esp_start * 512))" ::/EFI/BOOT/BOOTX64.EFI >/dev/null ||
  die "the ESP in the image has no EFI/BOOT/BOOTX64.EFI"
log "image: $(du -h --apparent-size "$img" | cut -f1) ($(du -h "$img" | cut -f1) used), kernel $(cat "$dest/kernel-version"), $(wc -l <"$dest/manifest.txt") packages"
