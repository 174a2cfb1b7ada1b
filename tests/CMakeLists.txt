find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
include(GoogleTest)

# nearfar_test(NAME SOURCES... LIBS libs... [LABEL label]): one GoogleTest binary, each TEST a
# CTest test.
function(nearfar_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main nearfar_warnings)
  target_compile_definitions(${name} PRIVATE
    NEARFAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" NEARFAR_BINARY_DIR="${PROJECT_BINARY_DIR}")
  # A GTEST_SKIP() is a visible SKIP in ctest's report, never a pass. The label is the folder
  # (unit, hil) unless one is given (one only: gtest_discover_tests splits a list value):
  # scripts/cross-build chooses by it which tests run under qemu-user.
  get_filename_component(_kind ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  if(T_LABEL)
    set(_kind ${T_LABEL})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 LABELS ${_kind}
                       SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

add_subdirectory(unit)
add_subdirectory(hil)
add_subdirectory(bench)

# Both check the build on this host, so neither applies to a cross build: the guest is x86-64, and
# the units are the same for every architecture (the native build checks them).
if(CMAKE_CROSSCOMPILING)
  return()
endif()

# tests/kernel: the drivers against real vcan and vivid in a QEMU guest, in one boot (run.sh
# exits 77 = SKIP when qemu/mmdebstrap or the Debian mirror are not available).
add_test(NAME kernel_guest
         COMMAND ${PROJECT_SOURCE_DIR}/tests/kernel/run.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR}/tests/kernel/tests.txt)
set_tests_properties(kernel_guest PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1800)

# scripts/check-systemd: systemd-analyze verify on both units (against the binaries built here)
# and nearfar.service's security exposure (<= 2.0); exit 77 = SKIP without systemd-analyze.
add_test(NAME check_systemd COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-systemd ${PROJECT_BINARY_DIR})
set_tests_properties(check_systemd PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

# tools/farod_train: the offline trainer of FAR-OD's feature CNN (PyTorch from Debian's
# python3-torch; exit 77 = SKIP when /usr/bin/python3 cannot import torch). Two processes: one
# test runs the trainer under torchrun with two ranks.
add_test(NAME farod_train
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/farod_train/test_farod_train.py)
set_tests_properties(farod_train PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 PROCESSORS 2)
