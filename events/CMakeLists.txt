evortho_library(evortho_events events
  placeholder.cc
  motion_filters.cc
  motion_compensation.cc
  reconstruction.cc
  remap.cc
  fusion.cc
  quality_fusion.cc
  sync.cc
  recording.cc
  sequence_recording.cc
  bag_recording.cc
  bag_topics.cc
  m3ed_recording.cc
)
target_link_libraries(evortho_events PUBLIC evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX)
# prepare stages (reconstruction, remap, fusion)
target_link_libraries(evortho_events PUBLIC opencv_core PRIVATE opencv_imgproc opencv_dnn
  nlohmann_json::nlohmann_json)
# The shipped learned-reconstruction model (models/, docs/events.md): found in
# $EVORTHO_MODEL_DIR, the installed share/evortho/models, or the source tree.
include(GNUInstallDirs)
target_compile_definitions(evortho_events PRIVATE
  EVORTHO_INSTALLED_MODEL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/evortho/models"
  EVORTHO_SOURCE_MODEL_DIR="${PROJECT_SOURCE_DIR}/models")
