evortho_library(evortho_core core
  attitude.cc
  call_context.cc
  camera.cc
  error.cc
  geodesy.cc
  logging.cc
  scene.cc
)
target_link_libraries(evortho_core
  PUBLIC Eigen3::Eigen opencv_core
  PRIVATE ${GeographicLib_LIBRARIES} OpenMP::OpenMP_CXX)
target_include_directories(evortho_core PRIVATE ${GeographicLib_INCLUDE_DIRS})
