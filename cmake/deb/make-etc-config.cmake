# cmake -DIN=firmware/config/nearfar.yaml -DOUT=FILE -P cmake/deb/make-etc-config.cmake
#
# Writes the copy of the documented default configuration that the Debian package installs as
# /etc/nearfar/nearfar.yaml. The source file keeps the kernel's names (/dev/video0, /dev/ttyACM0)
# because the HIL tests and scripts/sim read it as is; on the robot those names move whenever a
# device is replugged or enumerated in another order, so the installed copy names the stable
# links that systemd/60-nearfar.rules makes. Every replacement must match exactly once: if the
# source file's devices: section is reworded, this fails instead of silently shipping the old
# names. FAR-OD's model paths, relative to the source tree's config, become the installed
# models' absolute paths.
cmake_minimum_required(VERSION 3.25)
if(NOT IN OR NOT OUT)
  message(FATAL_ERROR "make-etc-config.cmake: pass -DIN=<nearfar.yaml> -DOUT=<output file>")
endif()
file(READ "${IN}" text)

# Each entry: the start of a source line (the key and the kernel's name), then the whole line
# that replaces it. The comments are rewritten too: the source's advice (use a stable name) is
# what the replacement does.
set(pairs
  "    left: /dev/video0"
  "    left: /dev/nearfar-camera-left    # 60-nearfar.rules: set the cameras' ID_PATHs there ..."
  "    right: /dev/video2"
  "    right: /dev/nearfar-camera-right  # ... or \"\" for one side-by-side device (both eyes in one frame)"
  "    path: /dev/ttyACM0"
  "    path: /dev/nearfar-laser  # 60-nearfar.rules: the Hokuyo (15d1:0000), stable across replugs"
  "    model: ../../nav/farod/models/farod_net.onnx"
  "    model: /usr/share/nearfar/models/farod_net.onnx"
  "    defaults: ../../nav/farod/models/farod_defaults.yaml"
  "    defaults: /usr/share/nearfar/models/farod_defaults.yaml")
list(LENGTH pairs n)
math(EXPR last "${n} - 1")
foreach(i RANGE 0 ${last} 2)
  math(EXPR j "${i} + 1")
  list(GET pairs ${i} start)
  list(GET pairs ${j} replacement)
  # The line must end right after the name or continue with blanks (a comment may follow).
  set(pattern "\n${start}([ \t][^\n]*)?\n")
  string(REGEX MATCHALL "${pattern}" hits "${text}")
  list(LENGTH hits count)
  if(NOT count EQUAL 1)
    string(STRIP "${start}" shown)
    message(FATAL_ERROR "make-etc-config.cmake: ${IN}: expected exactly one line starting with "
                        "'${shown}' (indented 4, under devices: or nav.farod:), found ${count}; "
                        "update the patterns in this file to the configuration's new wording")
  endif()
  string(REGEX REPLACE "${pattern}" "\n${replacement}\n" text "${text}")
endforeach()

set(header "# /etc/nearfar/nearfar.yaml: installed by the nearfar package (a conffile: your edits
# survive upgrades; dpkg asks when both you and a new version changed it). Readable by root and
# the nearfar group only (it may hold the shell's password hash; systemd-tmpfiles keeps it 0640
# root:nearfar). The pristine copy is /usr/share/nearfar/nearfar.yaml. Before the first start set
# devices.camera.calibration, and the cameras' ID_PATHs in /etc/udev/rules.d/60-nearfar.rules
# (copy it from /usr/lib/udev/rules.d); then `systemctl restart nearfar`.
")
file(WRITE "${OUT}.tmp" "${header}${text}")
# Rename only when the content changed, so that an unchanged file does not look rebuilt.
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")
