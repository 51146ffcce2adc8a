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
