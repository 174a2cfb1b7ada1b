# The Debian package "nearfar" (CPack DEB), included at the end of the top-level CMakeLists.txt.
# `scripts/package [--build-dir DIR]` configures, builds, runs cpack and lintian and prints the
# .deb's path; `cpack -G DEB` in a configured build directory does the packaging step alone.
#
# What the package holds (one package, architecture of the build: amd64, or arm64/armhf when
# cross-compiled with CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu / arm-linux-gnueabihf):
#   /usr/bin/nearfard, nearfar-tool, nearfar-urg-emulator, nearfar-drive-emulator (the emulators
#     are bench-test tools a robot engineer expects next to the firmware; a few hundred KB, so no
#     second package)
#   /usr/lib/systemd/system/nearfar.service, nearfar-can.service (merged /usr: the same as
#     /lib/systemd/system; lintian 2.116 accepts both and deb-systemd-helper finds both)
#   /usr/lib/udev/rules.d/60-nearfar.rules, /usr/lib/sysusers.d/nearfar.conf,
#     /usr/lib/tmpfiles.d/nearfar.conf
#   /etc/nearfar/nearfar.yaml, a conffile: firmware/config/nearfar.yaml with the devices named by
#     their stable udev links (/dev/nearfar-camera-left/-right, /dev/nearfar-laser), patched at
#     build time by cmake/deb/make-etc-config.cmake (the source keeps /dev/video0 and
#     /dev/ttyACM0: tests/hil and scripts/sim read it); the pristine copy stays in
#     /usr/share/nearfar/nearfar.yaml. Shipped 0640 root:root, postinst gives it to the group.
#   /usr/share/nearfar/worlds/*.yaml, /usr/share/nearfar/models/ (FAR-OD's shipped feature
#     network and classifier defaults, nav/farod/models: firmware/CMakeLists.txt)
#   /usr/share/doc/nearfar/: README.md, copyright, changelog.gz, systemd/README.md
# Not the tests. The /etc file, the changelog and the lintian overrides are in the component
# "deb", which is EXCLUDE_FROM_ALL: a plain `cmake --install` on the robot never overwrites an
# edited /etc/nearfar/nearfar.yaml; cpack installs that component too.
#
# Depends: systemd (systemd-sysusers, systemd-tmpfiles, the units) and init-system-helpers
# (deb-systemd-helper), plus the binaries' shared libraries:
#   native build: dpkg-shlibdeps (CPACK_DEBIAN_PACKAGE_SHLIBDEPS).
#   cross build (NEARFAR_DEB_SHLIBDEPS defaults to OFF): scripts/setup-deps --arch builds the
#     target's sysroot with mmdebstrap --variant=extract, which registers nothing in a dpkg
#     database, so dpkg-shlibdeps cannot find the libraries' packages or symbols. Instead
#     cmake/deb/depends-from-table.cmake reads the staged binaries' DT_NEEDED sonames (readelf)
#     and maps them with the table cmake/deb/shlib-depends.cmake (versions as dpkg-shlibdeps
#     computes them for amd64; bookworm has the same versions on every architecture); a soname
#     missing from the table stops cpack and names it. With the target libraries installed as
#     :arm64/:armhf packages instead (dpkg multiarch), -DNEARFAR_DEB_SHLIBDEPS=ON should work
#     (untested: this machine has no multiarch set-up); cpack-project-config.cmake then sets
#     DEB_HOST_ARCH for dpkg-shlibdeps.
#
# Maintainer scripts (cmake/deb/postinst, prerm, postrm; debhelper 13's snippets written out):
#   postinst configure: systemd-sysusers nearfar.conf (user nearfar in dialout and video; the
#     package depends on systemd, so there is no adduser fallback), systemd-tmpfiles --create
#     nearfar.conf and chown/chmod /etc/nearfar/nearfar.yaml 0640 root:nearfar, udev reload and
#     trigger (tty, video4linux) where udevd runs, deb-systemd-helper enable for nearfar.service
#     and nearfar-can.service (first install; a `systemctl disable` is remembered), and where
#     systemd runs: daemon-reload, then start (install) or restart (upgrade) nearfar.service. In
#     a chroot (mmdebstrap) only the links are made.
#   prerm remove: stop both units. An upgrade does not stop it; postinst restarts it.
#   postrm remove: mask the units (deb-systemd-helper); /var/lib/nearfar, the user and the
#     conffile stay. purge: deb-systemd-helper purge/unmask, /var/lib/nearfar deleted (params
#     overlay, recordings: copy them off first), dpkg removes the conffile; the user and group
#     stay (debhelper's sysusers convention: no uid reuse over leftover files).
#
# On the robot: `apt install ./nearfar_VERSION_ARCH.deb`; then set devices.camera.calibration in
# /etc/nearfar/nearfar.yaml and the cameras' ID_PATHs in a copy of the udev rules in
# /etc/udev/rules.d (systemd/README.md), and `systemctl restart nearfar`. Until then the service
# fails at once with exit 2 and says why (`systemctl status nearfar`); without can0 the start
# first waits out nearfar-can's 15 s job timeout, so an install without can0 takes that long.
# The amd64 build is for x86-64-v2 (NEARFAR_X86_64_LEVEL; the Description says so): qemu needs
# -cpu max, or nearfard dies with SIGILL. Lintian (2.116): clean apart from the overrides in
# cmake/deb/lintian-overrides, each with its reason.
include_guard(GLOBAL)

set(NEARFAR_DEB_MAINTAINER "nearfar maintainers <maintainers@users.noreply.nearfar.example>"
    CACHE STRING "Maintainer field of the Debian package")
set(_nearfar_deb_src "${PROJECT_SOURCE_DIR}/cmake/deb")
set(_nearfar_deb_out "${PROJECT_BINARY_DIR}/deb")

# --- The Debian architecture. Empty when unknown: cmake/deb/cpack-project-config.cmake then stops
# cpack with a message, rather than failing a configure that is not about packaging.
set(_nearfar_deb_arch "")
if(CMAKE_CROSSCOMPILING)
  set(_triplet "${CMAKE_LIBRARY_ARCHITECTURE}")
  if(_triplet STREQUAL "aarch64-linux-gnu")
    set(_nearfar_deb_arch arm64)
  elseif(_triplet STREQUAL "arm-linux-gnueabihf")
    set(_nearfar_deb_arch armhf)
  elseif(_triplet STREQUAL "x86_64-linux-gnu")
    set(_nearfar_deb_arch amd64)
  endif()
  set(_nearfar_deb_why "cross-compiling with CMAKE_LIBRARY_ARCHITECTURE '${_triplet}' (known: "
                       "aarch64-linux-gnu, arm-linux-gnueabihf, x86_64-linux-gnu)")
else()
  find_program(NEARFAR_DPKG_EXECUTABLE dpkg)
  if(NEARFAR_DPKG_EXECUTABLE)
    execute_process(COMMAND "${NEARFAR_DPKG_EXECUTABLE}" --print-architecture
                    OUTPUT_VARIABLE _nearfar_deb_arch OUTPUT_STRIP_TRAILING_WHITESPACE
                    RESULT_VARIABLE _rc ERROR_QUIET)
    if(NOT _rc EQUAL 0)
      set(_nearfar_deb_arch "")
    endif()
  endif()
  set(_nearfar_deb_why "native build, and `dpkg --print-architecture` did not answer (not Debian?)")
endif()

# dpkg-shlibdeps needs the target's libraries registered in the host's dpkg database: true for a
# native build, not for a cross build against scripts/setup-deps' extracted sysroot, which gets
# its Depends from cmake/deb/shlib-depends.cmake instead. ON for a cross build whose target
# libraries are installed as :arm64/:armhf packages (dpkg multiarch).
if(CMAKE_CROSSCOMPILING)
  set(_default OFF)
else()
  set(_default ON)
endif()
option(NEARFAR_DEB_SHLIBDEPS
       "Debian package: Depends from dpkg-shlibdeps (else cmake/deb/shlib-depends.cmake)" ${_default})

# --- Files only the package installs, generated at build time.
add_custom_command(
  OUTPUT "${_nearfar_deb_out}/nearfar.yaml"
  COMMAND "${CMAKE_COMMAND}" "-DIN=${PROJECT_SOURCE_DIR}/firmware/config/nearfar.yaml"
          "-DOUT=${_nearfar_deb_out}/nearfar.yaml" -P "${_nearfar_deb_src}/make-etc-config.cmake"
  DEPENDS "${PROJECT_SOURCE_DIR}/firmware/config/nearfar.yaml"
          "${_nearfar_deb_src}/make-etc-config.cmake"
  COMMENT "Generating the package's /etc/nearfar/nearfar.yaml (stable device names)"
  VERBATIM)

# One changelog entry for this version. A native package (no Debian revision: the project ships
# its own packaging), so lintian wants changelog.gz, compressed with -9 and without a timestamp.
set(_nearfar_deb_date "")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND "${GIT_EXECUTABLE}" log -1 --format=%cD
                  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}" OUTPUT_VARIABLE _nearfar_deb_date
                  OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc ERROR_QUIET)
  # "-dirty" when the tree has uncommitted changes (as of configure time).
  execute_process(COMMAND "${GIT_EXECUTABLE}" describe --always --dirty
                  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}" OUTPUT_VARIABLE _nearfar_deb_commit
                  OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc2 ERROR_QUIET)
  if(NOT _rc EQUAL 0 OR NOT _rc2 EQUAL 0)
    set(_nearfar_deb_date "")
  else()
    set(_nearfar_deb_commit "commit ${_nearfar_deb_commit}")
  endif()
endif()
if(NOT _nearfar_deb_date)
  string(TIMESTAMP _nearfar_deb_date "%a, %d %b %Y %H:%M:%S +0000" UTC)
  set(_nearfar_deb_commit "a tree outside git")
endif()
file(CONFIGURE OUTPUT "${_nearfar_deb_out}/changelog" CONTENT
"nearfar (${PROJECT_VERSION}) unstable; urgency=medium

  * Version ${PROJECT_VERSION}, built from ${_nearfar_deb_commit}.

 -- ${NEARFAR_DEB_MAINTAINER}  ${_nearfar_deb_date}
" @ONLY)
find_program(NEARFAR_GZIP_EXECUTABLE gzip REQUIRED)
add_custom_command(
  OUTPUT "${_nearfar_deb_out}/changelog.gz"
  COMMAND "${NEARFAR_GZIP_EXECUTABLE}" -9 -n -f -k "${_nearfar_deb_out}/changelog"
  DEPENDS "${_nearfar_deb_out}/changelog"
  VERBATIM)
add_custom_target(nearfar_deb_files ALL
  DEPENDS "${_nearfar_deb_out}/nearfar.yaml" "${_nearfar_deb_out}/changelog.gz")

# What scripts/package builds before cpack (which itself builds nothing with Ninja): every
# program under firmware/ and tools/ (each is installed) and the files above; not the tests.
function(_nearfar_programs_in dir out)
  get_property(targets DIRECTORY "${dir}" PROPERTY BUILDSYSTEM_TARGETS)
  set(found "")
  foreach(t IN LISTS targets)
    get_target_property(type ${t} TYPE)
    if(type STREQUAL "EXECUTABLE")
      list(APPEND found ${t})
    endif()
  endforeach()
  get_property(subdirs DIRECTORY "${dir}" PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    _nearfar_programs_in("${sub}" more)
    list(APPEND found ${more})
  endforeach()
  set(${out} ${found} PARENT_SCOPE)
endfunction()
_nearfar_programs_in("${PROJECT_SOURCE_DIR}/firmware" _programs)
_nearfar_programs_in("${PROJECT_SOURCE_DIR}/tools" _more)
add_custom_target(nearfar_package_files)
add_dependencies(nearfar_package_files nearfar_deb_files ${_programs} ${_more})

# /etc is absolute: with prefix /usr, GNUInstallDirs' sysconfdir is /etc, not /usr/etc.
install(FILES "${_nearfar_deb_out}/nearfar.yaml" DESTINATION /etc/nearfar
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ COMPONENT deb EXCLUDE_FROM_ALL)
install(FILES "${_nearfar_deb_out}/changelog.gz" DESTINATION share/doc/nearfar
        COMPONENT deb EXCLUDE_FROM_ALL)
install(FILES "${_nearfar_deb_src}/lintian-overrides" DESTINATION share/lintian/overrides
        RENAME nearfar COMPONENT deb EXCLUDE_FROM_ALL)
install(FILES "${PROJECT_SOURCE_DIR}/README.md" "${_nearfar_deb_src}/copyright"
        DESTINATION share/doc/nearfar)

file(WRITE "${_nearfar_deb_out}/conffiles" "/etc/nearfar/nearfar.yaml\n")

# --- CPack.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME nearfar)
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_CONTACT "${NEARFAR_DEB_MAINTAINER}")
# DESTDIR-style staging, because /etc/nearfar is an absolute destination; the prefix is /usr
# whatever the build directory was configured with (the units run /usr/bin/nearfard).
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_INSTALL_DEFAULT_DIRECTORY_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ
    GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
# All components (the default one and "deb") into the one package.
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_GROUPING ALL_COMPONENTS_IN_ONE)
set(CPACK_COMPONENTS_ALL Unspecified deb)

set(CPACK_DEBIAN_PACKAGE_NAME nearfar)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "${_nearfar_deb_arch}")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd, init-system-helpers (>= 1.54~)")
if(NEARFAR_DEB_SHLIBDEPS)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
else()
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS OFF)
  set(CPACK_PRE_BUILD_SCRIPTS "${_nearfar_deb_src}/depends-from-table.cmake")
  set(CPACK_NEARFAR_READELF "${CMAKE_READELF}")
endif()
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "udev")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "can-utils, picocom | socat")
# The extended description only: CPack puts CPACK_PACKAGE_DESCRIPTION_SUMMARY (the project's
# DESCRIPTION) on the Description: line itself.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
"nearfard sees near with stereo and a Hokuyo URG-04LX laser, learns online
to see far (FAST-OD / FAR-OD, after Hadsell et al.), fuses laser and stereo
(after Kumar et al.) and drives two CiA 402 wheel drives over SocketCAN,
on a real-time loop with a capture-to-command deadline.
.
The package runs it as the hardened systemd service nearfar.service (user
nearfar, watchdog, real-time limits), sets up the CAN bus with
nearfar-can.service, names the devices with udev rules (/dev/nearfar-*)
and installs the configuration /etc/nearfar/nearfar.yaml. It also holds
nearfar-tool (stereo on image pairs, SCIP decoding, CAN set-up, password
hashes for the diagnostics shell) and the URG-04LX and CiA 402 drive
emulators for bench tests.")
# The top-level CMakeLists.txt builds our x86-64 code for NEARFAR_X86_64_LEVEL, not Debian's
# amd64 baseline: on an older CPU (or qemu's default qemu64 model) nearfard dies with SIGILL.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$" AND NEARFAR_X86_64_LEVEL)
  string(APPEND CPACK_DEBIAN_PACKAGE_DESCRIPTION "
.
The programs are built for x86-64 level ${NEARFAR_X86_64_LEVEL} and need a CPU of that
level or better (x86-64-v2: SSE4.2 and POPCNT, every x86-64 CPU since 2009;
under qemu: -cpu max).")
endif()
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${_nearfar_deb_src}/postinst" "${_nearfar_deb_src}/prerm" "${_nearfar_deb_src}/postrm"
    "${_nearfar_deb_out}/conffiles")
# Debian's modes for control files (scripts 0755, conffiles and md5sums 0644), whatever the
# checkout's modes are.
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_PROJECT_CONFIG_FILE "${_nearfar_deb_src}/cpack-project-config.cmake")
set(CPACK_NEARFAR_DEB_ARCH_WHY "${_nearfar_deb_why}")
set(CPACK_NEARFAR_CROSSCOMPILING "${CMAKE_CROSSCOMPILING}")
set(CPACK_NEARFAR_TRIPLET "${CMAKE_LIBRARY_ARCHITECTURE}")
include(CPack)
