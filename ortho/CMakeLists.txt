evortho_library(evortho_ortho
  compare.cc
  api.cc
  blend.cc
  dsm.cc
  evaluation.cc
  exposure.cc
  frame_selection.cc
  metrics.cc
  orthomosaic.cc
  outputs.cc
  pipeline.cc
  report.cc
  registration.cc
  render.cc
  seams.cc
  sfm_result_cache.cc
  surface.cc
  visibility.cc
)
target_link_libraries(evortho_ortho PUBLIC evortho_sfm evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX GDAL::GDAL)
# Evaluation exposes nlohmann::json in ortho/evaluation.h.
target_link_libraries(evortho_ortho PUBLIC nlohmann_json::nlohmann_json opencv_imgproc opencv_features2d opencv_calib3d)
target_compile_definitions(evortho_ortho PRIVATE EVORTHO_VERSION_STRING="${PROJECT_VERSION}")
