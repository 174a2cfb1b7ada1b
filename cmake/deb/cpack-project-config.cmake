# CPACK_PROJECT_CONFIG_FILE of the nearfar package (cmake/NearfarPackaging.cmake): read by cpack
# for each generator, with CPackConfig.cmake's variables set.
if(NOT CPACK_GENERATOR STREQUAL "DEB")
  return()
endif()
if(NOT CPACK_DEBIAN_PACKAGE_ARCHITECTURE)
  message(FATAL_ERROR "nearfar package: no Debian architecture for this build directory: "
                      "${CPACK_NEARFAR_DEB_ARCH_WHY}")
endif()
# dpkg-shlibdeps takes the host architecture from dpkg-architecture, which defaults to the
# machine's. For a cross build it must look in /usr/lib/<triplet> and check the ELF class
# against the target's, so tell it the target architecture.
if(CPACK_NEARFAR_CROSSCOMPILING AND CPACK_DEBIAN_PACKAGE_SHLIBDEPS)
  set(ENV{DEB_HOST_ARCH} "${CPACK_DEBIAN_PACKAGE_ARCHITECTURE}")
  set(ENV{DEB_HOST_MULTIARCH} "${CPACK_NEARFAR_TRIPLET}")
  set(ENV{DEB_HOST_GNU_TYPE} "${CPACK_NEARFAR_TRIPLET}")
endif()
