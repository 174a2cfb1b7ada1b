# Cross-building nearfar for 64-bit ARM Linux (Debian arm64: Cortex-A53/A55/A72/A76 boards).
# Debian 12: g++-aarch64-linux-gnu, the sysroot of `scripts/setup-deps --arch arm64`, the tests
# under qemu-aarch64-static. Usage: scripts/cross-build aarch64, or
#   cmake -G Ninja -B build/cross-aarch64 --toolchain toolchains/aarch64-linux-gnu.cmake
# The arm64 baseline (ARMv8-A) includes NEON (Advanced SIMD), so no -march is needed.
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(NEARFAR_TRIPLET aarch64-linux-gnu)
set(NEARFAR_DEBIAN_ARCH arm64)
set(NEARFAR_QEMU qemu-aarch64-static)
include(${CMAKE_CURRENT_LIST_DIR}/debian-cross.cmake)
