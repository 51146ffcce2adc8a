evortho_test(core_test camera_test.cc geodesy_test.cc attitude_test.cc error_test.cc call_context_test.cc
  LIBS evortho_core opencv_calib3d GDAL::GDAL OpenMP::OpenMP_CXX)
