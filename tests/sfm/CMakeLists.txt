# Tests for sfm/ (see tests/CMakeLists.txt: evortho_test)
add_library(evortho_sfm_testing STATIC synthetic.cc)
target_link_libraries(evortho_sfm_testing PUBLIC evortho_sfm evortho_core opencv_imgproc)
target_include_directories(evortho_sfm_testing PUBLIC ${PROJECT_SOURCE_DIR})
evortho_test(sfm_bundle_adjustment_test bundle_adjustment_test.cc height_priors_test.cc
  LIBS evortho_sfm_testing evortho_sfm)
evortho_test(sfm_stages_test features_test.cc stage_keys_test.cc tracks_test.cc matching_test.cc model_io_test.cc
  guided_matching_test.cc
  LIBS evortho_sfm_testing evortho_sfm opencv_imgcodecs)
evortho_test(sfm_reconstruction_test reconstruction_test.cc given_attitudes_test.cc caliterra_test.cc
  seneca_test.cc register_leftovers_test.cc
  LIBS evortho_sfm_testing evortho_sfm)
evortho_test(sfm_leveling_test leveling_test.cc LIBS evortho_sfm evortho_core)
evortho_test(sfm_rotation_averaging_test rotation_averaging_test.cc
  LIBS evortho_sfm_testing evortho_sfm)
evortho_test(sfm_gnss_noise_test gnss_noise_test.cc LIBS evortho_sfm evortho_core)
evortho_test(sfm_direct_georeferencing_test direct_georeferencing_test.cc
  LIBS evortho_sfm_testing evortho_sfm)
evortho_test(sfm_control_points_test control_points_test.cc LIBS evortho_sfm_testing evortho_sfm evortho_io)
# The stages of RunSfm and InitializePoses, each on a small synthetic scene.
evortho_test(sfm_stage_units_test triangulate_tracks_test.cc track_components_test.cc strip_priors_test.cc
  round_options_test.cc adjust_in_rounds_test.cc decide_registration_test.cc level_components_test.cc
  axis_outliers_test.cc model_points_test.cc plausibility_test.cc neighbour_poses_test.cc sfm_outputs_test.cc
  initialization_test.cc
  LIBS evortho_sfm_testing evortho_sfm evortho_io)
# The parts of the bundle-adjustment problem builder (internal: they name Ceres).
evortho_test(sfm_bundle_problem_test bundle_problem_test.cc LIBS evortho_sfm_testing evortho_sfm Ceres::ceres)
