#!/usr/bin/env bash
# tools/image/customize.sh ROOT WORK — called by tools/image/build.sh.
#
# ROOT is the Debian tree with the nearfar package installed (/proc, /sys and /dev mounted in
# it), WORK the build's folder, with WORK/params (ROOT_PARTUUID, ROOT_UUID, ESP_UUID, SSH_KEY) that
# build.sh wrote. Configures the tree as the robot computer's root file system (tools/image/
# README.md says what and why), stages the ESP's contents in WORK/esp (systemd-boot, its loader
# entry, the kernel and initrd), and makes the root file system WORK/root.ext4 with mkfs.ext4 -d.
# Writes WORK/kernel-version and WORK/manifest.txt (the installed packages).
# Exit status: 0 done; 1 anything failed (the message says what).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root=${1:?usage: customize.sh ROOT WORK}
work=${2:?usage: customize.sh ROOT WORK}
# shellcheck source=/dev/null
. "$work/params"
log() { printf '[%4ds] customize: %s\n' "$SECONDS" "$*" >&2; }
die() { log "$*"; exit 1; }

# Modules that must resolve in the slimmed module tree (tools/image/dpkg-slim): boot storage and
# file systems, then what the robot's devices need. A module dropped by an edit of dpkg-slim
# fails the build here rather than on the robot.
required_modules=(
  ahci ata_piix nvme virtio_blk virtio_scsi virtio_pci sd_mod usb-storage uas xhci_pci ehci_pci
  mmc_block sdhci_pci sdhci_acpi rtsx_pci_sdmmc ext4 vfat nls_cp437 nls_ascii crc32c_generic
  efivarfs autofs4 usbhid hid_generic
  can can-raw can-dev vcan gs_usb peak_usb kvaser_usb slcan
  cdc-acm ftdi_sio cp210x pl2303 ch341 uvcvideo
  e1000e igb igc r8169 dwmac-intel alx r8152 asix ax88179_178a cdc_ether
  iTCO_wdt sp5100_tco i6300esb i2c-dev i2c-i801 coretemp k10temp
)

log "configuring the tree"
cp -r --no-preserve=ownership "$here/rootfs/." "$root/"
echo "root=PARTUUID=$ROOT_PARTUUID rw console=tty0 console=ttyS0,115200 panic=10 quiet" \
  >"$root/etc/kernel/cmdline"
cat >"$root/etc/fstab" <<EOF
# <file system>             <mount point> <type> <options>                                   <dump> <pass>
# The root partition grows to the card at the first boot (/etc/repart.d, x-systemd.growfs).
PARTUUID=$ROOT_PARTUUID  /          ext4  rw,noatime,x-systemd.growfs                 0 1
# The ESP: systemd-boot, the loader entries, kernels and initrds (kernel-install puts new ones
# here). Mounted when first used (apt's kernel hooks, bootctl), so the boot never waits for it
# and a damaged ESP cannot keep the robot from starting the system it already runs.
UUID=$ESP_UUID                             /boot/efi  vfat  umask=0077,noatime,noauto,x-systemd.automount,x-systemd.idle-timeout=120  0 2
EOF

# root: locked ('*', no password can match). A robot image with a known root password is a
# way into every robot flashed from it; access is by ssh key (or by editing the card first).
awk -F: -v OFS=: '$1 == "root" { $2 = "*" } { print }' "$root/etc/shadow" >"$root/etc/shadow.new"
cat "$root/etc/shadow.new" >"$root/etc/shadow"
rm "$root/etc/shadow.new"
if [ -n "${SSH_KEY:-}" ]; then
  install -d -m 0700 "$root/root/.ssh"
  install -m 0600 "$SSH_KEY" "$root/root/.ssh/authorized_keys"
fi
# Per-robot identity is made at the first boot, never carried by the image: ssh host keys (the
# ssh.service drop-in makes them), the machine id (empty = first boot: systemd makes one; DHCP
# client ids and the journal's file names derive from it) and the random seed.
rm -f "$root"/etc/ssh/ssh_host_*
: >"$root/etc/machine-id"
rm -f "$root/var/lib/dbus/machine-id" "$root/var/lib/systemd/random-seed"
ln -sfn ../run/systemd/resolve/stub-resolv.conf "$root/etc/resolv.conf"

# Units. The serial console gets a getty (ttyS0 is also the kernel's console=); ttyS1 is the
# diagnostics shell's UART and nothing else may open it. systemd-firstboot would ask for a
# locale and a time zone on the console at the first boot, and nobody answers on a robot.
mkdir -p "$root/etc/systemd/system/getty.target.wants"
ln -sfn /lib/systemd/system/serial-getty@.service \
  "$root/etc/systemd/system/getty.target.wants/serial-getty@ttyS0.service"
ln -sfn /dev/null "$root/etc/systemd/system/serial-getty@ttyS1.service"
ln -sfn /dev/null "$root/etc/systemd/system/systemd-firstboot.service"
# e2scrub checks ext4 on LVM snapshots; there is no LVM here, and at boot it only costs CPU.
ln -sfn /dev/null "$root/etc/systemd/system/e2scrub_reap.service"
ln -sfn /dev/null "$root/etc/systemd/system/e2scrub_all.timer"
chroot "$root" systemctl enable systemd-networkd.service systemd-resolved.service \
  systemd-timesyncd.service ssh.service >/dev/null 2>&1 || die "systemctl enable failed"
for unit in nearfar.service nearfar-can.service; do
  [ -e "$root/lib/systemd/system/$unit" ] || [ -e "$root/usr/lib/systemd/system/$unit" ] ||
    [ -z "${NEARFAR_DEB:-}" ] || die "the nearfar package installed no $unit"
done
if [ -n "${NEARFAR_DEB:-}" ]; then
  chroot "$root" systemctl is-enabled --quiet nearfar.service ||
    die "nearfar.service is not enabled after installing the package (its postinst should)"
  grep -q '^nearfar:' "$root/etc/passwd" || die "the package's postinst made no user nearfar"
fi

log "kernel, initrd and the ESP"
kernels=("$root"/boot/vmlinuz-*)
[ ${#kernels[@]} -eq 1 ] && [ -f "${kernels[0]}" ] || die "expected one kernel in /boot: ${kernels[*]}"
kver=${kernels[0]##*/vmlinuz-}
[ -f "$root/boot/initrd.img-$kver" ] || die "no initrd for kernel $kver"
chroot "$root" modprobe -S "$kver" --show-depends -a "${required_modules[@]}" >/dev/null ||
  die "a required kernel module is missing from the slimmed tree (tools/image/dpkg-slim)"
echo "$kver" >"$work/kernel-version"
esp_root="$root/boot/efi"
rm -rf "$esp_root"
mkdir -p "$esp_root"
# A mount point as on the robot: kernel-install writes the entry's paths relative to the file
# system BOOT_ROOT is on, and on the tree's root file system they would start with /boot/efi.
mount -t tmpfs -o mode=0700 nearfar-esp "$esp_root"
trap 'umount "$esp_root" 2>/dev/null || true' EXIT
mkdir -p "$esp_root/EFI/BOOT" "$esp_root/EFI/systemd" "$esp_root/loader/entries"
efi="$root/usr/lib/systemd/boot/efi/systemd-bootx64.efi"
[ -f "$efi" ] || die "$efi missing (package systemd-boot-efi)"
# The removable-media path is what firmware with empty boot variables (a new board, OVMF)
# starts; EFI/systemd/ is where `bootctl update` looks on the robot.
cp "$efi" "$esp_root/EFI/BOOT/BOOTX64.EFI"
cp "$efi" "$esp_root/EFI/systemd/systemd-bootx64.efi"
# editor no: the boot menu must not allow init=/bin/sh, which would bypass the locked root.
printf 'timeout 0\ndefault nearfar-*\neditor no\nconsole-mode keep\n' \
  >"$esp_root/loader/loader.conf"
echo type1 >"$esp_root/loader/entries.srel"
mkdir "$esp_root/nearfar"
# The same command that puts an apt-upgraded kernel into the ESP on the robot, so the image's
# entry looks exactly like the later ones (and kernel-install remove finds it).
chroot "$root" kernel-install add "$kver" "/boot/vmlinuz-$kver" >&2 ||
  die "kernel-install add $kver failed"
entry="$esp_root/loader/entries/nearfar-$kver.conf"
[ -f "$entry" ] || die "kernel-install wrote no $entry: $(find "$esp_root" -type f | paste -sd' ')"
grep -q "^options .*root=PARTUUID=$ROOT_PARTUUID" "$entry" || die "$entry has no root= option"
grep -qE "^linux +/nearfar/$kver/linux\$" "$entry" || die "$entry: linux is not /nearfar/$kver/linux"
grep -qE "^initrd +/nearfar/$kver/initrd" "$entry" || die "$entry: no initrd in /nearfar/$kver/"
log "loader entry: $(grep -E '^(linux|initrd|options)' "$entry" | paste -sd' ')"
rm -rf "$work/esp"
cp -r "$esp_root" "$work/esp"
umount "$esp_root"
trap - EXIT

chroot "$root" dpkg-query -W -f '${Package} ${Version}\n' >"$work/manifest.txt"
rm -rf "$root"/var/log/*.log "$root"/var/log/apt/* "$root"/tmp/*

# build.sh has /proc, /sys and /dev mounted in the tree; a plain (non-recursive) bind mount
# shows the root file system without them.
stage="$work/stage"
mkdir "$stage"
mount --bind "$root" "$stage"
status=0
used_mb=$(du -sm "$stage" | cut -f1)
# Room for the first boot (journal, ssh host keys) even if growing fails; it grows to the card.
size_mb=$((used_mb * 11 / 10 + 256))
log "root file system: ${used_mb} MB of files in a ${size_mb} MB ext4"
# -b 4096 -T default: the small-file-system defaults (1 KiB blocks, many inodes) would follow the
# file system when it grows to the card. The GDT reserve lets it grow online to 1024x.
mkfs.ext4 -q -F -b 4096 -T default -L nearfar-root -U "$ROOT_UUID" -d "$stage" \
  "$work/root.ext4" "${size_mb}M" || status=$?
umount "$stage"
rmdir "$stage"
[ "$status" -eq 0 ] || die "mkfs.ext4 failed (exit $status)"
echo "$size_mb" >"$work/root-size-mb"
