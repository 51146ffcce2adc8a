# Tests for events/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(prepare_stages_test
  motion_filters_test.cc
  motion_compensation_test.cc
  reconstruction_test.cc
  remap_test.cc
  fusion_test.cc
  quality_fusion_test.cc
  onnx_reconstruction_test.cc
  LIBS evortho_events opencv_imgproc)
# clock synchronisation (evortho sync)
evortho_test(sync_test sync_test.cc LIBS evortho_events evortho_io)
# recordings: bags (MCAP), M3ED files, sequence folders (issue 14)
add_library(evortho_sequence_bag STATIC ../testing/sequence_bag.cc)
target_include_directories(evortho_sequence_bag PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(evortho_sequence_bag PUBLIC evortho_io evortho_mcap_writer opencv_imgcodecs)
evortho_test(recording_test recording_test.cc ../io/m3ed_writer.cc
  LIBS evortho_pipeline evortho_sim evortho_events evortho_sequence_bag evortho_io opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json
       hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(recording_test PRIVATE ${HDF5_INCLUDE_DIRS})
