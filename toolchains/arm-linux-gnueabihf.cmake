# Cross-building nearfar for 32-bit ARM Linux, hard-float (Debian armhf: Cortex-A7/A8/A9, or a
# 64-bit board running a 32-bit OS). Debian 12: g++-arm-linux-gnueabihf, the sysroot of
# `scripts/setup-deps --arch armhf`, the tests under qemu-arm-static. Usage:
# scripts/cross-build armhf, or
#   cmake -G Ninja -B build/cross-armhf --toolchain toolchains/arm-linux-gnueabihf.cmake
# The compiler's default is Debian's armhf baseline: ARMv7-A, Thumb-2, VFPv3-D16, no NEON (as
# Debian's own OpenCV); add -DCMAKE_CXX_FLAGS=-mfpu=neon for a board known to have NEON.
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(NEARFAR_TRIPLET arm-linux-gnueabihf)
set(NEARFAR_DEBIAN_ARCH armhf)
set(NEARFAR_QEMU qemu-arm-static)
include(${CMAKE_CURRENT_LIST_DIR}/debian-cross.cmake)
