evortho_library(evortho_core core
  attitude.cc
  camera.cc
  error.cc
  geodesy.cc
  logging.cc
  scene.cc
)
target_link_libraries(evortho_core
  PUBLIC Eigen3::Eigen opencv_core
  PRIVATE ${GeographicLib_LIBRARIES})
target_include_directories(evortho_core PRIVATE ${GeographicLib_INCLUDE_DIRS})
