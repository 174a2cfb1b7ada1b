# Offline helpers.
add_executable(nearfar-tool nearfar_tool/main.cpp nearfar_tool/stereo_command.cpp)
target_link_libraries(nearfar-tool PRIVATE nearfar_nav nearfar_warnings)
install(TARGETS nearfar-tool RUNTIME DESTINATION bin)
