# Orchestration: prepare and build, the quality report, compare, the public API.
evortho_library(evortho_pipeline pipeline
  api.cc
  build.cc
  compare.cc
  frame_quality.cc
  prepare.cc
  prepare_outputs.cc
  report.cc
  report_checks.cc
  report_json.cc
  report_markdown.cc
  report_pictures.cc
  sfm_result_cache.cc
  survey_align.cc
  survey_finish.cc
  survey_merge.cc
  survey_part.cc
  survey_plan.cc
  survey_plan_picture.cc
  survey_scripts.cc
)
target_link_libraries(evortho_pipeline PUBLIC evortho_eval evortho_ortho evortho_sfm evortho_events
  evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX GDAL::GDAL opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
target_compile_definitions(evortho_pipeline PRIVATE EVORTHO_VERSION_STRING="${PROJECT_VERSION}")
