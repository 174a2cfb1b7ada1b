# systemd/: the robot computer's service files (README.md). The destinations are relative to
# CMAKE_INSTALL_PREFIX; with /usr (a Debian package, or `cmake --install` on the robot) they are
# where Debian 12's systemd, udev, systemd-sysusers and systemd-tmpfiles look (merged /usr:
# /usr/lib/systemd/system is /lib/systemd/system). The units run /usr/bin/nearfard and
# /usr/bin/nearfar-tool, so another prefix installs units that point at /usr/bin regardless.
if(NOT CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  message(STATUS "systemd/: the units expect /usr/bin/nearfard; CMAKE_INSTALL_PREFIX is "
                 "${CMAKE_INSTALL_PREFIX} (use -DCMAKE_INSTALL_PREFIX=/usr on the robot)")
endif()
install(FILES nearfar.service nearfar-can.service DESTINATION lib/systemd/system)
install(FILES 60-nearfar.rules DESTINATION lib/udev/rules.d)
install(FILES nearfar.sysusers DESTINATION lib/sysusers.d RENAME nearfar.conf)
install(FILES nearfar.tmpfiles DESTINATION lib/tmpfiles.d RENAME nearfar.conf)
# The units' Documentation= points here.
install(FILES README.md DESTINATION share/doc/nearfar/systemd)
