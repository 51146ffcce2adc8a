# Evaluation: registration to a reference, image metrics, pose errors.
evortho_library(evortho_eval eval
  evaluation.cc
  metrics.cc
  pose_evaluation.cc
  pose_files.cc
  registration.cc
)
# eval/evaluation.h exposes nlohmann::json.
target_link_libraries(evortho_eval PUBLIC evortho_io evortho_core nlohmann_json::nlohmann_json
  PRIVATE OpenMP::OpenMP_CXX GDAL::GDAL opencv_imgproc opencv_features2d opencv_calib3d)
