cmake_minimum_required(VERSION 3.25)
project(nearfar VERSION 0.1.0 LANGUAGES CXX)

# Firmware for an off-road robot: see README.md. One target per library folder;
# firmware/ is the only composition root.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(NEARFAR_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(NEARFAR_BUILD_TESTS "Build the unit, HIL and benchmark tests" ON)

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
add_subdirectory(hal)
add_subdirectory(firmware)
add_subdirectory(tools)

if(NEARFAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
