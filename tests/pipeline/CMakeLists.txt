# Tests for pipeline/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(pipeline_test pipeline_poses_test.cc report_test.cc direct_climb_test.cc
  sfm_mode_test.cc
  LIBS evortho_pipeline evortho_sim evortho_sfm_testing)
evortho_test(prepare_test prepare_test.cc
  LIBS evortho_pipeline evortho_sim evortho_events evortho_io opencv_imgproc nlohmann_json::nlohmann_json
       hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(prepare_test PRIVATE ${HDF5_INCLUDE_DIRS})
# The named steps of the quality report (fast, no pipeline run).
evortho_test(pipeline_report_steps_test report_steps_test.cc
  LIBS evortho_pipeline nlohmann_json::nlohmann_json)
# The split of a split-merge plan and the plan file (fast).
evortho_test(pipeline_survey_plan_test survey_plan_test.cc LIBS evortho_pipeline opencv_core)
# Part alignment against known offsets, and the merge through it (fast).
evortho_test(pipeline_survey_align_test survey_align_test.cc
  LIBS evortho_pipeline evortho_io opencv_imgproc nlohmann_json::nlohmann_json)
# The shipped learned reconstruction (issue 19): loads through cv::dnn, beats hpf2.
evortho_test(learned_frames_test learned_frames_test.cc
  LIBS evortho_pipeline evortho_sim evortho_events opencv_core)
