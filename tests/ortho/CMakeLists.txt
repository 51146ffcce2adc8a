# Tests for ortho/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(ortho_eval_test metrics_test.cc registration_test.cc evaluation_test.cc shift_by_height_test.cc
  LIBS evortho_ortho evortho_io opencv_imgproc opencv_imgcodecs)
evortho_test(ortho_test orthomosaic_test.cc exposure_test.cc dsm_test.cc surface_test.cc synthetic_scene.cc LIBS evortho_ortho)
evortho_test(ortho_seams_test seams_test.cc synthetic_scene.cc LIBS evortho_ortho)
evortho_test(ortho_pipeline_test pipeline_poses_test.cc report_test.cc frame_selection_test.cc direct_climb_test.cc
  LIBS evortho_ortho evortho_sfm_testing evortho_events)
evortho_test(ortho_visibility_test visibility_test.cc synthetic_scene.cc LIBS evortho_ortho)
