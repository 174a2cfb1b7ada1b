# tests/fuzz: libFuzzer targets for the bytes that reach the robot from outside: the laser's
# SCIP replies, the configuration and world files (and the YAML reader under both), the
# diagnostics shell's lines, FAR-OD's model files (the ONNX graph reader), and the CAN bus.
# scripts/fuzz configures, builds and runs them; seeds are in corpus/<target>/.
#
# How this build is kept small and robust (NEARFAR_FUZZ=ON, Clang):
# - The top level still configures the whole tree (it does under Clang 14 + libstdc++ 12), but
#   scripts/fuzz builds only the target `fuzz`, so Ninja compiles only what the fuzz targets
#   link; the rest of the tree (tools, nearfard, the simulator, the tests) never has to build
#   under Clang.
# - Code under test that lives in a small library is linked through it (nearfar_core for the
#   YAML reader, nearfar_drv_hokuyo, nearfar_drv_can). Code under test that lives in a library
#   pulling in the whole product (the config reader in nearfar_firmware, the world loader in
#   nearfar_sim, which links every driver) is compiled here from its own files instead, found by
#   name (firmware/*config*.cpp, hal/sim/world*.cpp, plus the two sim files the loader needs)
#   so that splitting a file needs no change here; a new dependency outside those shows up as a
#   link error of that one target.
# - This makes the build directory a fuzz build: every project library gets coverage
#   instrumentation and ASan/UBSan (-fsanitize=fuzzer-no-link,address,undefined, UBSan not
#   recoverable so that libFuzzer sees it), and only the targets' own mains get the libFuzzer
#   runtime (-fsanitize=fuzzer). Do not turn NEARFAR_FUZZ on in a build directory used for
#   anything else.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(STATUS "tests/fuzz: libFuzzer needs Clang (the C++ compiler is "
                 "${CMAKE_CXX_COMPILER_ID}); no fuzz targets. Configure with CXX=clang++.")
  return()
endif()

# Debian ships the libFuzzer runtime separately (libclang-rt-<version>-dev).
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer,address,undefined")
check_cxx_source_compiles(
  "#include <cstddef>
   #include <cstdint>
   extern \"C\" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }"
  NEARFAR_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_FLAGS)
if(NOT NEARFAR_HAVE_LIBFUZZER)
  message(STATUS "tests/fuzz: ${CMAKE_CXX_COMPILER} cannot link -fsanitize=fuzzer (Debian: "
                 "install libclang-rt-${CMAKE_CXX_COMPILER_VERSION_MAJOR}-dev); no fuzz targets.")
  return()
endif()

set(_sanitizers address,undefined)
set(_instrument -fsanitize=fuzzer-no-link,${_sanitizers} -fno-sanitize-recover=all
                -fno-omit-frame-pointer)

# Every static library of the project, wherever it is defined.
function(_nearfar_libraries dir out)
  get_property(_targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  set(_libs)
  foreach(t IN LISTS _targets)
    get_target_property(_type ${t} TYPE)
    if(_type STREQUAL "STATIC_LIBRARY")
      list(APPEND _libs ${t})
    endif()
  endforeach()
  get_property(_subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(d IN LISTS _subdirs)
    _nearfar_libraries(${d} _sub)
    list(APPEND _libs ${_sub})
  endforeach()
  set(${out} ${_libs} PARENT_SCOPE)
endfunction()
_nearfar_libraries(${PROJECT_SOURCE_DIR} _project_libraries)
foreach(lib IN LISTS _project_libraries)
  target_compile_options(${lib} PRIVATE ${_instrument})
endforeach()

add_custom_target(fuzz)
# nearfar_fuzz(NAME SOURCE LIBS libs...)
function(nearfar_fuzz name src)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,${_sanitizers}
                                         -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,${_sanitizers})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARGN} nearfar_warnings)
  add_dependencies(fuzz ${name})
endfunction()

# A slice of a big library: `sources` compiled like a project library, linked with `libs`.
function(nearfar_fuzz_slice name)
  cmake_parse_arguments(S "" "" "SOURCES;LIBS;LIKE" ${ARGN})
  add_library(${name} STATIC ${S_SOURCES})
  target_compile_options(${name} PRIVATE ${_instrument})
  target_link_libraries(${name} PUBLIC ${S_LIBS} PRIVATE nearfar_warnings)
  # The library the sources come from may define paths etc. for them.
  target_compile_definitions(${name} PRIVATE $<TARGET_PROPERTY:${S_LIKE},COMPILE_DEFINITIONS>)
endfunction()

# The config reader checks the shell's password hash (libcrypt) with firmware/shell/password.cpp.
file(GLOB _config_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/firmware/*config*.cpp)
list(APPEND _config_sources ${PROJECT_SOURCE_DIR}/firmware/shell/password.cpp)
nearfar_fuzz_slice(nearfar_fuzz_config SOURCES ${_config_sources} LIBS nearfar_nav crypt
                   LIKE nearfar_firmware)
# The shell: every firmware/shell/ file but the server (its I/O is not the parser's), the log
# it writes to, and the config reader behind its parameters.
file(GLOB _shell_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/firmware/shell/*.cpp)
list(REMOVE_ITEM _shell_sources ${PROJECT_SOURCE_DIR}/firmware/shell/shell_server.cpp
     ${PROJECT_SOURCE_DIR}/firmware/shell/password.cpp)
list(APPEND _shell_sources ${PROJECT_SOURCE_DIR}/firmware/service/log.cpp)
nearfar_fuzz_slice(nearfar_fuzz_shell SOURCES ${_shell_sources} LIBS nearfar_fuzz_config nearfar_hal
                   LIKE nearfar_firmware)
# The world loader also needs the fault table (faults.cpp) and HeightField::update_bounds
# (raycast.cpp).
file(GLOB _world_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/hal/sim/world*.cpp)
list(APPEND _world_sources ${PROJECT_SOURCE_DIR}/hal/sim/faults.cpp
     ${PROJECT_SOURCE_DIR}/hal/sim/raycast.cpp)
nearfar_fuzz_slice(nearfar_fuzz_world SOURCES ${_world_sources} LIBS nearfar_core
                   LIKE nearfar_sim)

nearfar_fuzz(fuzz_scip_decode fuzz_scip_decode.cpp nearfar_drv_hokuyo)
nearfar_fuzz(fuzz_yaml fuzz_yaml.cpp nearfar_core)
nearfar_fuzz(fuzz_config fuzz_config.cpp nearfar_fuzz_config)
nearfar_fuzz(fuzz_world fuzz_world.cpp nearfar_fuzz_world)
nearfar_fuzz(fuzz_shell fuzz_shell.cpp nearfar_fuzz_shell)
# The ONNX graph reader FeatureNet runs on model files: its one file as a slice, rather than
# nearfar_farod (which would pull stereo, ground and map into the fuzz build); nearfar_core for
# the include path.
nearfar_fuzz_slice(nearfar_fuzz_onnx SOURCES ${PROJECT_SOURCE_DIR}/nav/farod/onnx_graph_io.cpp
                   LIBS nearfar_core LIKE nearfar_farod)
nearfar_fuzz(fuzz_onnx fuzz_onnx.cpp nearfar_fuzz_onnx)

# The CAN stack is written alongside this target: fuzz it once its headers are there.
if(TARGET nearfar_drv_can AND EXISTS ${PROJECT_SOURCE_DIR}/drivers/can/cia402_master.hpp
   AND EXISTS ${PROJECT_SOURCE_DIR}/drivers/can/cia402_drive_emulator.hpp)
  nearfar_fuzz(fuzz_canopen fuzz_canopen.cpp nearfar_drv_can)
  # The drive emulator is the test's counterpart, not code under test: without coverage
  # instrumentation and at -O2 (its dictionary look-ups were most of an input's time), but
  # with ASan/UBSan.
  set_source_files_properties(${PROJECT_SOURCE_DIR}/drivers/can/cia402_drive_emulator.cpp
    DIRECTORY ${PROJECT_SOURCE_DIR}/drivers
    PROPERTIES COMPILE_OPTIONS "-fno-sanitize=fuzzer-no-link;-O2")
else()
  message(STATUS "tests/fuzz: no drivers/can CiA 402 master yet; fuzz_canopen not built")
endif()
