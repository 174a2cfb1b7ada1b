# Debian's narrow OpenCV packages (libopencv-core-dev, -imgproc-dev, -calib3d-dev,
# -imgcodecs-dev, -dnn-dev) ship headers and libraries but no OpenCVConfig.cmake (that comes only
# with the full libopencv-dev), so the imported targets are made here.
# Provides opencv::core, opencv::imgproc, opencv::calib3d, opencv::imgcodecs, opencv::dnn (FAR-OD's
# feature network, an ONNX model).
find_path(NearfarOpenCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
set(_nearfar_cv_modules core imgproc calib3d imgcodecs dnn)
set(_nearfar_cv_libs)
foreach(m IN LISTS _nearfar_cv_modules)
  find_library(NearfarOpenCV_${m}_LIBRARY NAMES opencv_${m})
  list(APPEND _nearfar_cv_libs NearfarOpenCV_${m}_LIBRARY)
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(NearfarOpenCV REQUIRED_VARS NearfarOpenCV_INCLUDE_DIR ${_nearfar_cv_libs})
if(NearfarOpenCV_FOUND)
  foreach(m IN LISTS _nearfar_cv_modules)
    if(NOT TARGET opencv::${m})
      add_library(opencv::${m} UNKNOWN IMPORTED)
      set_target_properties(opencv::${m} PROPERTIES
        IMPORTED_LOCATION "${NearfarOpenCV_${m}_LIBRARY}"
        INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${NearfarOpenCV_INCLUDE_DIR}"
        INTERFACE_INCLUDE_DIRECTORIES "${NearfarOpenCV_INCLUDE_DIR}")
    endif()
  endforeach()
  set_property(TARGET opencv::imgproc APPEND PROPERTY INTERFACE_LINK_LIBRARIES opencv::core)
  set_property(TARGET opencv::calib3d APPEND PROPERTY INTERFACE_LINK_LIBRARIES opencv::imgproc)
  set_property(TARGET opencv::imgcodecs APPEND PROPERTY INTERFACE_LINK_LIBRARIES opencv::imgproc)
  set_property(TARGET opencv::dnn APPEND PROPERTY INTERFACE_LINK_LIBRARIES opencv::imgproc)
endif()
