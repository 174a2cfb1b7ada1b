# Google Benchmark binaries; scripts/bench runs them on the release build. CTest runs each
# once with a minimal time so that a broken benchmark fails scripts/test, not a later report.
file(GLOB NEARFAR_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src IN LISTS NEARFAR_BENCHES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE nearfar_sim nearfar_nav opencv::calib3d benchmark::benchmark nearfar_warnings)
  target_compile_definitions(${name} PRIVATE NEARFAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name}_smoke COMMAND ${name} --benchmark_min_time=0.01)
endforeach()
