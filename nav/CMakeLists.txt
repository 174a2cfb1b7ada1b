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
