evortho_library(evortho_io
  csv.cc
  event_raw.cc
  event_reader.cc
  event_stats.cc
  events_h5.cc
  exif.cc
  frames_folder.cc
  geotiff.cc
  gnss.cc
  image_io.cc
  kalibr.cc
)
target_link_libraries(evortho_io
  PUBLIC evortho_core opencv_core
  PRIVATE opencv_imgcodecs opencv_imgproc GDAL::GDAL yaml-cpp OpenMP::OpenMP_CXX
          nlohmann_json::nlohmann_json hdf5::hdf5 ${HDF5_C_LIBRARIES})
target_include_directories(evortho_io PRIVATE ${HDF5_INCLUDE_DIRS})
# libdeflate: fast inflate of gzip chunks in the HDF5 event reader
find_library(EVORTHO_LIBDEFLATE deflate REQUIRED)
target_link_libraries(evortho_io PRIVATE ${EVORTHO_LIBDEFLATE})
