# Tests for io/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(event_h5_test event_h5_test.cc LIBS evortho_io hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(event_h5_test PRIVATE ${HDF5_INCLUDE_DIRS})
evortho_test(io_inputs_test csv_gnss_test.cc kalibr_exif_test.cc frames_folder_test.cc
  LIBS evortho_io opencv_imgcodecs)
evortho_test(event_raw_test event_raw_test.cc LIBS evortho_io)
evortho_test(geotiff_test geotiff_test.cc LIBS evortho_io)
evortho_test(event_stats_test event_stats_test.cc LIBS evortho_io nlohmann_json::nlohmann_json)
