# nav/: pure algorithms and the shared core types. No threads, no I/O except functions whose
# job is to read a file. One library per stage folder, each depending only on the core.
add_library(nearfar_core core/yaml.cpp core/calibration.cpp)
target_include_directories(nearfar_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nearfar_core PUBLIC opencv::core Eigen3::Eigen PRIVATE nearfar_warnings)

# nearfar_nav: every stage, for the composition root and the tests.
add_library(nearfar_nav INTERFACE)
target_link_libraries(nearfar_nav INTERFACE nearfar_core)
foreach(stage stereo ground fastod map plan fusion vfh farod)
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*.cpp)
  if(_src)
    add_library(nearfar_${stage} ${_src})
    target_link_libraries(nearfar_${stage} PUBLIC nearfar_core opencv::calib3d opencv::imgcodecs PRIVATE nearfar_warnings)
    target_link_libraries(nearfar_nav INTERFACE nearfar_${stage})
  endif()
endforeach()
# FAR-OD's feature network runs through OpenCV's dnn module (an ONNX model from tools/farod_train).
if(TARGET nearfar_farod)
  target_link_libraries(nearfar_farod PUBLIC opencv::dnn)
endif()
# Stages that build on other stages (data flows one way: stereo -> ground -> fastod -> map -> plan;
# fusion -> vfh; ground, map -> farod).
foreach(dep "ground:stereo" "fastod:ground" "fastod:map" "plan:map" "vfh:fusion" "farod:ground" "farod:map")
  string(REPLACE ":" ";" _pair ${dep})
  list(GET _pair 0 _a)
  list(GET _pair 1 _b)
  if(TARGET nearfar_${_a} AND TARGET nearfar_${_b})
    target_link_libraries(nearfar_${_a} PUBLIC nearfar_${_b})
  endif()
endforeach()

# The block matcher is the loop's hot kernel: instrumented, it computes some 30 times slower
# (158 ms a frame against 5.5 ms at 320x240), which drives the sanitised build's loop at 8 Hz
# with captures 330 ms old, past the 300 ms deadline that its HIL tests hold it to. So the
# library's copy, which the firmware links, is built optimised and uninstrumented in a sanitised
# build; its own unit tests compile it again, instrumented (tests/unit/CMakeLists.txt).
if(NEARFAR_SANITIZE)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/stereo/block_matcher.cpp
    PROPERTIES COMPILE_OPTIONS "-O2;-fno-sanitize=all")
endif()
