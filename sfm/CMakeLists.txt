evortho_library(evortho_sfm sfm
  bundle_adjustment.cc
  height_priors.cc
  control_points.cc
  datum_uncertainty.cc
  direct_georeferencing.cc
  features.cc
  gnss_noise.cc
  given_attitudes.cc
  guided_matching.cc
  initialization.cc
  leveling.cc
  match_stage.cc
  matching.cc
  model_io.cc
  neighbour_poses.cc
  pair_selection.cc
  register_leftovers.cc
  registration_report.cc
  reconstruction.cc
  rotation_averaging.cc
  stage_keys.cc
  tracks.cc
  triangulation.cc
)
# Ceres and FLANN are private: no sfm/ header names their types.
target_link_libraries(evortho_sfm PUBLIC evortho_io evortho_core opencv_features2d opencv_calib3d
  PRIVATE Ceres::ceres opencv_flann OpenMP::OpenMP_CXX opencv_imgproc nlohmann_json::nlohmann_json)
