# firmware/: the composition root. nearfar_firmware holds everything but main() so that tests
# can drive it in-process.
add_library(nearfar_firmware options.cpp robot_config.cpp scripted_drive.cpp report.cpp)
target_include_directories(nearfar_firmware PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nearfar_firmware PUBLIC nearfar_sim PRIVATE nearfar_warnings)

add_executable(nearfard main.cpp)
target_link_libraries(nearfard PRIVATE nearfar_firmware nearfar_warnings)
install(TARGETS nearfard RUNTIME DESTINATION bin)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/hal/sim/worlds/ DESTINATION share/nearfar/worlds FILES_MATCHING PATTERN "*.yaml")
install(FILES config/nearfar.yaml DESTINATION share/nearfar)
