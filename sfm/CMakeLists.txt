evortho_library(evortho_sfm sfm
  adjust_in_rounds.cc
  axis_outliers.cc
  bundle_adjustment.cc
  bundle_gnss_priors.cc
  bundle_intrinsics.cc
  bundle_reprojection.cc
  height_priors.cc
  control_points.cc
  datum_uncertainty.cc
  decide_registration.cc
  direct_from_matches.cc
  direct_georeferencing.cc
  features.cc
  gnss_noise.cc
  given_attitudes.cc
  guided_matching.cc
  initialization.cc
  layout_gnss.cc
  layout_solve.cc
  level_components.cc
  leveling.cc
  match_stage.cc
  matching.cc
  model_io.cc
  model_points.cc
  neighbour_poses.cc
  pair_selection.cc
  plausibility.cc
  register_leftovers.cc
  registration_report.cc
  reconstruction.cc
  rotation_averaging.cc
  round_options.cc
  sfm_outputs.cc
  stage_keys.cc
  strip_priors.cc
  track_components.cc
  tracks.cc
  triangulate_tracks.cc
  triangulation.cc
)
# Ceres and FLANN are private: no sfm/ header names their types.
target_link_libraries(evortho_sfm PUBLIC evortho_io evortho_core opencv_features2d opencv_calib3d
  PRIVATE Ceres::ceres opencv_flann OpenMP::OpenMP_CXX opencv_imgproc nlohmann_json::nlohmann_json)
