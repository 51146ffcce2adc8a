# Tests for events/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(prepare_stages_test
  motion_filters_test.cc
  motion_compensation_test.cc
  reconstruction_test.cc
  remap_test.cc
  fusion_test.cc
  onnx_reconstruction_test.cc
  LIBS evortho_events opencv_imgproc)
# simulator (issue 3)
evortho_test(sim_test
  sim_camera_test.cc
  sim_end_to_end_test.cc
  sim_sensors_test.cc
  LIBS evortho_events evortho_io hdf5::hdf5 ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json opencv_imgcodecs)
target_include_directories(sim_test PRIVATE ${HDF5_INCLUDE_DIRS})
evortho_test(prepare_test prepare_test.cc
  LIBS evortho_events evortho_io opencv_imgproc nlohmann_json::nlohmann_json)
# clock synchronisation (evortho sync)
evortho_test(sync_test sync_test.cc LIBS evortho_events evortho_io)
