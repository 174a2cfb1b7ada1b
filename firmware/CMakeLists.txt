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
# FAR-OD's shipped model: the feature network and the online classifier's defaults trained with
# it (nav/farod/models, made by scripts/farod-model; its command.txt, curve.png and meta.json
# say how). The installed /etc/nearfar/nearfar.yaml points at /usr/share/nearfar/models
# (cmake/deb/make-etc-config.cmake).
install(FILES ${PROJECT_SOURCE_DIR}/nav/farod/models/farod_net.onnx
              ${PROJECT_SOURCE_DIR}/nav/farod/models/farod_defaults.yaml
        DESTINATION share/nearfar/models)
