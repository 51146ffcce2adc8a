# Tests for e2e/ (see tests/CMakeLists.txt: evortho_test)
evortho_test(build_example_test build_example_test.cc LIBS evortho_sfm evortho_io GDAL::GDAL)
evortho_test(compare_test compare_test.cc
  LIBS evortho_ortho evortho_events evortho_io nlohmann_json::nlohmann_json)
evortho_test(cli_behaviour_test cli_behaviour_test.cc LIBS nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
