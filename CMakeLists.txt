cmake_minimum_required(VERSION 3.25)
project(nearfar VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Firmware for an off-road mobile robot: near-to-far stereo navigation")

# Firmware for an off-road robot: see README.md. One target per library folder;
# firmware/ is the only composition root.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(NEARFAR_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(NEARFAR_BUILD_TESTS "Build the unit, HIL and benchmark tests" ON)
option(NEARFAR_FUZZ "Build the libFuzzer targets in tests/fuzz (Clang only; see scripts/fuzz)" OFF)
# The x86-64 instruction level of our code (not of Debian's libraries). x86-64-v2 (SSE4.2,
# every x86 CPU since 2009, every x86 single-board computer) gives the block matcher the 128-bit
# blends and unsigned minima that ARM's NEON has and SSE2 lacks; "" = the compiler's default.
set(NEARFAR_X86_64_LEVEL "x86-64-v2" CACHE STRING "-march for x86-64 builds (empty: compiler default)")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$" AND NEARFAR_X86_64_LEVEL)
  add_compile_options(-march=${NEARFAR_X86_64_LEVEL})
endif()
# No fused multiply-add contraction: GCC fuses a * b + c wherever the target has FMA (every
# arm64, x86-64-v3), which moves results by an ulp, so a map cell's edge or a plan's tie would
# differ between the robot's ARM board and the x86 machine its tests and replays run on.
add_compile_options(-ffp-contract=off)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NearfarOpenCV REQUIRED)   # cmake/FindNearfarOpenCV.cmake: Debian's narrow -dev packages

# Warnings apply to our code only; OpenCV and Eigen come in as SYSTEM includes.
add_library(nearfar_warnings INTERFACE)
target_compile_options(nearfar_warnings INTERFACE -Wall -Wextra -Werror -Wshadow -Wnon-virtual-dtor)
# GCC 12 reports false -Wrestrict positives inside libstdc++'s std::string at -O3 (GCC PR 105329).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(nearfar_warnings INTERFACE -Wno-restrict)
endif()
if(NEARFAR_SANITIZE)
  target_compile_options(nearfar_warnings INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(nearfar_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(nav)
add_subdirectory(drivers)
add_subdirectory(hal)
add_subdirectory(firmware)
add_subdirectory(tools)

if(NEARFAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(NEARFAR_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
add_subdirectory(systemd)
# The Debian package (cpack -G DEB, scripts/package); last, so that it sees every install rule.
include(NearfarPackaging)
