# hal/: device interfaces (header-only apart from the clock) and their backends.
add_library(nearfar_hal clock.cpp)
target_include_directories(nearfar_hal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nearfar_hal PUBLIC nearfar_core Threads::Threads PRIVATE nearfar_warnings)

# hal/sim: the simulated robot (HIL mock). Sources are globbed so a new file needs no list edit.
file(GLOB NEARFAR_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp)
add_library(nearfar_sim ${NEARFAR_SIM_SOURCES})
target_link_libraries(nearfar_sim PUBLIC nearfar_hal nearfar_drivers opencv::imgcodecs PRIVATE nearfar_warnings)
target_compile_definitions(nearfar_sim PRIVATE
  NEARFAR_WORLDS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/sim/worlds"
  NEARFAR_WORLDS_INSTALL_DIR="${CMAKE_INSTALL_PREFIX}/share/nearfar/worlds")
# The renderer's inner loops are hot even in the sanitised dev build that scripts/test uses.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/sim/renderer.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/sim/raycast.cpp ${CMAKE_CURRENT_SOURCE_DIR}/sim/texture.cpp
  PROPERTIES COMPILE_OPTIONS "$<$<CONFIG:Debug>:-O2>")

# hal/replay: a recorded log played back through the HAL (firmware/recorder writes the logs).
file(GLOB NEARFAR_REPLAY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/replay/*.cpp)
add_library(nearfar_replay ${NEARFAR_REPLAY_SOURCES})
target_link_libraries(nearfar_replay PUBLIC nearfar_hal opencv::imgcodecs PRIVATE nearfar_warnings)

# hal/linux: the real robot's devices, binding drivers/ to the HAL interfaces.
file(GLOB NEARFAR_LINUX_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/linux/*.cpp)
if(NEARFAR_LINUX_SOURCES)
  add_library(nearfar_hal_linux ${NEARFAR_LINUX_SOURCES})
  target_link_libraries(nearfar_hal_linux PUBLIC nearfar_hal nearfar_drivers nearfar_nav PRIVATE nearfar_warnings)
endif()
