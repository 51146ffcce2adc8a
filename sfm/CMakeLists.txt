evortho_library(evortho_sfm
  direct_georeferencing.cc
  placeholder.cc
)
target_link_libraries(evortho_sfm PUBLIC evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX Ceres::ceres opencv_features2d opencv_calib3d opencv_flann)
