# firmware/: the composition root. nearfar_firmware holds everything but main() so that tests
# can drive it in-process. rt/alloc_counter.cpp interposes malloc, so it goes only into
# executables that measure (nearfard), never into the library.
file(GLOB NEARFAR_FIRMWARE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/rt/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/shell/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/service/*.cpp)
list(REMOVE_ITEM NEARFAR_FIRMWARE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/rt/alloc_counter.cpp)
add_library(nearfar_firmware ${NEARFAR_FIRMWARE_SOURCES})
target_include_directories(nearfar_firmware PUBLIC ${PROJECT_SOURCE_DIR})
# libcrypt (libxcrypt, from libc6-dev): the shell's unlock password is checked against a crypt(5)
# hash in the config, never stored in clear.
target_link_libraries(nearfar_firmware PUBLIC nearfar_sim nearfar_nav nearfar_replay nearfar_hal_linux crypt PRIVATE nearfar_warnings)

target_compile_definitions(nearfar_firmware PRIVATE NEARFAR_VERSION="${PROJECT_VERSION}")

add_executable(nearfard main.cpp rt/alloc_counter.cpp)
target_link_libraries(nearfard PRIVATE nearfar_firmware nearfar_warnings)
install(TARGETS nearfard RUNTIME DESTINATION bin)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/hal/sim/worlds/ DESTINATION share/nearfar/worlds FILES_MATCHING PATTERN "*.yaml")
install(FILES config/nearfar.yaml DESTINATION share/nearfar)
# FAR-OD's trained models, whichever the tree holds under nav/ or firmware/ (none yet:
# the FAR-OD issue adds them; tests/data's fixtures are not models). CONFIGURE_DEPENDS: the next
# build sees a model added.
file(GLOB_RECURSE NEARFAR_MODELS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/nav/*.onnx
     ${PROJECT_SOURCE_DIR}/firmware/*.onnx)
if(NEARFAR_MODELS)
  install(FILES ${NEARFAR_MODELS} DESTINATION share/nearfar/models)
endif()
