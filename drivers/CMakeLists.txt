# drivers/: one library per device folder: a pure codec (unit-tested, fuzzed) plus thin Linux
# I/O. They depend on nav/core only (types, the YAML reader); hal/linux binds them to the HAL.
add_library(nearfar_drivers INTERFACE)
foreach(dev serial hokuyo can v4l2)
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dev}/*.cpp)
  if(_src)
    add_library(nearfar_drv_${dev} ${_src})
    target_link_libraries(nearfar_drv_${dev} PUBLIC nearfar_core PRIVATE nearfar_warnings)
    target_include_directories(nearfar_drv_${dev} PUBLIC ${PROJECT_SOURCE_DIR})
    target_link_libraries(nearfar_drivers INTERFACE nearfar_drv_${dev})
  endif()
endforeach()

# The two system libraries the Linux I/O needs (Debian: libsocketcan-dev, libv4l-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SOCKETCAN REQUIRED IMPORTED_TARGET libsocketcan)
pkg_check_modules(LIBV4L2 REQUIRED IMPORTED_TARGET libv4l2)
if(TARGET nearfar_drv_can)
  target_link_libraries(nearfar_drv_can PRIVATE PkgConfig::SOCKETCAN)
endif()
if(TARGET nearfar_drv_v4l2)
  target_link_libraries(nearfar_drv_v4l2 PUBLIC opencv::imgproc PRIVATE PkgConfig::LIBV4L2)
endif()
