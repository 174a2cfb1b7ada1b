# Offline helpers.
# can-up reads the robot configuration (nearfar_firmware; hash-password uses its
# shell/password.cpp) and sets up the CAN link
# (nearfar_drv_can, which brings libsocketcan along; can_command.cpp also calls it directly).
# farod-extract replays logs (nearfar_replay, through nearfar_firmware) into FAR-OD's stages.
add_executable(nearfar-tool nearfar_tool/main.cpp nearfar_tool/stereo_command.cpp
               nearfar_tool/scip_command.cpp nearfar_tool/can_command.cpp
               nearfar_tool/password_command.cpp nearfar_tool/farod_extract_command.cpp)
target_link_libraries(nearfar-tool PRIVATE nearfar_nav nearfar_drv_hokuyo nearfar_firmware
                      nearfar_drv_can nearfar_warnings)
install(TARGETS nearfar-tool RUNTIME DESTINATION bin)
# The URG-04LX emulator as a program: a pty speaking SCIP 2.0 in real time, for bench tests.
add_executable(nearfar-urg-emulator urg_emulator/main.cpp)
target_link_libraries(nearfar-urg-emulator PRIVATE nearfar_drv_hokuyo nearfar_warnings)
install(TARGETS nearfar-urg-emulator RUNTIME DESTINATION bin)
# CiA 402 drives on a SocketCAN interface, in real time (bench tests, the tests/kernel guest).
add_executable(nearfar-drive-emulator drive_emulator/main.cpp)
target_link_libraries(nearfar-drive-emulator PRIVATE nearfar_drv_can nearfar_warnings)
install(TARGETS nearfar-drive-emulator RUNTIME DESTINATION bin)
