evortho_library(evortho_ortho
  placeholder.cc
)
target_link_libraries(evortho_ortho PUBLIC evortho_sfm evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX GDAL::GDAL)
