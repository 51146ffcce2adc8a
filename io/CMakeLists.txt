evortho_library(evortho_io io
  bayer.cc
  csv.cc
  event_raw.cc
  event_reader.cc
  event_stats.cc
  events_h5.cc
  exif.cc
  frames_folder.cc
  gcp.cc
  geotiff.cc
  gnss.cc
  hdf5_lzf.cc
  hdf5_util.cc
  image_io.cc
  input_checks.cc
  jpeg_reader.cc
  kalibr.cc
  m3ed.cc
  mcap.cc
  output_paths.cc
  poses_csv.cc
  stage_cache.cc
  ros2_image.cc
  ros2_messages.cc
)
target_link_libraries(evortho_io
  PUBLIC evortho_core opencv_core
  PRIVATE opencv_imgcodecs opencv_imgproc GDAL::GDAL yaml-cpp OpenMP::OpenMP_CXX
          nlohmann_json::nlohmann_json hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(evortho_io PRIVATE ${HDF5_INCLUDE_DIRS})
# libdeflate: fast inflate of gzip chunks in the HDF5 event reader
find_library(EVORTHO_LIBDEFLATE deflate REQUIRED)
target_link_libraries(evortho_io PRIVATE ${EVORTHO_LIBDEFLATE})
# liblzf: the in-process HDF5 LZF filter (io/hdf5_lzf.cc) for M3ED files
find_package(liblzf CONFIG REQUIRED)
target_link_libraries(evortho_io PRIVATE liblzf::liblzf)
# MCAP chunks: zstd and LZ4 frames (CRC32 from libdeflate)
target_link_libraries(evortho_io PRIVATE zstd lz4)
# libjpeg directly: decoder warnings (truncated / corrupt JPEG) attributed to the file
find_package(JPEG REQUIRED)
target_link_libraries(evortho_io PRIVATE JPEG::JPEG)
