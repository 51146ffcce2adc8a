# Tests for e2e/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(build_example_test build_example_test.cc LIBS evortho_sfm evortho_io GDAL::GDAL)
evortho_test(compare_test compare_test.cc
  LIBS evortho_pipeline evortho_sim evortho_events evortho_io nlohmann_json::nlohmann_json)
evortho_test(cli_behaviour_test cli_behaviour_test.cc LIBS nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
# Same output for any thread count, run after run, in one process and
# concurrently (synthetic survey through the public API).
add_library(evortho_repro_build STATIC repro_build.cc)
target_link_libraries(evortho_repro_build PUBLIC evortho_pipeline evortho_sfm_testing
  PRIVATE GDAL::GDAL nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX opencv_imgproc)
target_include_directories(evortho_repro_build PUBLIC ${PROJECT_SOURCE_DIR})
evortho_test(determinism_test determinism_test.cc LIBS evortho_repro_build)
evortho_test(soak_test soak_test.cc LIBS evortho_repro_build)
# Resuming from the work folder after a kill (issue 18).
evortho_test(resume_test resume_test.cc LIBS evortho_repro_build nlohmann_json::nlohmann_json)
# Split-merge survey: plan, parts, balance, merge, finish, local runner (issue 17).
evortho_test(survey_test survey_test.cc
  LIBS evortho_pipeline evortho_sim evortho_eval evortho_io opencv_imgproc)
# The same through a real one-node Slurm cluster (skipped without slurm-wlm
# and munge, or when not root).
add_test(NAME SlurmE2e.SplitMergeSurvey
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh $<TARGET_FILE:evortho> ${PROJECT_SOURCE_DIR})
set_tests_properties(SlurmE2e.SplitMergeSurvey PROPERTIES LABELS slow SKIP_RETURN_CODE 77 TIMEOUT 900)
