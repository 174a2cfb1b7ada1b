# One binary per test_*.cpp (a test file per unit of code); each TEST becomes a CTest test.
file(GLOB NEARFAR_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
# Label "unit-deadline" (`ctest -L unit` runs them, `-L '^unit$'` does not): tests whose outcome depends on how fast this CPU computes. The control loop in
# lockstep delays each command by its measured compute time and stops when a cycle breaches the
# budget, so these count cycles and frames that a CPU ten times slower does not reach; the power
# cut test races the recorder's syncs against the wall clock. They run natively (scripts/test);
# under qemu-user, an emulator some 10-30x slower than the board, they would test the
# emulator's speed, so scripts/cross-build leaves them out (toolchains/README.md).
set(NEARFAR_DEADLINE_TESTS test_control_loop test_operator_loop test_recorder_power_cut)
# The block matcher's tests build it from source, so that a sanitised build checks it with the
# sanitisers on: the library's copy is uninstrumented there (nav/CMakeLists.txt). The archive's
# copy is then never pulled in, since these objects define every symbol it would.
set(NEARFAR_BLOCK_MATCHER_TESTS test_block_matcher test_stereo_middlebury)
foreach(src IN LISTS NEARFAR_UNIT_TESTS)
  get_filename_component(name ${src} NAME_WE)
  set(_label unit)
  if(name IN_LIST NEARFAR_DEADLINE_TESTS)
    set(_label unit-deadline)
  endif()
  if(name IN_LIST NEARFAR_BLOCK_MATCHER_TESTS)
    list(APPEND src ${PROJECT_SOURCE_DIR}/nav/stereo/block_matcher.cpp)
  endif()
  nearfar_test(${name} SOURCES ${src} LIBS nearfar_firmware nearfar_nav nearfar_drivers opencv::calib3d
               LABEL ${_label})
endforeach()
