# What the two toolchain files share: Debian 12's cross compiler for NEARFAR_TRIPLET, the
# target's libraries from a sysroot made by `scripts/setup-deps --arch NEARFAR_DEBIAN_ARCH`, and
# qemu-user as the emulator through which CMake and CTest run what was built (README.md here).
#
# The including file sets CMAKE_SYSTEM_PROCESSOR, NEARFAR_TRIPLET, NEARFAR_DEBIAN_ARCH and
# NEARFAR_QEMU. The sysroot: -DNEARFAR_SYSROOT=DIR, else $NEARFAR_SYSROOT, else
# ${NEARFAR_CACHE:-$HOME/.cache/nearfar}/sysroot-ARCH (where setup-deps puts it).

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_C_COMPILER ${NEARFAR_TRIPLET}-gcc)
set(CMAKE_CXX_COMPILER ${NEARFAR_TRIPLET}-g++)
# Debian's multiarch layout inside the sysroot: /usr/lib/<triplet>, /usr/lib/<triplet>/cmake,
# /usr/lib/<triplet>/pkgconfig.
set(CMAKE_LIBRARY_ARCHITECTURE ${NEARFAR_TRIPLET})

if(NOT NEARFAR_SYSROOT)
  if(DEFINED ENV{NEARFAR_SYSROOT})
    set(NEARFAR_SYSROOT "$ENV{NEARFAR_SYSROOT}")
  elseif(DEFINED ENV{NEARFAR_CACHE})
    set(NEARFAR_SYSROOT "$ENV{NEARFAR_CACHE}/sysroot-${NEARFAR_DEBIAN_ARCH}")
  else()
    set(NEARFAR_SYSROOT "$ENV{HOME}/.cache/nearfar/sysroot-${NEARFAR_DEBIAN_ARCH}")
  endif()
endif()
if(NOT EXISTS "${NEARFAR_SYSROOT}/.nearfar-sysroot")
  message(FATAL_ERROR "NEARFAR_SYSROOT=${NEARFAR_SYSROOT}: no ${NEARFAR_DEBIAN_ARCH} sysroot there "
                      "(make it with: scripts/setup-deps --arch ${NEARFAR_DEBIAN_ARCH})")
endif()
set(NEARFAR_SYSROOT "${NEARFAR_SYSROOT}" CACHE PATH "The ${NEARFAR_DEBIAN_ARCH} sysroot (scripts/setup-deps --arch ${NEARFAR_DEBIAN_ARCH})")
# try_compile projects read this file again and need the same sysroot.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES NEARFAR_SYSROOT)

set(CMAKE_SYSROOT "${NEARFAR_SYSROOT}")
# Libraries, headers and CMake packages only from the sysroot, never the host's; programs
# (pkg-config, the compilers' helpers) only from the host.
set(CMAKE_FIND_ROOT_PATH "${NEARFAR_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
# drivers/ finds libsocketcan and libv4l2 with pkg-config: the target's .pc files only (LIBDIR
# replaces the host's default path; FindPkgConfig prefixes the results with CMAKE_SYSROOT).
set(ENV{PKG_CONFIG_LIBDIR}
    "${NEARFAR_SYSROOT}/usr/lib/${NEARFAR_TRIPLET}/pkgconfig:${NEARFAR_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${NEARFAR_SYSROOT}")

# gtest_discover_tests (at build time) and every CTest test run the ARM binaries through this.
# qemu-run starts qemu-user with -L SYSROOT and, where the kernel lets it, registers qemu-user
# for ARM ELF files in a private binfmt_misc so that programs a test starts run too (qemu-run).
set(CMAKE_CROSSCOMPILING_EMULATOR "${CMAKE_CURRENT_LIST_DIR}/qemu-run;${NEARFAR_QEMU};${NEARFAR_SYSROOT}")

