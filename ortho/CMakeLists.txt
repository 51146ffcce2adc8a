evortho_library(evortho_ortho ortho
  blend.cc
  dsm.cc
  exposure.cc
  exposure_overlaps.cc
  frame_selection.cc
  mosaic_frames.cc
  mosaic_grid.cc
  movers.cc
  orthomosaic.cc
  outputs.cc
  render.cc
  seams.cc
  surface.cc
  tile_stream.cc
  view_gsd.cc
  visibility.cc
)
target_link_libraries(evortho_ortho PUBLIC evortho_sfm evortho_io evortho_core
  PRIVATE OpenMP::OpenMP_CXX GDAL::GDAL opencv_imgproc)
