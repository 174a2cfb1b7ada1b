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
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(unit)
add_subdirectory(hil)
add_subdirectory(bench)
