find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
include(GoogleTest)

# nearfar_test(NAME SOURCES... LIBS libs...): one GoogleTest binary, each TEST a CTest test.
function(nearfar_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main nearfar_warnings)
  target_compile_definitions(${name} PRIVATE
    NEARFAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" NEARFAR_BINARY_DIR="${PROJECT_BINARY_DIR}")
  # A GTEST_SKIP() is a visible SKIP in ctest's report, never a pass.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900
                       SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

add_subdirectory(unit)
add_subdirectory(hil)
add_subdirectory(bench)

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
