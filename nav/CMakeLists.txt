# nav/: pure algorithms and the shared core types. No threads, no I/O except functions whose
# job is to read a file. Later issues add one target per stage (stereo, ground, fastod, ...).
add_library(nearfar_core
  core/yaml.cpp
  core/calibration.cpp
)
target_include_directories(nearfar_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nearfar_core PUBLIC opencv::core Eigen3::Eigen PRIVATE nearfar_warnings)
