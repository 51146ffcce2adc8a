# Tests for io/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(event_h5_test event_h5_test.cc LIBS evortho_io hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(event_h5_test PRIVATE ${HDF5_INCLUDE_DIRS})
evortho_test(io_inputs_test csv_gnss_test.cc kalibr_exif_test.cc exif_test.cc frames_folder_test.cc
  LIBS evortho_io opencv_imgcodecs)
evortho_test(io_files_test image_io_test.cc output_paths_test.cc stage_cache_test.cc
  LIBS evortho_io opencv_imgcodecs opencv_imgproc)
evortho_test(event_raw_test event_raw_test.cc LIBS evortho_io)
evortho_test(geotiff_test geotiff_test.cc LIBS evortho_io)
evortho_test(event_stats_test event_stats_test.cc LIBS evortho_io nlohmann_json::nlohmann_json)
evortho_test(ros2_messages_test ros2_messages_test.cc LIBS evortho_io)
evortho_test(m3ed_test m3ed_test.cc m3ed_writer.cc
  LIBS evortho_io opencv_imgproc hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(m3ed_test PRIVATE ${HDF5_INCLUDE_DIRS})
evortho_test(bayer_test bayer_test.cc LIBS evortho_io opencv_imgproc opencv_imgcodecs)
# Test/benchmark-only MCAP writer (not shipped); also used by tests/testing/sequence_bag.cc and bench/
add_library(evortho_mcap_writer STATIC mcap_writer.cc)
target_include_directories(evortho_mcap_writer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(evortho_mcap_writer PRIVATE zstd lz4 ${EVORTHO_LIBDEFLATE})
evortho_test(mcap_test mcap_test.cc LIBS evortho_io evortho_mcap_writer)
