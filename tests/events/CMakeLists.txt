# Tests for events/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(prepare_stages_test
  motion_filters_test.cc
  reconstruction_test.cc
  remap_test.cc
  fusion_test.cc
  LIBS evortho_events opencv_imgproc)
# clock synchronisation (evortho sync)
evortho_test(sync_test sync_test.cc LIBS evortho_events evortho_io)
