evortho_library(evortho_ortho ortho
  blend.cc
  dsm.cc
  exposure.cc
  frame_selection.cc
  orthomosaic.cc
  outputs.cc
  render.cc
  seams.cc
  surface.cc
  visibility.cc
)
target_link_libraries(evortho_ortho PUBLIC evortho_sfm evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX GDAL::GDAL opencv_imgproc)
